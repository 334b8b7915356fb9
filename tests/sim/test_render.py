"""Renderer vs a slow per-pixel reference ray-caster (3D rays marched cell by cell)."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from objnav_jax.categories import CATEGORY_COLORS
from objnav_jax.sim.procedural import ground_truth as gt
from objnav_jax.sim.procedural.render import RenderSpec, pack_scene, render_view
from objnav_jax.sim.procedural.scene import CEILING_M, CELL_M, GRID_CELLS, cell_to_world, generate_scene, world_to_cell

DEPTH_TOL_M = 2e-3


def reference_render(scene, spec: RenderSpec, x: float, z: float, yaw: float):
    """Slow reference: each pixel's 3D ray is marched through the column grid cell by cell
    (Amanatides-Woo traversal of its floor projection); in each cell it hits the column's
    front face if it enters below the top, the top if it leaves below it, the floor plane or
    the ceiling plane. Returns depth f32 [H, W] (clipped), semantic, instance."""
    h, w, f, cam = spec.height, spec.width, spec.focal_px, spec.camera_height_m
    v, u = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    xc = ((u + 0.5 - w / 2) / f).ravel()
    t = ((h / 2 - 0.5 - v) / f).ravel()  # height gained per metre of z-depth
    gdx = (-np.sin(yaw) + xc * np.cos(yaw)) / CELL_M  # grid cells per metre of z-depth
    gdz = (-np.cos(yaw) - xc * np.sin(yaw)) / CELL_M
    gx0, gz0 = world_to_cell(x, z)[1], world_to_cell(x, z)[0]
    ci = np.full(h * w, int(np.floor(gx0)))
    ri = np.full(h * w, int(np.floor(gz0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        t_max_x = np.where(gdx != 0, (ci + (gdx > 0) - gx0) / gdx, np.inf)
        t_max_z = np.where(gdz != 0, (ri + (gdz > 0) - gz0) / gdz, np.inf)
        dt_x, dt_z = np.abs(1 / gdx), np.abs(1 / gdz)
    d_in = np.zeros(h * w)
    depth = np.full(h * w, np.inf)
    cell_hit = np.full(h * w, -1)
    todo = np.ones(h * w, bool)
    while todo.any():
        k = np.nonzero(todo)[0]
        d0, d1, tk = d_in[k], np.minimum(t_max_x[k], t_max_z[k]), t[k]
        inside = (ri[k] >= 0) & (ri[k] < GRID_CELLS) & (ci[k] >= 0) & (ci[k] < GRID_CELLS)
        lin = np.clip(ri[k], 0, GRID_CELLS - 1) * GRID_CELLS + np.clip(ci[k], 0, GRID_CELLS - 1)
        hgt = np.where(inside, scene.height.ravel()[lin], CEILING_M)
        y0, y1 = cam + tk * d0, cam + tk * d1
        face = (hgt > 0) & (y0 <= hgt)
        top = ~face & (hgt > 0) & (y1 <= hgt)
        floor = ~face & ~top & (y1 <= 0)
        ceil = ~face & ~top & (y1 >= CEILING_M)
        with np.errstate(divide="ignore", invalid="ignore"):
            dk = np.select([face, top, floor, ceil], [d0, (hgt - cam) / tk, -cam / tk, (CEILING_M - cam) / tk], np.inf)
        done = face | top | floor | ceil | (d0 > spec.max_depth_m)
        depth[k[done]] = dk[done]
        cell_hit[k[done & (face | top) & inside]] = lin[done & (face | top) & inside]
        todo[k[done]] = False
        go_x = t_max_x[k] < t_max_z[k]
        kx, kz = k[~done & go_x], k[~done & ~go_x]
        d_in[kx], ci[kx], t_max_x[kx] = t_max_x[kx], ci[kx] + np.sign(gdx[kx]).astype(int), t_max_x[kx] + dt_x[kx]
        d_in[kz], ri[kz], t_max_z[kz] = t_max_z[kz], ri[kz] + np.sign(gdz[kz]).astype(int), t_max_z[kz] + dt_z[kz]
    seen = (cell_hit >= 0) & (depth <= spec.max_depth_m)
    sem = np.where(seen, scene.category.ravel()[cell_hit.clip(0)], 0).astype(np.int32)
    inst = np.where(seen, scene.instance.ravel()[cell_hit.clip(0)], 0).astype(np.int32)
    depth = np.clip(depth, spec.min_depth_m, spec.max_depth_m)
    return depth.reshape(h, w), sem.reshape(h, w), inst.reshape(h, w)


def random_poses(scene, n: int, seed: int):
    rng = np.random.default_rng(seed)
    cells = np.argwhere(gt.traversible(scene, 0.18))
    pick = cells[rng.choice(len(cells), n, replace=False)]
    x, z = cell_to_world(pick[:, 0] + rng.uniform(0, 1, n), pick[:, 1] + rng.uniform(0, 1, n))
    return x, z, rng.uniform(-np.pi, np.pi, n)


@pytest.mark.parametrize("size,n_poses,scene_seed", [((160, 120), 4, 11), ((320, 240), 3, 12)])
def test_matches_reference_raycaster(size, n_poses, scene_seed):
    scene = generate_scene(scene_seed)
    spec = RenderSpec(size[0], size[1], 79.0, 0.88, 0.5, 5.0)
    render = jax.jit(jax.vmap(partial(render_view, spec), in_axes=(None, 0, 0, 0)))
    x, z, yaw = random_poses(scene, n_poses, scene_seed)
    views = render(jnp.asarray(pack_scene(scene)), jnp.asarray(x, jnp.float32), jnp.asarray(z, jnp.float32),
                   jnp.asarray(yaw, jnp.float32))
    seen_objects = 0
    for i in range(n_poses):
        ref_d, ref_s, ref_i = reference_render(scene, spec, float(x[i]), float(z[i]), float(yaw[i]))
        depth = np.asarray(views.depth[i])
        assert depth.shape == (size[1], size[0]) and depth.dtype == np.float32
        depth_ok = np.abs(depth - ref_d) <= DEPTH_TOL_M
        assert depth_ok.mean() >= 0.99, f"pose {i}: depth agrees on {depth_ok.mean():.4f}"
        assert (np.asarray(views.semantic[i]) == ref_s).mean() >= 0.99
        assert (np.asarray(views.instance[i]) == ref_i).mean() >= 0.99
        assert len(np.unique(ref_d)) > 10  # the view is not degenerate
        seen_objects += int((ref_s > 0).any())
    assert seen_objects >= 1


def test_depth_range_and_colours():
    scene = generate_scene(5)
    spec = RenderSpec(160, 120, 79.0, 0.88, 0.5, 5.0)
    x, z, yaw = random_poses(scene, 8, 5)
    views = jax.vmap(partial(render_view, spec), in_axes=(None, 0, 0, 0))(
        jnp.asarray(pack_scene(scene)), jnp.asarray(x, jnp.float32), jnp.asarray(z, jnp.float32),
        jnp.asarray(yaw, jnp.float32))
    depth, sem, rgb = np.asarray(views.depth), np.asarray(views.semantic), np.asarray(views.rgb).astype(float)
    assert depth.min() >= 0.5 and depth.max() <= 5.0
    assert rgb.shape == (8, 120, 160, 3)
    # object pixels carry their category colour, darkened by distance only
    for c in np.unique(sem[sem > 0]):
        ref = np.asarray(CATEGORY_COLORS[c], float)
        px = rgb[sem == c]
        scale = (px @ ref) / (ref @ ref)
        assert np.all(scale > 0.3) and np.all(scale <= 1.01)
        assert np.abs(px - scale[:, None] * ref).max() <= 2.5
    assert len(np.unique(sem)) >= 3


def test_camera_inside_scene_sees_floor_and_ceiling_planes():
    """Looking straight along a long free corridor of an empty scene: floor and ceiling depths
    are the exact plane intersections."""
    base = generate_scene(0)
    n = GRID_CELLS
    height = np.full((n, n), CEILING_M, np.float32)
    height[20:300, 20:300] = 0.0
    room = np.where(height == 0, 0, base.room.clip(min=0)).astype(np.int32)
    empty = type(base)(height, np.zeros_like(base.category), np.zeros_like(base.instance), room,
                       base.rooms, (), 0)
    spec = RenderSpec(64, 48, 79.0, 0.88, 0.5, 5.0)
    x, z = cell_to_world(160.0, 160.0)
    views = render_view(spec, jnp.asarray(pack_scene(empty)), jnp.float32(x), jnp.float32(z), jnp.float32(0.3))
    depth = np.asarray(views.depth)
    t = (spec.height / 2 - 0.5 - np.arange(spec.height)) / spec.focal_px
    bottom = np.clip(-0.88 / t[-1], 0.5, 5.0)
    top = np.clip((CEILING_M - 0.88) / t[0], 0.5, 5.0)
    np.testing.assert_allclose(depth[-1], bottom, rtol=1e-5)
    np.testing.assert_allclose(depth[0], top, rtol=1e-5)
    assert np.all(np.asarray(views.semantic) == 0)
    assert CELL_M == 0.05
