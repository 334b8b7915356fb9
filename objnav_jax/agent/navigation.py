"""Waypoint navigation on a coarse, cropped planning grid (paper III.D), one environment.

maps.planning's geodesic field costs ~0.6 s on the full 600 x 600 map on a CPU core, ~18 ms on
128 x 128. So the agent plans on a crop of the map around the explored area, pooled by
``PLAN_SCALE`` (10 cm cells by default), with a few static crop sizes (``PLAN_SIZES``, each a
separate compilation; the last is the whole pooled map), and follows the field between replans.

Frames: the fine map has the contract's cells (``MapSpec``); the coarse map of ``(N // s, M // s)``
cells holds fine cell (r, c) in coarse cell (r // s, c // s); a crop of size S starts at the
coarse cell ``origin`` (i32 [2]). Fields are stored padded to the largest size with +inf.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax.numpy as jnp
from jax import lax

from objnav_jax.agent.map_config import map_spec
from objnav_jax.maps import PlannerParams, dilate, geodesic_distance, next_action

__all__ = ["GOAL_AGENT", "GOAL_POINT", "GOAL_TARGET", "PLAN_SCALE", "PLAN_SIZES", "NavParams", "follow", "plan_field"]

PLAN_SCALE = 2  # fine cells per coarse cell along each axis
PLAN_SIZES = (64, 96, 128, 192)  # coarse crop sides tried in order (the full map is appended)
GOAL_POINT, GOAL_TARGET, GOAL_AGENT = 0, 1, 2  # what a field is rooted at
AGENT_FREE_CELLS = 2.0  # coarse cells around the agent that are always traversible


@dataclass(frozen=True)
class NavParams:
    """Static planning sizes (hashable; a jit static argument).

    scale            fine cells per coarse cell
    sizes            coarse crop sides, ascending; the last is the whole coarse map
    coarse_shape     (N // scale, M // scale)
    dilation_cells   obstacle dilation on the fine map (agent.planner_dilation_m)
    goal_radius      coarse cells of the disk around a frontier point that count as the goal
    planner          next_action's params on the coarse grid (STOP handled by the agent)
    """

    scale: int
    sizes: tuple[int, ...]
    coarse_shape: tuple[int, int]
    dilation_cells: int
    goal_radius: int
    planner: PlannerParams

    @classmethod
    def from_config(cls, cfg) -> NavParams:
        spec = map_spec(cfg)
        s = PLAN_SCALE
        coarse = (spec.rows // s, spec.cols // s)
        full = max(coarse)
        sizes = tuple(x for x in PLAN_SIZES if x < full) + (full,)
        res = spec.resolution_m * s
        planner = PlannerParams(
            resolution_m=res,
            step_cells=max(1, math.ceil(cfg.sim.forward_step_m / res)),
            turn_angle_deg=cfg.sim.turn_angle_deg,
            stop_radius_cells=0.0,
            collision_ahead_cells=max(1, round(cfg.sim.agent_radius_m / spec.resolution_m)),
            collision_width_cells=2 * max(1, round(cfg.sim.agent_radius_m / spec.resolution_m)) - 1,
        )
        return cls(
            scale=s,
            sizes=sizes,
            coarse_shape=coarse,
            dilation_cells=int(cfg.agent.planner_dilation_m / spec.resolution_m),  # floor: min-pooling narrows too
            goal_radius=max(1, round(cfg.agent.goal_reached_m / res / 2)),
            planner=planner,
        )

    @property
    def max_size(self) -> int:
        return self.sizes[-1]

    def choose_size(self, lo, hi) -> int:
        """The smallest crop side covering coarse cells [lo, hi] (ints, inclusive) plus a margin."""
        need = max(hi[0] - lo[0], hi[1] - lo[1]) + 1 + 8
        return next((x for x in self.sizes if x >= need), self.sizes[-1])

    def crop_origin(self, lo, hi, size: int) -> tuple[int, int]:
        """Top-left coarse cell of a ``size`` crop centred on [lo, hi], inside the map."""
        out = []
        for k in range(2):
            centre = (lo[k] + hi[k]) // 2
            out.append(int(min(max(centre - size // 2, 0), max(self.coarse_shape[k] - size, 0))))
        return out[0], out[1]


def _pool_min(x: jnp.ndarray, s: int) -> jnp.ndarray:
    """bool [S*s, S*s] -> [S, S]: True where all s x s fine cells are True."""
    n, m = x.shape
    return jnp.all(x.reshape(n // s, s, m // s, s), axis=(1, 3))


def _pool_any(x: jnp.ndarray, s: int) -> jnp.ndarray:
    n, m = x.shape
    return jnp.any(x.reshape(n // s, s, m // s, s), axis=(1, 3))


def _grow_within(mask: jnp.ndarray, allowed: jnp.ndarray, steps: int) -> jnp.ndarray:
    """``mask`` grown by ``steps`` 4-neighbour steps (``dilate`` by the radius-1 disk, a cross)
    through ``allowed`` cells only (bool [n, m]): the target's goal zone reaches the free space
    around it but not through walls, not even diagonally between two wall cells."""
    for _ in range(steps):
        mask = dilate(mask, radius_cells=1) & allowed
    return mask


def _fine_crop(plane: jnp.ndarray, origin: jnp.ndarray, side: int, pad: int) -> jnp.ndarray:
    """A [side + 2 pad]^2 crop of a fine plane [N, M] around fine origin, zero outside the map."""
    padded = jnp.pad(plane, pad)
    return lax.dynamic_slice(padded, (origin[0], origin[1]), (side + 2 * pad, side + 2 * pad))


def plan_field(
    nav: NavParams,
    size: int,
    obstacle: jnp.ndarray,
    current: jnp.ndarray,
    target: jnp.ndarray,
    origin: jnp.ndarray,
    kind: jnp.ndarray,
    goal: jnp.ndarray,
    agent_cell: jnp.ndarray,
) -> jnp.ndarray:
    """Geodesic field on one coarse crop, f32 [max_size, max_size] (coarse cells; +inf beyond).

    obstacle bool [N, M] (mapped obstacles and collision marks), current bool [N, M] (the agent's
    cells), target bool [N, M] (the goal category's cells) of one environment, fine; origin i32
    [2] coarse crop corner; kind i32 [] (GOAL_POINT: a disk around ``goal``; GOAL_TARGET: the
    target cells, grown through free space by dilation + 1 cells; GOAL_AGENT: the agent's cell); goal f32 [2]
    and agent_cell f32 [2] fine (row, col)."""
    s, d = nav.scale, nav.dilation_cells
    pad = d + 2
    fine0 = origin * s
    side = size * s
    obstacle_crop = _fine_crop(obstacle, fine0, side, pad)
    target_crop = _fine_crop(target, fine0, side, pad)
    free = (~dilate(obstacle_crop, radius_cells=d)) | _fine_crop(current, fine0, side, pad)
    trav = _pool_min(free[pad:-pad, pad:-pad], s)
    target = _grow_within(_fine_crop(target, fine0, side, pad), ~obstacle_crop | target_crop, d + 1)[pad:-pad, pad:-pad]
    rows = jnp.arange(size, dtype=jnp.float32)[:, None]
    cols = jnp.arange(size, dtype=jnp.float32)[None, :]
    agent_c = agent_cell / s - origin
    # the agent stands where it is: its neighbourhood is free even where dilated obstacles or
    # collision marks cover it (else a tight spot leaves no way out)
    near_agent = (jnp.abs(rows + 0.5 - agent_c[0]) <= AGENT_FREE_CELLS) & (
        jnp.abs(cols + 0.5 - agent_c[1]) <= AGENT_FREE_CELLS
    )
    trav = trav | near_agent
    goal_c = goal / s - origin
    disk = (rows + 0.5 - goal_c[0]) ** 2 + (cols + 0.5 - goal_c[1]) ** 2 <= float(nav.goal_radius) ** 2
    goal_mask = jnp.where(
        kind == GOAL_TARGET, _pool_any(target, s), jnp.where(kind == GOAL_AGENT, near_agent, disk)
    )
    field = geodesic_distance(trav, goal_mask)
    extra = nav.max_size - size
    return jnp.pad(field, ((0, extra), (0, extra)), constant_values=jnp.inf)


def field_at(nav: NavParams, field: jnp.ndarray, origin: jnp.ndarray, cell: jnp.ndarray, radius: int = 0) -> jnp.ndarray:
    """f32 []: the least field value (coarse cells) within ``radius`` coarse cells of a fine
    (row, col) ``cell``; +inf outside the crop."""
    c = jnp.floor(cell / nav.scale).astype(jnp.int32) - origin
    k = 2 * radius + 1
    padded = jnp.pad(field, radius + 1, constant_values=jnp.inf)
    inside = (c >= -radius) & (c < nav.max_size + radius)
    start = jnp.clip(c + 1, 0, nav.max_size + 2 * radius + 2 - k)
    win = lax.dynamic_slice(padded, (start[0], start[1]), (k, k))
    return jnp.where(jnp.all(inside), jnp.min(win), jnp.inf)


def follow(nav: NavParams, field: jnp.ndarray, origin: jnp.ndarray, pose: jnp.ndarray, fine_shape: tuple[int, int]) -> jnp.ndarray:
    """i32 [] next action along one stored field: maps.planning.next_action on the crop, the
    pose moved into the crop's frame (its centre cell is the crop's origin cell)."""
    res = nav.planner.resolution_m
    n, m = nav.max_size, nav.max_size
    fine_res = res / nav.scale
    # crop-local coarse cell of the agent
    row = (fine_shape[0] // 2 - pose[1] / fine_res) / nav.scale - origin[0]
    col = (fine_shape[1] // 2 + pose[0] / fine_res) / nav.scale - origin[1]
    local = jnp.stack([(col - m // 2) * res, (n // 2 - row) * res, pose[2]]).astype(jnp.float32)
    return next_action(field, local, params=nav.planner)
