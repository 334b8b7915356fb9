"""Synthetic occupancy maps for the planning and frontier tests and scripts/bench_maps.py.

Every generator takes a ``numpy.random.Generator`` and returns host numpy arrays; cells are
5 cm at the defaults, so a 600 x 600 map is 30 m x 30 m.

* :func:`apartment`: rooms split off recursively, 3-cell walls, 18-cell doors, furniture blocks.
* :func:`maze`: a perfect maze (random depth-first search), corridors ``corridor`` cells wide.
* :func:`open_map`: a few scattered obstacles on open floor.
* :func:`explored_from_views`: an explored mask from disks around random free view points.
"""

from __future__ import annotations

import numpy as np

__all__ = ["apartment", "explored_from_views", "maze", "open_map", "random_goal"]


def _split(rng: np.random.Generator, walls: np.ndarray, r0: int, r1: int, c0: int, c1: int,
           min_room: int, wall: int, door: int) -> None:
    """Split the room [r0, r1) x [c0, c1) by a wall with a door, recursively (in place)."""
    h, w = r1 - r0, c1 - c0
    can_rows, can_cols = h >= 2 * min_room + wall, w >= 2 * min_room + wall
    if not (can_rows or can_cols):
        return
    horizontal = can_rows and (not can_cols or h >= w)
    if horizontal:
        r = int(rng.integers(r0 + min_room, r1 - min_room - wall + 1))
        walls[r:r + wall, c0:c1] = True
        d = int(rng.integers(c0, max(c0 + 1, c1 - door)))
        walls[r:r + wall, d:d + door] = False
        _split(rng, walls, r0, r, c0, c1, min_room, wall, door)
        _split(rng, walls, r + wall, r1, c0, c1, min_room, wall, door)
    else:
        c = int(rng.integers(c0 + min_room, c1 - min_room - wall + 1))
        walls[r0:r1, c:c + wall] = True
        d = int(rng.integers(r0, max(r0 + 1, r1 - door)))
        walls[d:d + door, c:c + wall] = False
        _split(rng, walls, r0, r1, c0, c, min_room, wall, door)
        _split(rng, walls, r0, r1, c + wall, c1, min_room, wall, door)


def apartment(rng: np.random.Generator, n: int = 600, m: int = 600, min_room: int = 60,
              wall: int = 3, door: int = 18, furniture: int = 12) -> np.ndarray:
    """bool [n, m] traversible map of an apartment: outside the outer wall is not traversible."""
    walls = np.ones((n, m), bool)
    margin_r, margin_c = n // 12, m // 12
    r0, r1, c0, c1 = margin_r, n - margin_r, margin_c, m - margin_c
    walls[r0 + wall:r1 - wall, c0 + wall:c1 - wall] = False
    _split(rng, walls, r0 + wall, r1 - wall, c0 + wall, c1 - wall, min_room, wall, door)
    for _ in range(furniture):
        h, w = (int(v) for v in rng.integers(8, 30, size=2))
        r, c = int(rng.integers(r0, r1 - h)), int(rng.integers(c0, c1 - w))
        walls[r:r + h, c:c + w] = True
    return ~walls


def maze(rng: np.random.Generator, n: int = 600, m: int = 600, corridor: int = 16, wall: int = 4) -> np.ndarray:
    """bool [n, m] traversible map of a perfect maze (one path between any two corridors)."""
    pitch = corridor + wall
    gr, gc = (n - wall) // pitch, (m - wall) // pitch
    free = np.zeros((n, m), bool)
    seen = np.zeros((gr, gc), bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    while stack:
        r, c = stack[-1]
        top, left = wall + r * pitch, wall + c * pitch
        free[top:top + corridor, left:left + corridor] = True
        nbrs = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
                if 0 <= r + dr < gr and 0 <= c + dc < gc and not seen[r + dr, c + dc]]
        if not nbrs:
            stack.pop()
            continue
        nr, nc = nbrs[int(rng.integers(len(nbrs)))]
        seen[nr, nc] = True
        t2, l2 = wall + nr * pitch, wall + nc * pitch
        free[min(top, t2):max(top, t2) + corridor, min(left, l2):max(left, l2) + corridor] = True
        stack.append((nr, nc))
    return free


def open_map(rng: np.random.Generator, n: int = 600, m: int = 600, obstacles: int = 30) -> np.ndarray:
    """bool [n, m] traversible open floor with ``obstacles`` random boxes."""
    free = np.ones((n, m), bool)
    for _ in range(obstacles):
        h, w = (int(v) for v in rng.integers(4, max(5, n // 12), size=2))
        r, c = int(rng.integers(0, n - h)), int(rng.integers(0, m - w))
        free[r:r + h, c:c + w] = False
    return free


def random_goal(rng: np.random.Generator, free: np.ndarray, radius: int = 0) -> np.ndarray:
    """bool goal mask: a square of half-side ``radius`` around a random free cell."""
    cells = np.argwhere(free)
    r, c = cells[int(rng.integers(len(cells)))]
    goal = np.zeros_like(free)
    goal[max(0, r - radius):r + radius + 1, max(0, c - radius):c + radius + 1] = True
    return goal


def explored_from_views(rng: np.random.Generator, free: np.ndarray, views: int = 12,
                        radius: int = 60) -> np.ndarray:
    """bool explored mask: disks of ``radius`` cells around ``views`` random free cells."""
    n, m = free.shape
    cells = np.argwhere(free)
    rows, cols = np.ogrid[:n, :m]
    explored = np.zeros((n, m), bool)
    for r, c in cells[rng.integers(len(cells), size=views)]:
        explored |= (rows - r) ** 2 + (cols - c) ** 2 <= radius * radius
    return explored
