"""Batched 2.5D renderer: RGB, z-depth, category and instance images of a column grid.

Exact for a level pinhole camera over a scene where every cell is a solid column standing on
the floor, under a flat ceiling at CEILING_M (walls reach it).

Per image column the horizontal ray is marched in steps of at most one cell; where a step
crosses both an x and a z cell boundary the cell between is inserted, so the samples visit
every cell the ray passes through, in order (an exact grid traversal). Each sample's cell
gives its exact entry and exit z-depths (slab test). A non-floor column of height ``h`` is
hit by pixel rows with ``tan phi <= a_s``, ``a_s = (h - cam) / d`` (``d`` the exit depth when
``h`` is below the camera, so its top is seen, else the entry depth); row ``v``
(``tan phi_v = (cy - v - 0.5) / f``) sees the first sample with ``a_s >= tan phi_v``, that is
the first *record* of the running maximum of ``a``. Consecutive cells of the same column
(one surface) form one record whose threshold is their maximum (a reverse ``lax.scan``); the
first ``MAX_RECORDS`` records per column are found by ``MAX_RECORDS`` min-reductions along
the ray, and each pixel picks its record by comparing ``tan phi`` with their thresholds (MAX_RECORDS selects per pixel, no gathers). The floor is the plane y = 0: a pixel looking down sees it when its ray reaches
the floor before the record's cell; rows above every record see the ceiling. Depths of floor,
ceiling and column tops are the exact ray-plane intersections. Only z-depth up to
``max_depth_m`` is marched: farther pixels read ``max_depth_m``, label 0 and a fog colour.

Write the single-view function, ``jax.vmap`` it over environments at the call site.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from objnav_jax.categories import CATEGORY_COLORS
from objnav_jax.sim.procedural.scene_types import CEILING_M, CELL_M, ROOM_TYPES, X_MIN, Z_MIN, Scene

__all__ = [
    "CEILING_RGB",
    "CLASS_RGB",
    "FLOOR_RGB",
    "MAX_RECORDS",
    "Records",
    "RenderSpec",
    "Views",
    "cell_colours",
    "column_records",
    "pack_scene",
    "render_view",
    "shade_pixels",
]

MAX_RECORDS = 5  # visible surfaces kept per image column (beyond: the farthest one is kept);
# apartments need at most 5 (measured over 100k random columns: 0.006% need 5)
# packed cell: category (bits 0-4) | instance (5-14) | colour class (15-20) | height cm (21-29);
# 6 class bits: 27 category colours + 7 wall colours + clutter + outside = 36 classes
_INST_SHIFT, _CLASS_SHIFT, _H_SHIFT = 5, 15, 21
_CLUTTER_CLASS = len(CATEGORY_COLORS) + len(ROOM_TYPES)
_OUTSIDE_CLASS = _CLUTTER_CLASS + 1
CLUTTER_RGB = (120, 100, 80)
OUTSIDE_RGB = (40, 40, 40)
FLOOR_RGB = (150, 115, 80)
CEILING_RGB = (235, 235, 230)
FOG_RGB = (20, 20, 25)
WALL_RGB = {  # per room type
    "living_room": (215, 200, 170),
    "kitchen": (225, 225, 200),
    "bedroom": (180, 190, 215),
    "bathroom": (200, 225, 225),
    "dining_room": (220, 190, 170),
    "office": (200, 210, 190),
    "hallway": (210, 205, 195),
}
# colour of each class: categories 0..26, walls per room type, clutter, outside
CLASS_RGB = np.array(list(CATEGORY_COLORS) + [WALL_RGB[t] for t in ROOM_TYPES] + [CLUTTER_RGB, OUTSIDE_RGB],
                     dtype=np.float32)


@dataclass(frozen=True)
class RenderSpec:
    """Static sizes of the camera and the march (hashable: a jit static argument)."""

    width: int  # pixels
    height: int  # pixels
    hfov_deg: float
    camera_height_m: float
    min_depth_m: float
    max_depth_m: float
    grid_rows: int = 320
    grid_cols: int = 320

    @property
    def focal_px(self) -> float:
        return self.width / 2 / math.tan(math.radians(self.hfov_deg) / 2)

    @property
    def step_m(self) -> float:
        """Z-depth per march step: one cell width horizontally at the image edge."""
        return CELL_M / math.hypot(1.0, self.width / 2 / self.focal_px)

    @property
    def num_steps(self) -> int:
        return int(math.ceil(self.max_depth_m / self.step_m))


class Views(NamedTuple):
    """Rendered images: rgb u8 [H, W, 3], depth f32 [H, W] (metres, clipped),
    semantic i32 [H, W] (category id), instance i32 [H, W]."""

    rgb: jax.Array
    depth: jax.Array
    semantic: jax.Array
    instance: jax.Array


class Records(NamedTuple):
    """The first MAX_RECORDS visible surfaces of each image column (K = MAX_RECORDS):
    threshold f32 [K, W] (tan of the elevation up to which rows see it; -inf: unused slot),
    depth f32 [K, W] (z-depth where its ray enters the column), cell i32 [K, W] (packed cell),
    rgb i32 [K, W] (shaded colour, 0xRRGGBB)."""

    threshold: jax.Array
    depth: jax.Array
    cell: jax.Array
    rgb: jax.Array


def cell_colours(scene: Scene) -> np.ndarray:
    """int32 [N, M] colour class of every cell (an index into ``CLASS_RGB``): its category,
    else the wall colour of its room type, clutter, or outside. Shading aside, a column's
    sides and top have this colour (``sim.habitat.scene_mesh`` paints the exported mesh so)."""
    h_cm = np.rint(scene.height * 100).astype(np.int32)
    type_of_room = np.array([ROOM_TYPES.index(r.type) for r in scene.rooms] + [0], dtype=np.int32)
    cls = len(CATEGORY_COLORS) + type_of_room[scene.room]  # walls; room -1 -> padding entry
    cls = np.where((scene.category == 0) & (h_cm > 0) & (h_cm < round(CEILING_M * 100)), _CLUTTER_CLASS, cls)
    cls = np.where(scene.category > 0, scene.category, cls)
    return np.where(scene.room < 0, _OUTSIDE_CLASS, cls).astype(np.int32)


def pack_scene(scene: Scene) -> np.ndarray:
    """int32 [N * M] packed cells (row-major): category, instance, colour class, height in cm."""
    h_cm = np.rint(scene.height * 100).astype(np.int32)
    if h_cm.max() >= 1 << 9 or scene.instance.max() >= 1 << 10:
        raise ValueError("scene heights must be below 5.12 m and instance ids below 1024")
    cls = cell_colours(scene)
    packed = scene.category | (scene.instance << _INST_SHIFT) | (cls << _CLASS_SHIFT) | (h_cm << _H_SHIFT)
    return packed.astype(np.int32).reshape(-1)


def _column_samples(spec: RenderSpec, x, z, yaw):
    """Cells along every column's ray, in order: (row, col) f32 [S, W], the ray's grid origin
    (gx0, gz0) [] and the inverse of its grid direction per metre of z-depth (inv_x, inv_z) [W]."""
    w, s_half = spec.width, spec.num_steps
    xc = (jnp.arange(w, dtype=jnp.float32) + 0.5 - w / 2) / spec.focal_px  # [W] tan of column angle
    sin, cos = jnp.sin(yaw), jnp.cos(yaw)
    gdx = (-sin + xc * cos) / CELL_M  # [W] grid cols per metre of z-depth
    gdz = (-cos - xc * sin) / CELL_M
    gdx = jnp.where(jnp.abs(gdx) < 1e-9, 1e-9, gdx)
    gdz = jnp.where(jnp.abs(gdz) < 1e-9, 1e-9, gdz)
    gx0, gz0 = (x - X_MIN) / CELL_M, (z - Z_MIN) / CELL_M
    d = (jnp.arange(s_half, dtype=jnp.float32)[:, None] + 1.0) * spec.step_m  # [S/2, 1]
    cur_c, cur_r = jnp.floor(gx0 + d * gdx), jnp.floor(gz0 + d * gdz)
    # a step crosses at most one x and one z boundary; when it crosses both, insert the cell
    # between them before the sample
    prev_c = jnp.concatenate([jnp.broadcast_to(jnp.floor(gx0), (1, w)), cur_c[:-1]], axis=0)
    prev_r = jnp.concatenate([jnp.broadcast_to(jnp.floor(gz0), (1, w)), cur_r[:-1]], axis=0)
    inv_x, inv_z = 1.0 / gdx, 1.0 / gdz
    x_first = (cur_c + (gdx < 0) - gx0) * inv_x < (cur_r + (gdz < 0) - gz0) * inv_z
    both = (cur_c != prev_c) & (cur_r != prev_r)
    mid_c = jnp.where(both & ~x_first, prev_c, cur_c)
    mid_r = jnp.where(both & x_first, prev_r, cur_r)
    col = jnp.stack([mid_c, cur_c], axis=1).reshape(2 * s_half, w)
    row = jnp.stack([mid_r, cur_r], axis=1).reshape(2 * s_half, w)
    return row, col, (gx0, gz0, inv_x, inv_z)


def _records(a: jax.Array, key: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """The first MAX_RECORDS records of the running max of ``a`` f32 [S, W] along axis 0: the
    samples whose ``a`` exceeds every earlier one. A record's threshold is the max of ``a`` over
    the run of consecutive samples sharing its ``key`` i32 [S, W] (one surface), so the next
    record is the first sample above it. When a column has more records, the last slot holds
    the one with the overall maximum. Returns thresholds f32 [K, W] (+inf unused), first sample
    index i32 [K, W], count i32 [W]."""
    s_n, w = a.shape
    a, key = jax.lax.optimization_barrier((a, key))  # materialise once: the reductions below reread it
    same_next = jnp.concatenate([key[1:] == key[:-1], jnp.zeros((1, w), bool)], axis=0)

    def back(carry, xs):
        a_s, same = xs
        m = jnp.where(same, jnp.maximum(a_s, carry), a_s)
        return m, m

    _, run_max = jax.lax.scan(back, jnp.full((w,), -jnp.inf, jnp.float32), (a, same_next), reverse=True)
    steps = jnp.arange(s_n, dtype=jnp.int32)[:, None]
    thr = jnp.full((w,), -jnp.inf, jnp.float32)
    rec_a, rec_s = [], []
    for k in range(MAX_RECORDS):
        above = a > thr[None, :]
        if k < MAX_RECORDS - 1:
            first = jnp.min(jnp.where(above, steps, s_n), axis=0)  # [W]
        else:
            first = jnp.where(jnp.any(above, axis=0), jnp.argmax(a, axis=0).astype(jnp.int32), s_n)
        valid = first < s_n
        first = jnp.minimum(first, s_n - 1)
        thr = jnp.where(valid, jnp.take_along_axis(run_max, first[None, :], axis=0)[0], jnp.inf)
        rec_a.append(thr)
        rec_s.append(first)
    rec_a = jnp.stack(rec_a)
    return rec_a, jnp.stack(rec_s), jnp.sum(jnp.isfinite(rec_a), axis=0, dtype=jnp.int32)


def column_records(spec: RenderSpec, packed: jax.Array, x: jax.Array, z: jax.Array, yaw: jax.Array) -> Records:
    """Stage 1 of :func:`render_view`: the visible surfaces of every image column.
    packed: i32 [N * M] (pack_scene); camera at world (x, z) (metres, f32 []),
    ``spec.camera_height_m`` above the floor, level, heading ``yaw`` (rad, f32 [], CCW about +y;
    yaw 0 looks along -z)."""
    cam, ceil = spec.camera_height_m, CEILING_M
    n_rows, n_cols = spec.grid_rows, spec.grid_cols
    row, col, (gx0, gz0, inv_x, inv_z) = _column_samples(spec, x, z, yaw)

    def slab(cell, g0, inv):
        ta = (cell - g0) * inv
        tb = ta + inv
        return jnp.minimum(ta, tb), jnp.maximum(ta, tb)

    tx_in, tx_out = slab(col, gx0, inv_x)
    tz_in, tz_out = slab(row, gz0, inv_z)
    d_in = jnp.maximum(jnp.maximum(tx_in, tz_in), 0.0)  # [S, W] z-depth entering the cell
    d_out = jnp.minimum(tx_out, tz_out)
    inside = (col >= 0) & (col < n_cols) & (row >= 0) & (row < n_rows)
    cell = jnp.where(inside, row.astype(jnp.int32) * n_cols + col.astype(jnp.int32), 0)
    outside = (round(ceil * 100) << _H_SHIFT) | (_OUTSIDE_CLASS << _CLASS_SHIFT)
    key = jnp.where(inside, packed[cell], outside)
    hgt = (key >> _H_SHIFT).astype(jnp.float32) * 0.01
    a = jnp.where(hgt > 0, (hgt - cam) / jnp.where(hgt < cam, d_out, jnp.maximum(d_in, 1e-4)), -jnp.inf)
    rec_a, rec_s, _ = _records(a, key)  # [K, W]

    # per record: entry depth, packed cell, shaded colour
    r_in = jnp.take_along_axis(d_in, rec_s, axis=0)  # [K, W]
    r_key = jnp.take_along_axis(key, rec_s, axis=0)
    face_x = jnp.take_along_axis(tx_in > tz_in, rec_s, axis=0)
    r_h = (r_key >> _H_SHIFT).astype(jnp.float32) * 0.01
    shade = (1.0 - 0.6 * jnp.clip(r_in / spec.max_depth_m, 0.0, 1.0)) * jnp.where(face_x & (r_h >= cam), 0.8, 1.0)
    rgb = (jnp.asarray(CLASS_RGB)[(r_key >> _CLASS_SHIFT) & ((1 << (_H_SHIFT - _CLASS_SHIFT)) - 1)] * shade[..., None]).astype(jnp.int32)
    r_rgb = (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]  # [K, W] 0xRRGGBB

    rec_a = jnp.where(jnp.isfinite(rec_a), rec_a, -jnp.inf)  # unused slots match no row
    return Records(rec_a, r_in, r_key, r_rgb)


def shade_pixels(spec: RenderSpec, rec: Records) -> Views:
    """Stage 2 of :func:`render_view`: every pixel from its column's records and the planes."""
    h, f, cam, ceil = spec.height, spec.focal_px, spec.camera_height_m, CEILING_M
    rec_a, r_in, r_key, r_rgb = rec
    t = ((h / 2 - 0.5 - jnp.arange(h, dtype=jnp.float32)) / f)[:, None]  # [H, 1] tan(phi)
    hit = jnp.zeros((h, spec.width), bool)
    p_in = jnp.zeros((h, spec.width), jnp.float32)
    p_key = jnp.zeros((h, spec.width), jnp.int32)
    p_rgb = jnp.zeros((h, spec.width), jnp.int32)
    # per pixel: the first record whose threshold reaches tan(phi) (thresholds are sorted)
    for k in reversed(range(MAX_RECORDS)):  # the nearest matching record wins
        m = rec_a[k][None, :] >= t
        hit = hit | m
        p_in = jnp.where(m, r_in[k][None, :], p_in)
        p_key = jnp.where(m, r_key[k][None, :], p_key)
        p_rgb = jnp.where(m, r_rgb[k][None, :], p_rgb)
    p_h = (p_key >> _H_SHIFT).astype(jnp.float32) * 0.01
    d_floor = -cam / t  # [H, 1], > 0 looking down
    d_ceil = (ceil - cam) / t  # [H, 1], > 0 looking up
    floor = (t < 0) & (~hit | (d_floor < p_in))
    surface = hit & ~floor
    depth_hit = jnp.where(t < 0, jnp.maximum(p_in, (p_h - cam) * (1.0 / t)), p_in)
    raw = jnp.where(surface, depth_hit, jnp.where(t < 0, d_floor, d_ceil))  # [H, W]
    seen = raw <= spec.max_depth_m
    label = jnp.where(surface & seen, p_key, 0)

    plane_shade = 1.0 - 0.6 * jnp.clip(jnp.where(t < 0, d_floor, d_ceil) / spec.max_depth_m, 0.0, 1.0)
    plane = (jnp.where(t < 0, jnp.asarray(FLOOR_RGB, jnp.float32), jnp.asarray(CEILING_RGB, jnp.float32))
             * plane_shade).astype(jnp.int32)  # [H, 3]
    plane_rgb = (plane[:, 0:1] << 16) | (plane[:, 1:2] << 8) | plane[:, 2:3]  # [H, 1] 0xRRGGBB
    fog = (FOG_RGB[0] << 16) | (FOG_RGB[1] << 8) | FOG_RGB[2]
    packed_rgb = jnp.where(seen, jnp.where(surface, p_rgb, plane_rgb), fog)  # [H, W]
    colour = (packed_rgb[..., None] >> jnp.array([16, 8, 0], jnp.int32)) & 255
    return Views(
        rgb=colour.astype(jnp.uint8),
        depth=jnp.clip(raw, spec.min_depth_m, spec.max_depth_m).astype(jnp.float32),
        semantic=label & ((1 << _INST_SHIFT) - 1),
        instance=(label >> _INST_SHIFT) & ((1 << (_CLASS_SHIFT - _INST_SHIFT)) - 1),
    )


def render_view(spec: RenderSpec, packed: jax.Array, x: jax.Array, z: jax.Array, yaw: jax.Array) -> Views:
    """Render one view (see :func:`column_records` for the arguments). Under one jit, XLA on a
    CPU fuses the stages badly; jitting :func:`column_records` and :func:`shade_pixels`
    separately (as ProceduralEnv does) gives the same images 1.6x faster."""
    return shade_pixels(spec, column_records(spec, packed, x, z, yaw))
