"""Reference implementations of frontiers and geodesic distance, for tests and benchmarks only.

* numpy / OpenCV / scikit-fmm, one map at a time, written the way VLFM, L3MVN and SemExp do it:
  :func:`frontiers_cv2`, :func:`geodesic_skfmm` (SemExp's ``FMMPlanner.set_multi_goal``).
* torch-batched, SemExp / L3MVN style: :func:`frontier_cells_torch` (erosion by max-pooling the
  unexplored mask) and :func:`frontiers_torch` (torch edge map, then OpenCV components per map),
  :func:`geodesic_torch` (Bellman-Ford relaxation of the same first-order Eikonal update on the
  whole batch until nothing changes).

Frontier definition and order as objnav_jax.maps._frontiers: largest first, ties by the first
cell in raster order.
"""

from __future__ import annotations

import cv2
import numpy as np
import skfmm
import torch
import torch.nn.functional as F
from numpy import ma

__all__ = [
    "frontier_cells_cv2",
    "frontier_cells_torch",
    "frontiers_cv2",
    "frontiers_torch",
    "geodesic_skfmm",
    "geodesic_torch",
]

_KERNEL = np.ones((3, 3), np.uint8)


def frontier_cells_cv2(free: np.ndarray, explored: np.ndarray) -> np.ndarray:
    """bool [N, M]: explored free cells whose 3 x 3 erosion of ``explored`` is 0 (border: explored)."""
    eroded = cv2.erode(explored.astype(np.uint8), _KERNEL, borderType=cv2.BORDER_CONSTANT, borderValue=1)
    return free & explored & (eroded == 0)


def components_cv2(cells: np.ndarray, max_frontiers: int, min_size: int) -> tuple[np.ndarray, np.ndarray]:
    """(points f32 [k, 2] (row, col), sizes i32 [k]) of the 8-connected components of ``cells``,
    largest first, ties by first cell in raster order; moments on each component's box."""
    num, labels, stats, _ = cv2.connectedComponentsWithStats(cells.astype(np.uint8), connectivity=8)
    found = []
    for lab in range(1, num):
        x, y, w, h, area = (int(v) for v in stats[lab])
        if area < min_size:
            continue
        box = labels[y:y + h, x:x + w] == lab
        mom = cv2.moments(box.astype(np.uint8), binaryImage=True)
        first = int(np.flatnonzero(box[0])[0]) + x + y * cells.shape[1]  # first cell in raster order
        found.append((-area, first, mom["m01"] / mom["m00"] + y, mom["m10"] / mom["m00"] + x, area))
    found.sort()
    found = found[:max_frontiers]
    points = np.array([[f[2], f[3]] for f in found], np.float32).reshape(-1, 2)
    sizes = np.array([f[4] for f in found], np.int32)
    return points, sizes


def frontiers_cv2(free: np.ndarray, explored: np.ndarray, max_frontiers: int = 32,
                  min_size: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """One map: cv2.erode edge, cv2.connectedComponentsWithStats, cv2.moments (VLFM / L3MVN)."""
    return components_cv2(frontier_cells_cv2(free, explored), max_frontiers, min_size)


def frontier_cells_torch(free: torch.Tensor, explored: torch.Tensor) -> torch.Tensor:
    """bool [B, N, M]: a 3 x 3 max-pool of the unexplored mask marks cells next to unexplored
    space (zero padding: outside counts as explored), as SemExp / L3MVN find edges."""
    unexplored = (~explored).to(torch.float32).unsqueeze(1)
    near = F.max_pool2d(unexplored, kernel_size=3, stride=1, padding=1).squeeze(1) > 0
    return free & explored & near


def frontiers_torch(free: torch.Tensor, explored: torch.Tensor, max_frontiers: int = 32,
                    min_size: int = 5) -> list[tuple[np.ndarray, np.ndarray]]:
    """Batched torch edge map, then OpenCV components per map (L3MVN's split)."""
    cells = frontier_cells_torch(free, explored).numpy()
    return [components_cv2(c, max_frontiers, min_size) for c in cells]


def geodesic_skfmm(traversible: np.ndarray, goal: np.ndarray, order: int = 1) -> np.ndarray:
    """f64 [N, M] SemExp's FMMPlanner: non-traversible cells masked, goal cells 0 (unmasked),
    ``skfmm.distance(phi, dx=1)``; masked (unreachable) cells -> inf. No goal: all inf."""
    if not goal.any():
        return np.full(goal.shape, np.inf)
    phi = ma.masked_values(traversible.astype(np.float64), 0)
    phi[goal] = 0
    dist = skfmm.distance(phi, dx=1, order=order)
    return ma.filled(dist, np.inf)


def _eikonal_torch(ax: torch.Tensor, ay: torch.Tensor) -> torch.Tensor:
    a = torch.minimum(ax, ay)
    b = torch.minimum(torch.maximum(ax, ay), a + 1.0)
    return 0.5 * (a + b + torch.sqrt(2.0 - (a - b) ** 2))


def geodesic_torch(traversible: torch.Tensor, goal: torch.Tensor, max_iters: int = 100000) -> torch.Tensor:
    """f32 [B, N, M]: Jacobi (Bellman-Ford) relaxation of the first-order Eikonal update on the
    whole batch, until no cell changes; needs about as many iterations as the longest path."""
    big = 1e10
    active = traversible & ~goal
    dist = torch.where(goal, torch.zeros((), dtype=torch.float32), torch.full((), big))
    for _ in range(max_iters):
        pad = F.pad(dist, (1, 1, 1, 1), value=big)
        ax = torch.minimum(pad[:, 1:-1, :-2], pad[:, 1:-1, 2:])
        ay = torch.minimum(pad[:, :-2, 1:-1], pad[:, 2:, 1:-1])
        new = torch.where(active, torch.minimum(dist, _eikonal_torch(ax, ay)), dist)
        if torch.equal(new, dist):
            break
        dist = new
    return torch.where(dist >= 0.5 * big, torch.full((), float("inf")), dist)
