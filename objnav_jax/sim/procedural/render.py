"""Batched 2.5D renderer: RGB, z-depth, category and instance images of a column grid.

Exact for a level pinhole camera over a scene where every cell is a solid column standing on
the floor, under a flat ceiling. Per image column the horizontal ray is marched in steps of at
most one cell; where a step crosses both an x and a z cell boundary the cell between is
inserted, so the samples visit every cell the ray passes through, in order (an exact grid
traversal). Each sample's cell gives its exact entry and exit depths (slab test),
so a column's front face is seen at its entry depth and its top (when below the camera) up to
its exit depth. A sample's column top has elevation tangent ``a_s = (h - cam) / d`` (``d`` the
exit depth below the camera height, the entry depth above it); the running maximum ``A_s`` is
monotone and pixel row ``v`` (``tan phi_v = (cy - v - 0.5) / f``) sees the first sample with
``A_s >= tan phi_v``. That index comes from a per-column histogram of first rows plus a
reverse cumulative sum. Floor cells are columns of height 0; rows above every column top see
the ceiling. Only z-depth up to ``max_depth_m`` is marched: farther pixels read
``max_depth_m``, label 0 and a dark fog colour.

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
from objnav_jax.sim.procedural.scene import CEILING_M, CELL_M, ROOM_TYPES, X_MIN, Z_MIN, Scene

__all__ = ["RenderSpec", "SceneTables", "Views", "render_view", "scene_tables"]

_LABEL_BITS = 5  # packed label = instance << 5 | category (categories < 32)
CLUTTER_RGB = (120, 100, 80)
OUTSIDE_RGB = (40, 40, 40)
CEILING_RGB = (235, 235, 230)
FOG_RGB = (20, 20, 25)
# per room type (ROOM_TYPES order): wall colour, floor colour
ROOM_RGB = {
    "living_room": ((215, 200, 170), (150, 110, 70)),
    "kitchen": ((225, 225, 200), (170, 170, 160)),
    "bedroom": ((180, 190, 215), (160, 120, 90)),
    "bathroom": ((200, 225, 225), (190, 190, 200)),
    "dining_room": ((220, 190, 170), (140, 100, 65)),
    "office": ((200, 210, 190), (120, 120, 130)),
    "hallway": ((210, 205, 195), (130, 115, 100)),
}


@dataclass(frozen=True)
class RenderSpec:
    """Static sizes of the camera and the march (hashable: a jit static argument)."""

    width: int  # pixels
    height: int  # pixels
    hfov_deg: float
    camera_height_m: float
    min_depth_m: float
    max_depth_m: float
    samples_per_cell: int = 1  # march steps per cell width (horizontal, at the image edge)
    grid_rows: int = 320
    grid_cols: int = 320

    @property
    def focal_px(self) -> float:
        return self.width / 2 / math.tan(math.radians(self.hfov_deg) / 2)

    @property
    def step_m(self) -> float:
        """Z-depth between march steps: at most CELL_M / samples_per_cell horizontally."""
        edge = math.hypot(1.0, self.width / 2 / self.focal_px)
        return CELL_M / self.samples_per_cell / edge

    @property
    def num_samples(self) -> int:
        """Samples per image column: two per march step (see render_view)."""
        return 2 * int(math.ceil(self.max_depth_m / self.step_m))


class SceneTables(NamedTuple):
    """Per-cell lookup tables of one scene, flattened row-major over the grid [N * M].

    height f32 (metres), label i32 (instance << 5 | category), rgb i32 (0xRRGGBB).
    """

    height: jax.Array
    label: jax.Array
    rgb: jax.Array


class Views(NamedTuple):
    """Rendered images: rgb u8 [H, W, 3], depth f32 [H, W] (metres, clipped),
    semantic i32 [H, W] (category id), instance i32 [H, W]."""

    rgb: jax.Array
    depth: jax.Array
    semantic: jax.Array
    instance: jax.Array


def _pack(rgb) -> int:
    return (int(rgb[0]) << 16) | (int(rgb[1]) << 8) | int(rgb[2])


def scene_tables(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Host (numpy) tables for :class:`SceneTables`: height f32, label i32, rgb i32, each [N * M]."""
    wall = np.array([_pack(ROOM_RGB[t][0]) for t in ROOM_TYPES], dtype=np.int32)
    floor = np.array([_pack(ROOM_RGB[t][1]) for t in ROOM_TYPES], dtype=np.int32)
    cats = np.array([_pack(c) for c in CATEGORY_COLORS], dtype=np.int32)
    type_of_room = np.array([ROOM_TYPES.index(r.type) for r in scene.rooms] + [0], dtype=np.int32)
    rtype = type_of_room[scene.room]  # room -1 -> the padding entry
    rgb = np.where(scene.height == 0, floor[rtype], wall[rtype])
    rgb = np.where((scene.category == 0) & (scene.height > 0) & (scene.height < CEILING_M), _pack(CLUTTER_RGB), rgb)
    rgb = np.where(scene.category > 0, cats[scene.category], rgb)
    rgb = np.where(scene.room < 0, _pack(OUTSIDE_RGB), rgb).astype(np.int32)
    label = (scene.instance.astype(np.int32) << _LABEL_BITS) | scene.category.astype(np.int32)
    return scene.height.reshape(-1).astype(np.float32), label.reshape(-1), rgb.reshape(-1)


def _unpack_rgb(packed: jax.Array) -> jax.Array:
    """i32 [...] 0xRRGGBB -> f32 [..., 3]."""
    shifts = jnp.array([16, 8, 0], dtype=jnp.int32)
    return ((packed[..., None] >> shifts) & 255).astype(jnp.float32)


def render_view(spec: RenderSpec, tables: SceneTables, x: jax.Array, z: jax.Array, yaw: jax.Array) -> Views:
    """Render one view from world (x, z) (metres, f32 []) at heading ``yaw`` (rad, CCW about +y;
    yaw 0 looks along -z), camera ``spec.camera_height_m`` above the floor, level."""
    w, h, s_n = spec.width, spec.height, spec.num_samples
    f, cam, ceil = spec.focal_px, spec.camera_height_m, CEILING_M
    n, m = spec.grid_rows, spec.grid_cols

    xc = (jnp.arange(w, dtype=jnp.float32) + 0.5 - w / 2) / f  # [W] tan of column angle
    sin, cos = jnp.sin(yaw), jnp.cos(yaw)
    dx = -sin + xc * cos  # [W] world x per metre of z-depth
    dz = -cos - xc * sin
    d = (jnp.arange(s_n // 2, dtype=jnp.float32)[:, None] + 1.0) * spec.step_m  # [S/2, 1] z-depth
    gx0, gz0 = (x - X_MIN) / CELL_M, (z - Z_MIN) / CELL_M  # grid coords of the camera
    gdx, gdz = dx / CELL_M, dz / CELL_M
    gdx = jnp.where(jnp.abs(gdx) < 1e-9, 1e-9, gdx)
    gdz = jnp.where(jnp.abs(gdz) < 1e-9, 1e-9, gdz)
    cur_c = jnp.floor(gx0 + d * gdx)  # [S/2, W] cell of each sample
    cur_r = jnp.floor(gz0 + d * gdz)
    # a step crosses at most one x and one z cell boundary; when it crosses both, the cell
    # between them is inserted before the sample, so the samples visit every cell (exact DDA)
    prev_c = jnp.concatenate([jnp.broadcast_to(jnp.floor(gx0), (1, w)), cur_c[:-1]], axis=0)
    prev_r = jnp.concatenate([jnp.broadcast_to(jnp.floor(gz0), (1, w)), cur_r[:-1]], axis=0)
    tx_cross = (cur_c + (gdx < 0) - gx0) / gdx
    tz_cross = (cur_r + (gdz < 0) - gz0) / gdz
    both = (cur_c != prev_c) & (cur_r != prev_r)
    x_first = tx_cross < tz_cross
    mid_c = jnp.where(both & ~x_first, prev_c, cur_c)
    mid_r = jnp.where(both & x_first, prev_r, cur_r)
    col = jnp.stack([mid_c, cur_c], axis=1).reshape(s_n, w)  # [S, W]
    row = jnp.stack([mid_r, cur_r], axis=1).reshape(s_n, w)

    def slab(cell, g0, gd):
        ta, tb = (cell - g0) / gd, (cell + 1.0 - g0) / gd
        return jnp.minimum(ta, tb), jnp.maximum(ta, tb)

    tx_in, tx_out = slab(col, gx0, gdx)
    tz_in, tz_out = slab(row, gz0, gdz)
    d_in = jnp.maximum(jnp.maximum(tx_in, tz_in), 0.0)  # [S, W]
    d_out = jnp.minimum(tx_out, tz_out)
    inside = (col >= 0) & (col < m) & (row >= 0) & (row < n)
    cell = jnp.where(inside, row.astype(jnp.int32) * m + col.astype(jnp.int32), 0)
    hgt = jnp.where(inside, tables.height[cell], ceil)
    lab = jnp.where(inside, tables.label[cell], 0)
    rgb = jnp.where(inside, tables.rgb[cell], _pack(OUTSIDE_RGB))

    a = (hgt - cam) / jnp.where(hgt < cam, d_out, jnp.maximum(d_in, 1e-4))
    a_max = jax.lax.cummax(a, axis=0)  # [S, W] monotone along the ray
    first_row = jnp.clip(jnp.ceil(h / 2 - 0.5 - a_max * f), 0, h).astype(jnp.int32)
    cols = jnp.broadcast_to(jnp.arange(w, dtype=jnp.int32), (s_n, w))
    counts = jnp.zeros((h + 1, w), jnp.int32).at[first_row, cols].add(1)
    idx = s_n - jnp.cumsum(counts, axis=0)[:h]  # [H, W] first sample with A >= tan(phi)
    hit = idx < s_n
    take = jnp.minimum(idx, s_n - 1)

    # per-sample shading: darker with depth; x-facing sides of tall columns darker still
    face_x = (tx_in > tz_in) & (hgt >= cam)
    shade = (1.0 - 0.6 * jnp.clip(d_in / spec.max_depth_m, 0.0, 1.0)) * jnp.where(face_x, 0.8, 1.0)
    shaded = (_unpack_rgb(rgb) * shade[..., None]).astype(jnp.int32)
    rgb_s = (shaded[..., 0] << 16) | (shaded[..., 1] << 8) | shaded[..., 2]

    def pick(arr):
        return jnp.take_along_axis(arr, take, axis=0)

    t = ((h / 2 - 0.5 - jnp.arange(h, dtype=jnp.float32)) / f)[:, None]  # [H, 1] tan(phi)
    p_in, p_h = pick(d_in), pick(hgt)
    depth_hit = jnp.where(t < 0, jnp.maximum(p_in, (p_h - cam) / t), p_in)
    depth_miss = jnp.where(t > 0, (ceil - cam) / t, -cam / t)
    raw = jnp.where(hit, depth_hit, depth_miss)  # [H, W] unclipped z-depth
    seen = raw <= spec.max_depth_m
    label = jnp.where(hit & seen, pick(lab), 0)
    ceil_rgb = jnp.asarray(CEILING_RGB, jnp.float32) * (1.0 - 0.6 * jnp.clip(raw / spec.max_depth_m, 0.0, 1.0))[..., None]
    colour = jnp.where(hit[..., None], _unpack_rgb(pick(rgb_s)), ceil_rgb)
    colour = jnp.where(seen[..., None], colour, jnp.asarray(FOG_RGB, jnp.float32))
    return Views(
        rgb=colour.astype(jnp.uint8),
        depth=jnp.clip(raw, spec.min_depth_m, spec.max_depth_m).astype(jnp.float32),
        semantic=label & ((1 << _LABEL_BITS) - 1),
        instance=label >> _LABEL_BITS,
    )
