"""Semantic map fusion (paper III.A): depth + semantic labels + pose -> top-down channels.

One environment per call; ``jax.vmap`` it or call :func:`batched_fuse`: a custom batching
rule (``jax.custom_batching.custom_vmap``) holds the batching choice, a ``fori_loop`` of
in-place window updates over the batch. Each step touches only a window of ``spec.window_shape`` cells around the view
cone (``lax.dynamic_slice`` / ``dynamic_update_slice``), so its cost does not grow with the map,
plus one full-plane clear of the "current location" channel.

Per pixel (v, u) with valid z-depth z (finite, > 0, <= max_depth_m): the camera-frame point is
(x, y, z) = (z (u - cx) / f, z (cy - v) / f, z), its height above the floor is
``camera_height_m + y``, and it lands at ``pose + z * forward + x * right`` in the episode frame.
A pixel at max_depth_m saw nothing: it only extends its column's free space. Other points:

* obstacle (0): height within [obstacle_min_height_m, obstacle_max_height_m];
* explored (1): every point's cell, plus the free space: the cells whose centre lies in the
  field of view no farther (z) than their image column's free depth, the farthest valid depth
  of the column cut at its nearest obstacle point (:func:`geometry.column_free_depth`). This
  is exact for the cell centres (no sampling along rays), so frontiers are not speckled;
* category k (4 + k - 1): points labelled k (1 <= k <= C - 4) higher than floor_band_m;
* current location (2) / visited (3): the (2r+1)^2 square around the agent's cell.

Channels only ever gain cells (max with the old map) except channel 2, cleared each step.
"""

from __future__ import annotations

import functools
from functools import partial
from typing import Literal

import jax
import jax.numpy as jnp
from jax import lax

from objnav_jax.maps._batching import with_batch_axis
from objnav_jax.maps._checks import check_array, check_batch
from objnav_jax.maps._geometry import column_free_depth, pixel_rays, pose_to_cell, view_cone, window_origin
from objnav_jax.maps._spec import MapSpec
from objnav_jax.maps._state import (
    CATEGORY_OFFSET,
    CURRENT,
    EXPLORED,
    MapState,
    check_spec,
    check_state,
)

__all__ = ["Splat", "batched_fuse", "fuse", "fuse_reporting", "fuse_window", "merge_window", "window_update"]

Splat = Literal["set", "add", "max"]


# Pixel count from which one scatter into [2, C, h, w] planes (obstacle flag x channel) beats two
# scatters into smaller planes (each point's cell into [2, h, w], obstacle flag x point; each
# labelled point's cell into the [C - 4, h, w] category channels): a scatter and its index pass
# cost ~2 ns per pixel on one core, the extra planes ~0.1 ms per window.
ONE_SCATTER_MIN_PIXELS = 65536


def _point_targets(spec: MapSpec, depth, semantic, pose, origin, shape) -> tuple[jnp.ndarray, ...]:
    """The i32 1-D flat indices the pixels mark (out of range, dropped, where a pixel adds nothing).

    Each point marks its category channel where it is labelled (a category above the floor
    band), else the explored channel, and the obstacle channel where it is in the obstacle
    height band. From ``ONE_SCATTER_MIN_PIXELS`` pixels: one array into [2, C, h, w] planes,
    plane (o, k) holding the points of channel k with obstacle flag o. Below it two arrays:
    every point's cell into [2, h, w] planes (plane 1 the obstacle points, plane 0 the others),
    then each labelled point's cell into the [C - 4, h, w] category channels. The pixels'
    scatters cost per index, the planes' OR per cell; :func:`window_update` merges them."""
    right, up = pixel_rays(spec)
    hit = jnp.isfinite(depth) & (depth > 0.0) & (depth < spec.max_depth_m)
    z = jnp.where(hit, depth, 0.0).astype(jnp.float32)
    cos, sin = jnp.cos(pose[2]), jnp.sin(pose[2])
    agent = pose_to_cell(spec, pose) - origin.astype(jnp.float32)
    # cells per metre of z along each column's ground ray: (row, col) = agent + z * (dr[u], dc[u])
    dr = -(sin - right * cos) / spec.resolution_m
    dc = (cos + right * sin) / spec.resolution_m
    r = jnp.floor(agent[0] + z * dr[None, :]).astype(jnp.int32)
    c = jnp.floor(agent[1] + z * dc[None, :]).astype(jnp.int32)
    rise = z * up[:, None]  # height above the camera
    inside = hit & (r >= 0) & (r < shape[0]) & (c >= 0) & (c < shape[1])
    plane = shape[0] * shape[1]
    channels = spec.num_channels
    flat = r * shape[1] + c
    obstacle = (rise >= spec.obstacle_min_height_m - spec.camera_height_m) & (
        rise <= spec.obstacle_max_height_m - spec.camera_height_m
    )
    label = semantic.astype(jnp.int32)
    labelled = (label >= 1) & (label <= channels - CATEGORY_OFFSET)
    labelled = labelled & (rise > spec.floor_band_m - spec.camera_height_m)
    # 1-D index arrays, one scatter each: XLA:CPU scatters a 2-D or concatenated index array
    # several times slower (docs/maps-fusion.md)
    if spec.height * spec.width >= ONE_SCATTER_MIN_PIXELS:
        channel = jnp.where(labelled, CATEGORY_OFFSET + label - 1, EXPLORED) + jnp.where(obstacle, channels, 0)
        return (jnp.where(inside, channel * plane + flat, 2 * channels * plane).reshape(-1),)
    categories = channels - CATEGORY_OFFSET
    return (
        jnp.where(inside, jnp.where(obstacle, plane, 0) + flat, 2 * plane).reshape(-1),
        jnp.where(inside & labelled, (label - 1) * plane + flat, categories * plane).reshape(-1),
    )


def _splat(targets: jnp.ndarray, size: int, splat: Splat) -> jnp.ndarray:
    """u8 [size]: 1 at every index of the i32 1-D ``targets`` (out-of-range ones dropped)."""
    if splat == "add":
        return (jnp.zeros(size, jnp.int32).at[targets].add(1, mode="drop") > 0).astype(jnp.uint8)
    out = jnp.zeros(size, jnp.uint8)
    return out.at[targets].set(1, mode="drop") if splat == "set" else out.at[targets].max(jnp.uint8(1), mode="drop")


def window_update(
    spec: MapSpec, depth: jnp.ndarray, semantic: jnp.ndarray, pose: jnp.ndarray, shape: tuple[int, int], splat: Splat
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """What one observation adds: (origin i32 [2] window top-left, new u8 [C, h, w] channels).

    ``shape`` is the static window size (``spec.window_shape``, or ``(N, M)`` for the whole map);
    ``splat`` the scatter flavour. Channel CURRENT holds the agent's square, VISITED too."""
    depth = jnp.asarray(depth, jnp.float32)
    pose = jnp.asarray(pose, jnp.float32)
    origin = window_origin(spec, pose, shape)
    channels = spec.num_channels
    targets = _point_targets(spec, depth, semantic, pose, origin, shape)
    plane = shape[0] * shape[1]
    if len(targets) == 1:  # [2, C, h, w]: (obstacle flag, channel)
        marks = _splat(targets[0], 2 * channels * plane, splat).reshape(2, channels, *shape)
        new = marks[0] | marks[1]  # EXPLORED holds the unlabelled points only, so far
        points, obstacle = new[EXPLORED], marks[1, EXPLORED]
        for k in range(CATEGORY_OFFSET, channels):
            points, obstacle = points | new[k], obstacle | marks[1, k]
    else:  # [2, h, w] (obstacle flag) and the [C - 4, h, w] category channels
        flags = _splat(targets[0], 2 * plane, splat).reshape(2, *shape)
        points, obstacle = flags[0] | flags[1], flags[1]
        categories = _splat(targets[1], (channels - CATEGORY_OFFSET) * plane, splat)
        new = categories.reshape(channels - CATEGORY_OFFSET, *shape)
    free, _ = view_cone(spec, column_free_depth(spec, depth, integer_reductions=True), pose, origin, shape,
                        with_angle=False, lookup_apart=True)
    agent = jnp.floor(pose_to_cell(spec, pose)).astype(jnp.int32) - origin
    rows = jnp.arange(shape[0], dtype=jnp.int32)[:, None]
    cols = jnp.arange(shape[1], dtype=jnp.int32)[None, :]
    near = (jnp.abs(rows - agent[0]) <= spec.location_radius_cells) & (
        jnp.abs(cols - agent[1]) <= spec.location_radius_cells
    )
    near = near.astype(jnp.uint8)
    head = jnp.stack([obstacle, points | free.astype(jnp.uint8), near, near])  # OBSTACLE, EXPLORED, CURRENT, VISITED
    if new.shape[0] == channels:
        return origin, lax.dynamic_update_slice(new, head, (jnp.int32(0), jnp.int32(0), jnp.int32(0)))
    return origin, jnp.concatenate([head, new])


def merge_window(grid: jnp.ndarray, lead: tuple, origin: jnp.ndarray, new: jnp.ndarray) -> jnp.ndarray:
    """Clear CURRENT of ``grid[lead]`` and max ``new`` into its window at ``origin``.

    grid u8 [..., C, N, M] with ``lead`` the indices of the leading axes (``()`` for one map).
    Written so that XLA updates a donated ``grid`` in place: clear first, then slice."""
    zero = jnp.int32(0)
    plane = jnp.zeros((1,) * len(lead) + (1, *grid.shape[-2:]), grid.dtype)
    grid = lax.dynamic_update_slice(grid, plane, (*lead, jnp.int32(CURRENT), zero, zero))
    start = (*lead, zero, origin[0], origin[1])
    size = (1,) * len(lead) + new.shape
    old = lax.dynamic_slice(grid, start, size)
    return lax.dynamic_update_slice(grid, jnp.maximum(old, new.reshape(size)), start)


def fuse_window(
    spec: MapSpec,
    state: MapState,
    depth: jnp.ndarray,
    semantic: jnp.ndarray,
    pose: jnp.ndarray,
    shape: tuple[int, int],
    splat: Splat = "set",
) -> MapState:
    """:func:`fuse` with an explicit static window ``shape`` (the full map is ``(N, M)``) and
    scatter flavour, and no custom batching rule; these exist so the benchmark can compare them."""
    origin, new = window_update(spec, depth, semantic, pose, shape, splat)
    return state._replace(grid=merge_window(state.grid, (), origin, new))


def _looped_fuse(spec: MapSpec, states: MapState, depth, semantic, pose) -> MapState:
    """fuse over a leading batch axis as a ``fori_loop`` of in-place window updates."""

    def body(i, grid):
        origin, new = window_update(spec, depth[i], semantic[i], pose[i], spec.window_shape, "set")
        return merge_window(grid, (i,), origin, new)

    return states._replace(grid=lax.fori_loop(0, depth.shape[0], body, states.grid))


@functools.cache
def _fuse_for(spec: MapSpec):
    """fuse for one spec, with the batching rule that ``jax.vmap`` uses (the batching choice)."""

    @jax.custom_batching.custom_vmap
    def one(state, depth, semantic, pose):
        return fuse_window(spec, state, depth, semantic, pose, spec.window_shape)

    @one.def_vmap
    def batched(axis_size, in_batched, state, depth, semantic, pose):
        args = with_batch_axis(axis_size, in_batched, (state, depth, semantic, pose))
        out = _looped_fuse(spec, *args)
        return out, jax.tree_util.tree_map(lambda _: True, out)

    return one


def _check_observation(op: str, spec: MapSpec, state, depth, semantic, pose) -> None:
    check_spec(op, spec)
    check_state(op, spec, state)
    image = (("H", spec.height), ("W", spec.width))
    check_array(op, "depth", depth, image, "float")
    check_array(op, "semantic", semantic, image, "int")
    check_array(op, "pose", pose, (("3", 3),), "number")


def fuse(spec: MapSpec, state: MapState, depth: jnp.ndarray, semantic: jnp.ndarray, pose: jnp.ndarray) -> MapState:
    """Fuse one observation into one environment's map.

    depth f32 [H, W] z-depth (m), semantic i32 [H, W] category ids (0 none), pose f32 [3]
    (x, y, theta) in the episode frame -> the updated MapState (``grid`` only).

    Under ``jax.vmap`` it runs as a ``fori_loop`` of in-place window updates over the batch
    (a custom batching rule): on CPU 3-5x faster than vmapping the window slice / update,
    which become batched gathers and scatters (docs/maps-fusion.md). Not differentiable."""
    _check_observation("fuse", spec, state, depth, semantic, pose)
    depth = jnp.asarray(depth, jnp.float32)
    semantic = jnp.asarray(semantic, jnp.int32)
    return _fuse_for(spec)(state, depth, semantic, jnp.asarray(pose, jnp.float32))


def fuse_reporting(
    spec: MapSpec, state: MapState, depth: jnp.ndarray, semantic: jnp.ndarray, pose: jnp.ndarray
) -> tuple[MapState, jnp.ndarray, jnp.ndarray]:
    """:func:`fuse` of one environment (no batching rule) that also returns what the
    observation added: (state, origin i32 [2], new u8 [C, h, w]), the window at ``origin``
    before it was merged (``spec.window_shape``).

    Per-step facts (a category seen, the explored extent) can be read from ``new``: reading the
    fused window back out of the grid makes XLA:CPU copy the whole donated grid (~1.5 ms for
    20 x 600 x 600). Reading a few cells of the returned grid is fine."""
    _check_observation("fuse_reporting", spec, state, depth, semantic, pose)
    origin, new = window_update(spec, jnp.asarray(depth, jnp.float32), jnp.asarray(semantic, jnp.int32),
                                jnp.asarray(pose, jnp.float32), spec.window_shape, "set")
    return state._replace(grid=merge_window(state.grid, (), origin, new)), origin, new


@partial(jax.jit, static_argnums=0, donate_argnums=1)
def batched_fuse(
    spec: MapSpec, states: MapState, depth: jnp.ndarray, semantic: jnp.ndarray, pose: jnp.ndarray
) -> MapState:
    """Fuse a batch: states with a leading [B] axis, depth f32 [B, H, W], semantic i32 [B, H, W],
    pose f32 [B, 3]. ``jax.vmap(fuse)`` in one jitted call; ``states`` is donated."""
    check_batch("batched_fuse", states_grid=states.grid, depth=depth, semantic=semantic, pose=pose)
    return jax.vmap(partial(fuse, spec))(states, depth, semantic, pose)
