"""Ground truth for metrics and episode sampling: navigability and geodesic distances.

Independent of the agent's planner: the geodesic field is scikit-fmm's fast marching on a
grid four times finer than the scene's, restricted to where the agent disc fits. All arrays are [N, M] over the
scene grid (objnav_jax.sim.procedural.scene frames); distances are metres.
"""

from __future__ import annotations

import numpy as np
import skfmm
from scipy import ndimage

from objnav_jax.sim.procedural.scene_types import CELL_M, Scene, SceneObject, disc_mask, world_to_cell

__all__ = [
    "GEODESIC_UPSAMPLE",
    "OBSTACLE_MIN_M",
    "geodesic_field",
    "lookup_distance",
    "obstacles",
    "object_distance",
    "sees_object",
    "traversible",
    "view_point_cells",
]

OBSTACLE_MIN_M = 0.05  # columns taller than this block the agent (metres)
GEODESIC_UPSAMPLE = 4  # the geodesic field is computed on 1.25 cm cells (see geodesic_field)


def obstacles(scene: Scene) -> np.ndarray:
    """bool [N, M]: cells that block the agent (walls, furniture, clutter)."""
    return scene.height > OBSTACLE_MIN_M


def traversible(scene: Scene, radius_m: float) -> np.ndarray:
    """bool [N, M]: cells whose centre can hold the agent disc of ``radius_m`` without
    touching an obstacle cell (the same rule the dynamics apply at any position)."""
    return ~ndimage.binary_dilation(obstacles(scene), structure=disc_mask(radius_m))


def sees_object(scene: Scene, obj: SceneObject, cells: np.ndarray, eye_height_m: float,
                 max_targets: int = 24) -> np.ndarray:
    """bool [P]: from the centre of each cell (int [P, 2] (row, col)) at ``eye_height_m``, a
    straight line reaches the middle height of some footprint cell of ``obj`` without passing
    a column of the scene that rises above the line (other furniture, walls). The 2.5D
    counterpart of habitat's view points, from which the object is visible."""
    if not len(cells):
        return np.zeros(0, bool)
    rows, cols = np.mgrid[obj.r0 : obj.r1, obj.c0 : obj.c1]
    edge = (rows == obj.r0) | (rows == obj.r1 - 1) | (cols == obj.c0) | (cols == obj.c1 - 1)
    targets = np.stack([rows[edge], cols[edge]], 1)
    targets = targets[np.linspace(0, len(targets) - 1, min(max_targets, len(targets))).astype(int)]
    dst = targets[None, :, :].astype(np.float64) + 0.5  # [1, Q, 2] cell centres
    n, m = scene.height.shape
    out = np.zeros(len(cells), bool)
    for lo in range(0, len(cells), 128):  # [S, 128, Q] samples per chunk bound the memory
        src = cells[lo : lo + 128, None, :].astype(np.float64) + 0.5  # [P, 1, 2]
        length = np.hypot(*(dst - src).transpose(2, 0, 1)).max()
        t = np.linspace(0.0, 1.0, max(2, int(np.ceil(2 * length)) + 1))[:, None, None]  # half-cell steps
        r = np.clip(np.floor(src[..., 0] + t * (dst[..., 0] - src[..., 0])).astype(np.int64), 0, n - 1)
        c = np.clip(np.floor(src[..., 1] + t * (dst[..., 1] - src[..., 1])).astype(np.int64), 0, m - 1)
        ray = eye_height_m + t * (0.5 * obj.height_m - eye_height_m)
        own = (r >= obj.r0) & (r < obj.r1) & (c >= obj.c0) & (c < obj.c1)
        blocked = (scene.height[r, c] > ray) & ~own  # [S, P, Q]
        out[lo : lo + 128] = ~np.all(blocked.any(axis=0), axis=1)
    return out


def view_point_cells(scene: Scene, trav: np.ndarray, obj: SceneObject, max_dist_m: float,
                     stride: int, max_points: int, rng: np.random.Generator,
                     eye_height_m: float | None = None) -> np.ndarray:
    """int32 [P, 2] (row, col) traversible cells within ``max_dist_m`` of the object's footprint,
    on a lattice of ``stride`` cells, from which the object is seen (:func:`sees_object`, when
    ``eye_height_m`` is given), at most ``max_points`` (a random subset if more)."""
    pad = int(np.ceil(max_dist_m / CELL_M)) + 1
    n, m = trav.shape
    r0, r1 = max(obj.r0 - pad, 0), min(obj.r1 + pad, n)
    c0, c1 = max(obj.c0 - pad, 0), min(obj.c1 + pad, m)
    rows, cols = np.meshgrid(np.arange(r0, r1), np.arange(c0, c1), indexing="ij")
    gap_r = np.maximum(np.maximum(obj.r0 - (rows + 0.5), rows + 0.5 - obj.r1), 0.0)
    gap_c = np.maximum(np.maximum(obj.c0 - (cols + 0.5), cols + 0.5 - obj.c1), 0.0)
    near = np.hypot(gap_r, gap_c) * CELL_M <= max_dist_m
    lattice = (rows % stride == 0) & (cols % stride == 0)
    ok = near & lattice & trav[r0:r1, c0:c1]
    cells = np.stack([rows[ok], cols[ok]], axis=1).astype(np.int32)
    if eye_height_m is not None:
        cells = cells[sees_object(scene, obj, cells, eye_height_m)]
    if len(cells) > max_points:
        cells = cells[np.sort(rng.choice(len(cells), max_points, replace=False))]
    return cells


def geodesic_field(obstacle: np.ndarray, radius_m: float, goal_cells: np.ndarray,
                   upsample: int = GEODESIC_UPSAMPLE) -> np.ndarray:
    """float32 [N, M] geodesic metres from the nearest goal cell (int [P, 2] (row, col)) at
    every cell centre, for an agent disc of ``radius_m`` among the ``obstacle`` cells (bool
    [N, M]); inf where no path exists.

    Fast marching on a grid ``upsample`` times finer than the scene's: each fine cell whose
    centre keeps ``radius_m`` from every obstacle square is free, the goal is the fine cells
    around each goal cell's centre, and a cell centre reads the least of its four fine
    neighbours plus the distance to them. At the scene's own 5 cm the disc-at-cell-centre rule
    closes gaps under about 0.45 m that a 0.36 m agent passes, and paths come out 2-12 % longer
    than habitat-sim's navmesh paths on the same homes (docs/habitat.md); at 1.25 cm they agree
    within 1 %.
    """
    k = int(upsample)
    n, m = obstacle.shape
    out = np.full((n, m), np.inf, dtype=np.float32)
    cell = CELL_M / k
    fine_obstacle = np.kron(obstacle, np.ones((k, k), dtype=bool))
    # distance from each fine centre to the nearest obstacle fine centre, less half a fine cell:
    # the distance to the obstacle squares within cell / 2
    clearance = ndimage.distance_transform_edt(~fine_obstacle) * cell - cell / 2
    free = clearance >= radius_m
    goal = np.zeros_like(free)
    if len(goal_cells):
        r, c = goal_cells[:, 0] * k + k // 2, goal_cells[:, 1] * k + k // 2  # the fine cell below-right of the centre
        for dr in (-1, 0):
            for dc in (-1, 0):
                goal[r + dr, c + dc] = True
    goal &= free
    if not goal.any():
        return out
    phi = np.ma.MaskedArray(np.where(goal, 0.0, 1.0), mask=~free)
    dist = np.ma.filled(skfmm.distance(phi, dx=cell), np.inf)
    labels, _ = ndimage.label(free)  # fast marching leaves unconnected cells unmasked: drop them
    dist = np.where(np.isin(labels, np.unique(labels[goal])), dist, np.inf)
    # a cell centre is the shared corner of four fine cells, each cell * sqrt(2) / 2 away
    corners = dist.reshape(n, k, m, k)[:, k // 2 - 1:k // 2 + 1, :, k // 2 - 1:k // 2 + 1]
    out[:] = corners.min(axis=(1, 3)) + cell * np.sqrt(0.5)
    return out


def lookup_distance(field: np.ndarray, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """float32 [B] geodesic metres at world (x, z) [B]: the minimum over the 2 x 2 nearest
    cell centres of field + straight distance to that centre (exact 0 on a goal cell centre);
    inf when none of them is reachable."""
    row, col = world_to_cell(x, z)
    r0, c0 = np.floor(row - 0.5).astype(np.int64), np.floor(col - 0.5).astype(np.int64)
    n, m = field.shape
    best = np.full(np.shape(x), np.inf, dtype=np.float64)
    for dr in (0, 1):
        for dc in (0, 1):
            r, c = np.clip(r0 + dr, 0, n - 1), np.clip(c0 + dc, 0, m - 1)
            d = np.hypot(row - (r + 0.5), col - (c + 0.5)) * CELL_M
            best = np.minimum(best, field[r, c] + d)
    return best.astype(np.float32)


def object_distance(objects: list[SceneObject], x: float, z: float) -> float:
    """Horizontal metres from world (x, z) to the nearest footprint of ``objects`` (0 inside)."""
    best = np.inf
    for obj in objects:
        x0, x1, z0, z1 = obj.footprint_xz()
        dx = max(x0 - x, 0.0, x - x1)
        dz = max(z0 - z, 0.0, z - z1)
        best = min(best, float(np.hypot(dx, dz)))
    return best
