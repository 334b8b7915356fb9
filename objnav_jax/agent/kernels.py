"""The agent's jitted per-slot kernels: one environment's map update, planning and action.

Each takes one slot's :class:`~objnav_jax.agent.state.AgentState` (donated where it returns a
new one) and host arrays of that slot; ``BatchAgent`` runs them as a loop over the slots (see
docs/agent-eval.md, "Batching"). Static arguments: the MapSpec, the NavParams, the planner's
params, crop ``size`` (coarse cells) and the value mode.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from objnav_jax.agent.navigation import GOAL_AGENT, field_at, follow, plan_field
from objnav_jax.agent.state import AgentState
from objnav_jax.maps import (
    CATEGORY_OFFSET,
    CURRENT,
    EXPLORED,
    OBSTACLE,
    frontiers,
    fuse_reporting,
    mark_collision,
    pose_to_cell,
    update_value,
)

__all__ = [
    "GOAL_EXPLORED_CELLS",
    "Candidates",
    "FrontierParams",
    "act",
    "clear_collisions",
    "frontier_info",
    "perceive",
    "plan",
    "unstack",
]

GOAL_EXPLORED_CELLS = 5  # a frontier goal is explored when this square around it is


class FrontierParams(NamedTuple):
    """Static sizes of :func:`frontier_info` (hashable)."""

    max_frontiers: int
    min_size: int
    value_radius: int  # fine cells
    near_radius: int  # fine cells
    num_categories: int


class Candidates(NamedTuple):
    """One slot's frontiers (K = agent.max_frontiers, fixed): :func:`frontier_info`'s, and a
    reselecting slot's candidates (agent/step.py narrows ``valid`` to the allowed ones).

    points  f32 [K, 2]  fine map (row, col), episode frame
    valid   bool [K]    frontier_info: a frontier with a finite path; a candidate: also not
                        reached at once and not near a given-up goal
    dist_m  f32 [K]     geodesic metres from the agent on the planning grid (inf: unreachable)
    value   f32 [K]     largest value-map score within the value radius of the point
    near    bool [K, C] categories (objnav_jax.categories order) mapped near the point
    sizes   i32 [K]     cells of the frontier (maps.frontiers: largest first)
    """

    points: jax.Array
    valid: jax.Array
    dist_m: jax.Array
    value: jax.Array
    near: jax.Array
    sizes: jax.Array


@partial(jax.jit, static_argnums=(0, 1, 2, 3), donate_argnums=4)
def perceive(spec, nav, planner, value_mode, st: AgentState, depth, sem, pose, collided, score, decay):
    """One slot: depth f32 [H, W], sem i32 [H, W], pose f32 [3], collided bool [], score f32 [],
    decay f32 [] -> (state, (target mapped bool [], goal explored bool [], distance left f32 []
    along the current field in coarse cells)); the state is donated. ``value_mode`` (static):
    map.value_fusion, or None to skip the value map."""
    maps, origin, added = fuse_reporting(spec, st.maps, depth, sem, pose)
    if value_mode is not None:
        maps = update_value(spec, maps, score, depth, pose, decay, mode=value_mode)
    # a pose far outside the map makes mark_collision drop its patch: no copy of the plane
    far = jnp.array([1e6, 1e6, 0.0], jnp.float32)
    blocked = mark_collision(st.blocked, jnp.where(collided, pose, far), params=planner)
    # What this observation added (not the fused grid, see fuse_reporting): channels only
    # gain cells, so the target is mapped once any observation added it, and the explored box
    # grows by the box of the cells this one explored.
    shape = spec.window_shape
    win = added[EXPLORED] > 0
    seen = st.target_seen | jnp.any(lax.dynamic_index_in_dim(added, st.target_channel, 0, keepdims=False) > 0)
    rows, cols = win.any(1), win.any(0)
    lo = origin + jnp.stack([jnp.argmax(rows), jnp.argmax(cols)]).astype(jnp.int32)
    hi = origin + jnp.array(shape, jnp.int32) - 1 - jnp.stack([jnp.argmax(rows[::-1]), jnp.argmax(cols[::-1])]).astype(jnp.int32)
    box = jnp.concatenate([jnp.minimum(st.explored_box[:2], lo), jnp.maximum(st.explored_box[2:], hi)])
    box = jnp.where(rows.any(), box, st.explored_box)
    k = GOAL_EXPLORED_CELLS
    g = jnp.clip(jnp.floor(st.goal).astype(jnp.int32) - k // 2, 0, jnp.array([spec.rows - k, spec.cols - k]))
    goal_explored = jnp.all(lax.dynamic_slice(maps.grid[EXPLORED], (g[0], g[1]), (k, k)) > 0)
    here = field_at(nav, st.field, st.field_origin, pose_to_cell(spec, pose))
    st = st._replace(maps=maps, blocked=blocked, explored_box=box, target_seen=seen)
    return st, (seen, goal_explored, here)


@jax.jit
def unstack(batch: jax.Array) -> tuple[jax.Array, ...]:
    """[B, ...] -> B arrays [...]: one slot's slices for the per-slot kernels, in one call (a
    device array indexed per slot would dispatch B slicing ops)."""
    return tuple(batch)


@partial(jax.jit, donate_argnums=0)
def clear_collisions(st: AgentState) -> AgentState:
    """Forget a slot's collision marks (when they box the agent in)."""
    return st._replace(blocked=jnp.zeros_like(st.blocked))


@partial(jax.jit, static_argnums=(0, 1))
def act(spec, nav, field, origin, pose):
    """One slot: (action i32 [] along its field, distance left f32 [] in coarse cells)."""
    cell = pose_to_cell(spec, pose)
    return follow(nav, field, origin, pose, (spec.rows, spec.cols)), field_at(nav, field, origin, cell)


@partial(jax.jit, static_argnums=(0, 1, 2), donate_argnums=3)
def plan(spec, nav, size, st: AgentState, origin, kind, goal, pose):
    """Plan one slot to its goal on a ``size`` crop at coarse ``origin``; the field goes into
    the (donated) state. Returns (state, distance left at the agent, coarse cells)."""
    grid = st.maps.grid
    obstacle = (grid[OBSTACLE] > 0) | st.blocked
    target = lax.dynamic_index_in_dim(grid, st.target_channel, 0, keepdims=False) > 0
    agent = pose_to_cell(spec, pose)
    fld = plan_field(nav, size, obstacle, grid[CURRENT] > 0, target, origin, kind, goal, agent)
    st = st._replace(field=fld, field_origin=origin, goal=goal)
    return st, field_at(nav, fld, origin, agent)


@partial(jax.jit, static_argnums=(0, 1, 2, 3))
def frontier_info(spec, nav, fp: FrontierParams, size, st: AgentState, origin, pose):
    """Frontiers of one slot on the fine cells of a ``size`` crop (Candidates)."""
    grid = st.maps.grid
    obstacle = (grid[OBSTACLE] > 0) | st.blocked
    explored = grid[EXPLORED] > 0
    fine0 = origin * nav.scale
    side = min(size * nav.scale, spec.rows, spec.cols)
    crop = lambda x: lax.dynamic_slice(x, (fine0[0], fine0[1]), (side, side))
    fr = frontiers(crop(explored & ~obstacle), crop(explored), max_frontiers=fp.max_frontiers, min_size=fp.min_size)
    points = fr.points + fine0.astype(jnp.float32)
    agent = pose_to_cell(spec, pose)
    fld = plan_field(nav, size, obstacle, grid[CURRENT] > 0, jnp.zeros_like(obstacle), origin, GOAL_AGENT, agent, agent)
    dist = jax.vmap(lambda p: field_at(nav, fld, origin, p, nav.goal_radius))(points) * nav.planner.resolution_m

    def window(p, arr, r):
        c = jnp.floor(p).astype(jnp.int32) - r
        if arr.ndim == 2:
            return lax.dynamic_slice(arr, (c[0], c[1]), (2 * r + 1, 2 * r + 1))
        return lax.dynamic_slice(arr, (CATEGORY_OFFSET, c[0], c[1]), (fp.num_categories, 2 * r + 1, 2 * r + 1))

    value = jax.vmap(lambda p: window(p, st.maps.value, fp.value_radius).max())(points)
    near = jax.vmap(lambda p: (window(p, grid, fp.near_radius) > 0).any(axis=(1, 2)))(points)
    return Candidates(points, fr.valid & jnp.isfinite(dist), dist, value, near, fr.sizes)
