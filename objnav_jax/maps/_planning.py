"""Waypoint navigation (paper III.D): traversible map, the SemExp-style action function and
collision marking (the geodesic distance they read is in ``_geodesic.py``).

All functions are written for one environment; ``jax.vmap`` them at the call site. Static
parameters are Python ints / floats or the frozen :class:`PlannerParams`.

Cells: ``[N, M]`` grids, row 0 at the top; the agent pose is ``(x, y, theta)`` in the episode
frame (metres, radians CCW from +x) and maps to the float cell
``(N // 2 - y / res, M // 2 + x / res)``; heading theta points along ``(d_row, d_col) =
(-sin theta, cos theta)`` (docs/CONTRACTS.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import jax
import jax.numpy as jnp
import numpy as np

from objnav_jax.maps._checks import GRID, MapInputError, check_array, check_int, same_grid
from objnav_jax.maps._geometry import grid_pose_to_cell

__all__ = [
    "MOVE_FORWARD",
    "STOP",
    "TURN_LEFT",
    "TURN_RIGHT",
    "PlannerParams",
    "dilate",
    "disk_offsets",
    "mark_collision",
    "next_action",
    "traversible_from_masks",
]

# The action codes of next_action: habitat-lab's ObjectNav order (objnav_jax.sim uses these).
STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT = 0, 1, 2, 3


# ----------------------------------------------------------------------------- traversible


@cache
def disk_offsets(radius_cells: int) -> tuple[tuple[int, int], ...]:
    """(d_row, d_col) with d_row^2 + d_col^2 <= r^2: skimage.morphology.disk(r), SemExp's kernel."""
    r = int(radius_cells)
    return tuple((dr, dc) for dr in range(-r, r + 1) for dc in range(-r, r + 1) if dr * dr + dc * dc <= r * r)


def _shift(x: jnp.ndarray, dr: int, dc: int, fill) -> jnp.ndarray:
    """out[i, j] = x[i - dr, j - dc], ``fill`` where that falls outside."""
    n, m = x.shape
    pad = jnp.pad(x, ((abs(dr), abs(dr)), (abs(dc), abs(dc))), constant_values=fill)
    return jax.lax.slice(pad, (abs(dr) - dr, abs(dc) - dc), (abs(dr) - dr + n, abs(dc) - dc + m))


def dilate(mask: jnp.ndarray, *, radius_cells: int) -> jnp.ndarray:
    """bool [N, M] -> bool [N, M]: binary dilation by the disk of ``radius_cells`` (static int).

    Equals ``cv2.dilate(mask, disk(r))`` with a zero border. Runs as r horizontal dilations
    reused by the 2r + 1 rows of the disk (4r + 1 shifted ORs instead of (2r + 1)^2)."""
    r = check_int("dilate", "radius_cells", radius_cells, 0)
    check_array("dilate", "mask", mask, GRID, "mask")
    mask = jnp.asarray(mask, jnp.bool_)
    if r == 0:
        return mask
    rows = [mask]  # rows[w]: dilation by the horizontal segment of half-width w
    for _ in range(r):
        h = rows[-1]
        rows.append(h | _shift(h, 0, 1, False) | _shift(h, 0, -1, False))
    out = jnp.zeros_like(mask)
    for dr in range(-r, r + 1):
        half = math.isqrt(r * r - dr * dr)
        out = out | _shift(rows[half], dr, 0, False)
    return out


def traversible_from_masks(
    obstacle: jnp.ndarray,
    explored: jnp.ndarray,
    agent: jnp.ndarray,
    *,
    dilation_cells: int,
    unexplored_traversible: bool = True,
) -> jnp.ndarray:
    """bool [N, M] cells the planner may cross.

    obstacle, explored, agent  bool [N, M]; ``agent`` marks the agent's own cells
    dilation_cells             static int, obstacles grow by this disk (the agent radius)
    unexplored_traversible     static bool; True plans through unexplored space as SemExp does

    Free = not a dilated obstacle (and explored unless ``unexplored_traversible``); the agent's
    cells are always traversible."""
    check_array("traversible_from_masks", "obstacle", obstacle, GRID, "mask")
    check_array("traversible_from_masks", "explored", explored, same_grid(obstacle), "mask")
    check_array("traversible_from_masks", "agent", agent, same_grid(obstacle), "mask")
    free = ~dilate(jnp.asarray(obstacle, jnp.bool_), radius_cells=dilation_cells)
    if not unexplored_traversible:
        free = free & jnp.asarray(explored, jnp.bool_)
    return free | jnp.asarray(agent, jnp.bool_)


# ----------------------------------------------------------------------------- actions


@dataclass(frozen=True)
class PlannerParams:
    """Static parameters of :func:`next_action` and :func:`mark_collision` (hashable).

    resolution_m        metres per cell
    step_cells          radius of the short-term-goal disk (the forward step in cells)
    turn_angle_deg      the agent's turn; it turns when the short-term goal is off by > half
    stop_radius_cells   STOP when the agent's cell is within this geodesic distance of the goal
    max_drop_ratio      a disk cell whose distance is lower than the agent's by more than this
                        times their euclidean distance lies behind a wall and is skipped (SemExp 1.5)
    collision_ahead_cells, collision_length_cells, collision_width_cells
                        the patch that a blocked forward marks: ``length`` cells deep starting
                        ``ahead`` cells in front of the agent, ``width`` cells wide (defaults:
                        the strip the forward step would have crossed)
    """

    resolution_m: float = 0.05
    step_cells: int = 5
    turn_angle_deg: float = 30.0
    stop_radius_cells: float = 2.0
    max_drop_ratio: float = 1.5
    collision_ahead_cells: int = 1
    collision_length_cells: int = 5
    collision_width_cells: int = 3

    def __post_init__(self) -> None:
        if self.resolution_m <= 0.0 or self.step_cells < 1 or self.turn_angle_deg <= 0.0:
            raise MapInputError("PlannerParams: need resolution_m > 0, step_cells >= 1 and turn_angle_deg > 0")
        if self.collision_length_cells < 1 or self.collision_width_cells < 1 or self.collision_ahead_cells < 0:
            raise MapInputError("PlannerParams: the collision patch needs length, width >= 1 and ahead >= 0")


def _check_plan_inputs(op: str, grid, grid_name: str, pose, params) -> None:
    check_array(op, grid_name, grid, GRID, "number" if grid_name == "dist" else "mask")
    check_array(op, "pose", pose, (("3", 3),), "number")
    if not isinstance(params, PlannerParams):
        raise MapInputError(f"{op}: params must be a PlannerParams, got {type(params).__name__}")


def next_action(dist: jnp.ndarray, pose: jnp.ndarray, *, params: PlannerParams) -> jnp.ndarray:
    """i32 []: STOP, MOVE_FORWARD, TURN_LEFT or TURN_RIGHT towards the goal of ``dist``.

    dist    f32 [N, M] geodesic distance to the goal in cells (inf unreachable)
    pose    f32 [3] (x, y, theta), episode frame, metres and radians
    params  static PlannerParams

    SemExp's short-term goal: among the cells of the disk of ``step_cells`` around the agent's
    cell with a finite distance, not behind a wall (see ``max_drop_ratio``), the one of lowest
    distance (first in raster order on ties). STOP when the agent's own distance is at most
    ``stop_radius_cells``; otherwise turn towards the short-term goal's centre when it is more
    than half a turn off the heading (left for a counter-clockwise angle), else move forward.
    With no disk cell lower than the agent's own (no way on), turn left to look around."""
    _check_plan_inputs("next_action", dist, "dist", pose, params)
    dist = jnp.asarray(dist, jnp.float32)
    pose = jnp.asarray(pose, jnp.float32)
    n, m = dist.shape
    row, col = grid_pose_to_cell((n, m), params.resolution_m, pose)
    ri = jnp.clip(jnp.floor(row).astype(jnp.int32), 0, n - 1)
    ci = jnp.clip(jnp.floor(col).astype(jnp.int32), 0, m - 1)
    offs = np.asarray(disk_offsets(params.step_cells), np.int32)  # [P, 2]
    rr, cc = ri + offs[:, 0], ci + offs[:, 1]
    inside = (rr >= 0) & (rr < n) & (cc >= 0) & (cc < m)
    d = jnp.where(inside, dist[jnp.clip(rr, 0, n - 1), jnp.clip(cc, 0, m - 1)], jnp.inf)
    here = dist[ri, ci]
    euclid = jnp.asarray(np.hypot(offs[:, 0], offs[:, 1]), jnp.float32)
    behind_wall = (d - here) < -params.max_drop_ratio * euclid
    cand = jnp.where(jnp.isfinite(d) & ~behind_wall, d, jnp.inf)
    best = jnp.argmin(cand)
    progress = cand[best] < here
    d_row = (rr[best] + 0.5) - row
    d_col = (cc[best] + 0.5) - col
    bearing = jnp.arctan2(-d_row, d_col)  # CCW from +x, as theta
    rel = jnp.mod(bearing - pose[2] + jnp.pi, 2.0 * jnp.pi) - jnp.pi
    half_turn = math.radians(params.turn_angle_deg) / 2.0
    steer = jnp.where(
        rel > half_turn, TURN_LEFT, jnp.where(rel < -half_turn, TURN_RIGHT, MOVE_FORWARD)
    )
    action = jnp.where(progress, steer, TURN_LEFT)
    return jnp.where(here <= params.stop_radius_cells, STOP, action).astype(jnp.int32)


def mark_collision(blocked: jnp.ndarray, pose: jnp.ndarray, *, params: PlannerParams) -> jnp.ndarray:
    """bool [N, M]: ``blocked`` with the patch in front of the agent set (a blocked forward).

    blocked  bool [N, M] collision map; as SemExp, clear it from the traversible map after the
             obstacle dilation (``traversible & ~blocked``), so it does not grow
    pose     f32 [3] (x, y, theta), episode frame

    The patch: cells at ``ahead + k`` cells along the heading (k < length) and ``w - width // 2``
    cells to the side (w < width), as SemExp marks collisions; cells outside the map are dropped."""
    _check_plan_inputs("mark_collision", blocked, "blocked", pose, params)
    blocked = jnp.asarray(blocked, jnp.bool_)
    pose = jnp.asarray(pose, jnp.float32)
    n, m = blocked.shape
    row, col = grid_pose_to_cell((n, m), params.resolution_m, pose)
    fwd = np.arange(params.collision_length_cells, dtype=np.float32) + params.collision_ahead_cells
    side = np.arange(params.collision_width_cells, dtype=np.float32) - params.collision_width_cells // 2
    f, s = (a.reshape(-1) for a in np.meshgrid(fwd, side, indexing="ij"))
    sin, cos = jnp.sin(pose[2]), jnp.cos(pose[2])
    # forward (d_row, d_col) = (-sin, cos); left = (-cos, -sin)
    rr = jnp.floor(row - f * sin - s * cos).astype(jnp.int32)
    cc = jnp.floor(col + f * cos - s * sin).astype(jnp.int32)
    inside = (rr >= 0) & (rr < n) & (cc >= 0) & (cc < m)
    rr = jnp.where(inside, rr, n)  # out of bounds: dropped by the scatter
    return blocked.at[rr, cc].set(True, mode="drop")
