"""Frozen copies of the map kernels as they were before issue 28 (commit 4e74af6), for the
bit-exactness tests of the faster kernels. Test code only: written for clarity, not speed."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from objnav_jax.maps import CATEGORY_OFFSET, CURRENT, EXPLORED, OBSTACLE, VISITED, MapSpec
from objnav_jax.maps._geometry import intrinsics, pixel_rays, pose_to_cell, window_origin
from objnav_jax.maps._geodesic import _BIG, _cyclic_tables

__all__ = ["column_free_depth", "geodesic_distance", "view_cone", "window_update"]


def column_free_depth(spec: MapSpec, depth):
    _, up = pixel_rays(spec)
    valid = jnp.isfinite(depth) & (depth > 0.0) & (depth <= spec.max_depth_m)
    z = jnp.where(valid, depth, 0.0).astype(jnp.float32)
    height = spec.camera_height_m + z * up[:, None]
    obstacle = (
        valid
        & (z < spec.max_depth_m)
        & (height >= spec.obstacle_min_height_m)
        & (height <= spec.obstacle_max_height_m)
    )
    nearest_obstacle = jnp.min(jnp.where(obstacle, z, jnp.inf), axis=0)
    return jnp.minimum(jnp.max(z, axis=0), nearest_obstacle)


def view_cone(spec: MapSpec, free_depth, pose, origin, shape):
    pose = jnp.asarray(pose, jnp.float32)
    f, cx, _ = intrinsics(spec)
    rows = origin[0] + jnp.arange(shape[0], dtype=jnp.float32)[:, None] + 0.5
    cols = origin[1] + jnp.arange(shape[1], dtype=jnp.float32)[None, :] + 0.5
    dx = (cols - spec.cols // 2) * spec.resolution_m - pose[0]
    dy = (spec.rows // 2 - rows) * spec.resolution_m - pose[1]
    cos, sin = jnp.cos(pose[2]), jnp.sin(pose[2])
    z = dx * cos + dy * sin
    x = dx * sin - dy * cos
    safe_z = jnp.where(z > 0.0, z, 1.0)
    u = cx + f * x / safe_z
    in_fov = (z > 0.0) & (u >= -0.5) & (u <= spec.width - 0.5)
    column = jnp.clip(jnp.round(u), 0, spec.width - 1).astype(jnp.int32)
    seen = in_fov & (z <= free_depth[column])
    return seen, jnp.arctan2(x, safe_z)


def _point_targets(spec: MapSpec, depth, semantic, pose, origin, shape):
    right, up = pixel_rays(spec)
    hit = jnp.isfinite(depth) & (depth > 0.0) & (depth < spec.max_depth_m)
    z = jnp.where(hit, depth, 0.0).astype(jnp.float32)
    cos, sin = jnp.cos(pose[2]), jnp.sin(pose[2])
    agent = pose_to_cell(spec, pose) - origin.astype(jnp.float32)
    dr = -(sin - right * cos) / spec.resolution_m
    dc = (cos + right * sin) / spec.resolution_m
    r = jnp.floor(agent[0] + z * dr[None, :]).astype(jnp.int32)
    c = jnp.floor(agent[1] + z * dc[None, :]).astype(jnp.int32)
    rise = z * up[:, None]
    inside = hit & (r >= 0) & (r < shape[0]) & (c >= 0) & (c < shape[1])
    plane = shape[0] * shape[1]
    drop = spec.num_channels * plane
    flat = r * shape[1] + c
    obstacle = (
        inside
        & (rise >= spec.obstacle_min_height_m - spec.camera_height_m)
        & (rise <= spec.obstacle_max_height_m - spec.camera_height_m)
    )
    label = semantic.astype(jnp.int32)
    labelled = inside & (label >= 1) & (label <= spec.num_channels - CATEGORY_OFFSET)
    labelled = labelled & (rise > spec.floor_band_m - spec.camera_height_m)
    return (
        jnp.where(obstacle, OBSTACLE * plane + flat, drop).reshape(-1),
        jnp.where(inside, EXPLORED * plane + flat, drop).reshape(-1),
        jnp.where(labelled, (CATEGORY_OFFSET + label - 1) * plane + flat, drop).reshape(-1),
    )


def window_update(spec: MapSpec, depth, semantic, pose, shape):
    """(origin, new u8 [C, h, w]) of one observation, as the kernel before issue 28 made them."""
    depth = jnp.asarray(depth, jnp.float32)
    pose = jnp.asarray(pose, jnp.float32)
    origin = window_origin(spec, pose, shape)
    size = spec.num_channels * shape[0] * shape[1]
    new = jnp.zeros(size, jnp.uint8)
    for t in _point_targets(spec, depth, semantic, pose, origin, shape):
        new = new.at[t].set(1, mode="drop")
    new = new.reshape(spec.num_channels, *shape)
    free, _ = view_cone(spec, column_free_depth(spec, depth), pose, origin, shape)
    agent = jnp.floor(pose_to_cell(spec, pose)).astype(jnp.int32) - origin
    rows = jnp.arange(shape[0], dtype=jnp.int32)[:, None]
    cols = jnp.arange(shape[1], dtype=jnp.int32)[None, :]
    r = spec.location_radius_cells
    near = ((jnp.abs(rows - agent[0]) <= r) & (jnp.abs(cols - agent[1]) <= r)).astype(jnp.uint8)
    new = new.at[EXPLORED].max(free.astype(jnp.uint8))
    return origin, new.at[CURRENT].set(near).at[VISITED].max(near)


# ----------------------------------------------------------------------------- geodesic distance


def _eikonal(ax: jnp.ndarray, ay: jnp.ndarray) -> jnp.ndarray:
    """First-order upwind Eikonal update (unit speed, dx = 1) from the smaller neighbour per axis."""
    a = jnp.minimum(ax, ay)
    b = jnp.minimum(jnp.maximum(ax, ay), a + 1.0)
    return 0.5 * (a + b + jnp.sqrt(2.0 - (a - b) ** 2))


def _wrap_masks(m: int, n: int) -> tuple[jnp.ndarray, jnp.ndarray]:
    """f32 [m, n] additive masks of a cyclic layout: ``_BIG`` where slot [k, i] (column
    j = (k - i) mod m) has no column neighbour j - 1 (``no_left``: j = 0) or j + 1 (``no_right``)."""
    col = jnp.mod(jnp.arange(m, dtype=jnp.int32)[:, None] - jnp.arange(n, dtype=jnp.int32)[None, :], m)
    return jnp.where(col > 0, 0.0, _BIG).astype(jnp.float32), jnp.where(col < m - 1, 0.0, _BIG).astype(jnp.float32)


def _sweep(values: jnp.ndarray, active: jnp.ndarray, masks, reverse: bool, unroll: int) -> jnp.ndarray:
    """One Gauss-Seidel sweep over the rows k of a cyclic layout [m, n], forward or reverse.

    Slot [k, i] (cell (i, j), j = (k - i) mod m) has its column neighbours (i, j -+ 1) at
    [k -+ 1, i] (none across the wrap, j = 0 or m - 1: ``masks`` of :func:`_wrap_masks`) and its
    row neighbours (i -+ 1, j) at [k -+ 1, i -+ 1]. Cells of one row are independent: the sweep
    is a scan over k carrying the freshly updated previous row, padded by one ``_BIG`` slot so
    that its shifted view is a slice; the neighbours from the not yet updated row are shifted
    before the scan (XLA:CPU runs shifted dynamic slices inside the loop several times slower).
    The first step reads the wrapped row's old values (information crosses the wrap one sweep
    late)."""
    m, n = values.shape
    no_left, no_right = masks
    big_col = jnp.full((m, 1), _BIG, jnp.float32)
    big = jnp.full((1,), _BIG, jnp.float32)
    other = jnp.roll(values, 1 if reverse else -1, axis=0)  # old row k - 1 (reverse) or k + 1
    if reverse:  # done = new row k + 1: its column neighbour needs j < m - 1, its row one is slot i + 1
        old_col = other + no_left
        old_row = jnp.concatenate([big_col, other[:, :-1]], axis=1)
        done_mask = no_right
    else:  # done = new row k - 1
        old_col = other + no_right
        old_row = jnp.concatenate([other[:, 1:], big_col], axis=1)
        done_mask = no_left

    def body(padded, xs):
        cur, col_n, row_n, mask, act = xs
        done, shifted = (padded[:-1], padded[1:]) if reverse else (padded[1:], padded[:-1])
        ax = jnp.minimum(done + mask, col_n)
        ay = jnp.minimum(shifted, row_n)
        new = jnp.where(act, jnp.minimum(cur, _eikonal(ax, ay)), cur)
        return (jnp.concatenate([new, big]) if reverse else jnp.concatenate([big, new])), new

    first = values[0] if reverse else values[-1]
    init = jnp.concatenate([first, big]) if reverse else jnp.concatenate([big, first])
    _, out = jax.lax.scan(body, init, (values, old_col, old_row, done_mask, active), reverse=reverse, unroll=unroll)
    return out


def geodesic_distance(
    traversible: jnp.ndarray,
    goal: jnp.ndarray,
    *,
    max_rounds: int = 1000,
    unroll: int = 1,
) -> jnp.ndarray:
    """f32 [N, M]: distance in cells to the nearest goal cell through 4-connected traversible cells.

    traversible  bool [N, M]
    goal         bool [N, M]; goal cells are 0 even where not traversible
    max_rounds   static int cap on sweep rounds (see DEFAULT_MAX_ROUNDS)
    unroll       static int, scan unrolling of the diagonal loop (speed only)

    The first-order Eikonal solution that scikit-fmm's ``distance(order=1)`` computes on
    SemExp's masked level set (non-traversible cells masked, goal cells 0): non-traversible,
    non-goal cells and cells not connected to a goal are +inf.

    Fast sweeping: each loop step is a half round, two Gauss-Seidel sweeps (forward and back)
    over the wrapped anti-diagonals of one cyclic layout (no padding), then the columns flip
    (the other two sweep orders come next). Every update reads all four neighbours and only
    lowers values, so a sweep that lowers nothing has reached the fixed point: the loop
    (``lax.while_loop``) ends there, or after ``max_rounds`` rounds."""
    trav = jnp.asarray(traversible, jnp.bool_)
    goal = jnp.asarray(goal, jnp.bool_)
    n, m = trav.shape
    grid_of_a, flip, a_of_grid = _cyclic_tables(n, m)
    active = (trav & ~goal).reshape(-1)[grid_of_a]
    init = jnp.where(goal.reshape(-1)[grid_of_a], jnp.float32(0.0), _BIG).astype(jnp.float32)

    masks = _wrap_masks(m, n)

    def half_round(state):
        values, act, other_act, steps, _ = state
        forward = _sweep(values, act, masks, False, unroll)
        back = _sweep(forward, act, masks, True, unroll)
        settled = ~jnp.any(forward < values) | ~jnp.any(back < forward)
        return back.reshape(-1)[flip].reshape(back.shape), other_act, act, steps + 1, settled

    def not_done(state):
        _, _, _, steps, settled = state
        return ~settled & (steps < 2 * max_rounds)

    active_b = active.reshape(-1)[flip].reshape(active.shape)
    state = (init, active, active_b, jnp.int32(0), jnp.bool_(False))
    values, _, _, steps, _ = jax.lax.while_loop(not_done, half_round, state)
    # After an odd number of half rounds the values are in the flipped layout.
    values = jnp.where(steps % 2 == 1, values.reshape(-1)[flip].reshape(values.shape), values)
    dist = values.reshape(-1)[a_of_grid]
    return jnp.where(dist >= 0.5 * _BIG, jnp.float32(jnp.inf), dist).astype(jnp.float32)
