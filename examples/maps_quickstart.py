"""objnav_jax.maps on its own: fuse depth frames, find frontiers, plan the next action, save a PNG.

Needs only the core install (``pip install objnav-jax``: jax, numpy, pillow). The depth frames
come from a tiny ray caster of a box-shaped room with one labelled pillar, so nothing is
downloaded. Run:

    python examples/maps_quickstart.py --out maps_quickstart.png
"""

from __future__ import annotations

import argparse
import math

import jax
import jax.numpy as jnp
import numpy as np
from PIL import Image

import objnav_jax.maps as maps

ROOM = (-3.0, -2.0, 6.0, 2.5)  # x0, y0, x1, y1 (m): the walls; the far wall lies beyond max_depth
PILLAR = (1.2, 0.8, 1.6, 1.2)  # an object of category 1 (a 40 cm square pillar)
SPEC = maps.MapSpec(rows=240, cols=240)  # 12 m x 12 m at 5 cm; a 160 x 120 camera (defaults)


def _hit_room(p: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Distance along rays d [W, 2] from p [2] to the inside of the room's walls."""
    x0, y0, x1, y1 = ROOM
    with np.errstate(divide="ignore"):
        tx = np.where(d[:, 0] > 0, (x1 - p[0]) / d[:, 0], (x0 - p[0]) / d[:, 0])
        ty = np.where(d[:, 1] > 0, (y1 - p[1]) / d[:, 1], (y0 - p[1]) / d[:, 1])
    return np.minimum(np.abs(tx), np.abs(ty))


def _hit_box(p: np.ndarray, d: np.ndarray, box) -> np.ndarray:
    """Distance along rays to a solid axis-aligned box (slab test); inf where they miss it."""
    lo, hi = np.array(box[:2]), np.array(box[2:])
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (lo - p) / d, (hi - p) / d
    near = np.nanmax(np.minimum(t0, t1), axis=1)
    far = np.nanmin(np.maximum(t0, t1), axis=1)
    return np.where((far >= near) & (near > 0), near, np.inf)


def render(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Depth f32 [H, W] (z-depth, m; max_depth_m where nothing is in range) and semantic i32
    [H, W] (1 on the pillar) of a camera at pose (x, y, theta); walls are floor-to-ceiling."""
    u = np.arange(SPEC.width) + 0.5 - SPEC.width / 2
    off = np.arctan(u / SPEC.focal_px)  # ray angle right of the optical axis
    angle = pose[2] - off
    d = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    wall, pillar = _hit_room(pose[:2], d), _hit_box(pose[:2], d, PILLAR)
    z = np.minimum(wall, pillar) * np.cos(off)
    z = np.where(z < SPEC.max_depth_m, z, SPEC.max_depth_m).astype(np.float32)
    depth = np.repeat(z[None], SPEC.height, axis=0)
    semantic = np.repeat((pillar < wall)[None].astype(np.int32), SPEC.height, axis=0)
    return depth, semantic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="maps_quickstart.png", help="PNG to write")
    args = parser.parse_args()

    fuse = jax.jit(maps.fuse, static_argnums=0, donate_argnums=1)
    state = maps.init_map(SPEC)
    for k in range(12):  # look around in place: 12 turns of 30 degrees
        pose = np.array([0.0, 0.0, k * math.radians(30.0)], np.float32)
        depth, semantic = render(pose)
        state = fuse(SPEC, state, depth, semantic, pose)

    grid = state.grid
    obstacle, explored = grid[maps.OBSTACLE] > 0, grid[maps.EXPLORED] > 0
    found = maps.frontiers(explored & ~obstacle, explored, max_frontiers=8, min_size=5)
    row, col = (float(v) for v in found.points[0])
    print(f"frontiers: {int(found.valid.sum())} (the largest: {int(found.sizes[0])} cells around cell ({row:.1f}, {col:.1f}))")

    # plan to the largest frontier through explored free space and unexplored cells
    agent = grid[maps.CURRENT] > 0
    traversible = maps.traversible_from_masks(obstacle, explored, agent, dilation_cells=3)
    goal = jnp.zeros(obstacle.shape, bool).at[tuple(jnp.floor(found.points[0]).astype(int))].set(True)
    distance = maps.geodesic_distance(traversible, goal)
    start = maps.pose_to_cell(SPEC, pose)
    names = {maps.STOP: "stop", maps.MOVE_FORWARD: "move_forward", maps.TURN_LEFT: "turn_left", maps.TURN_RIGHT: "turn_right"}
    action = int(maps.next_action(distance, pose, params=maps.PlannerParams(resolution_m=SPEC.resolution_m)))
    here = distance[tuple(np.floor(start).astype(int))]
    print(f"geodesic distance to it: {float(here) * SPEC.resolution_m:.2f} m; next action: {names[action]}")
    print(f"pillar cells on the map: {int(grid[maps.CATEGORY_OFFSET].sum())}")

    image = np.array(maps.semantic_map_image(grid))  # a writable copy
    for r, c in np.asarray(found.points)[np.asarray(found.valid)].astype(int):
        image[max(r - 2, 0): r + 3, max(c - 2, 0): c + 3] = (0, 90, 255)  # frontier points in blue
    Image.fromarray(np.repeat(np.repeat(image, 2, axis=0), 2, axis=1)).save(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
