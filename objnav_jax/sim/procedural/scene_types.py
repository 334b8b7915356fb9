"""A procedural scene's types and its grid: :class:`Scene`, :class:`Room`, :class:`SceneObject`,
the grid constants and the only grid <-> world conversions.

A scene is a fixed ``GRID_CELLS x GRID_CELLS`` grid of ``CELL_M`` cells (16 m x 16 m) so that
every scene batches with one shape. Each cell is a solid column standing on the floor:

* ``height``   float32 [N, M] column height in metres (0 = floor, ``CEILING_M`` = wall / outside)
* ``category`` int32   [N, M] object category id (objnav_jax.categories, 0 = none)
* ``instance`` int32   [N, M] object instance id (1.., 0 = wall, floor, clutter)
* ``room``     int32   [N, M] index into ``rooms`` (walls belong to a room beside them), -1 outside

Grid <-> world (habitat frame, y up): cell (row, col) covers world
``x in [X_MIN + col * CELL_M, X_MIN + (col + 1) * CELL_M)`` and
``z in [Z_MIN + row * CELL_M, ...)``; :func:`cell_to_world` and :func:`world_to_cell` are the
only conversions. The floor is at y = 0.

The generator (:func:`objnav_jax.sim.procedural.scene.generate_scene`) builds on this module;
this module imports none of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "CELL_M",
    "CEILING_M",
    "GRID_CELLS",
    "ROOM_TYPES",
    "X_MIN",
    "Z_MIN",
    "Room",
    "Scene",
    "SceneObject",
    "cell_to_world",
    "disc_mask",
    "world_to_cell",
]

GRID_CELLS = 320  # N = M
CELL_M = 0.05  # metres per cell
X_MIN = -GRID_CELLS * CELL_M / 2  # world x of the grid's left edge (col 0), metres
Z_MIN = -GRID_CELLS * CELL_M / 2  # world z of the grid's top edge (row 0), metres
CEILING_M = 2.6  # ceiling and wall height, metres
ROOM_TYPES = ("living_room", "kitchen", "bedroom", "bathroom", "dining_room", "office", "hallway")


@dataclass(frozen=True)
class Room:
    """An axis-aligned room: cell bounds of its floor, rows [r0, r1) and cols [c0, c1)."""

    index: int
    type: str
    r0: int
    r1: int
    c0: int
    c1: int


@dataclass(frozen=True)
class SceneObject:
    """A furniture item: its cells are rows [r0, r1), cols [c0, c1)."""

    instance_id: int
    category: str
    room: int
    r0: int
    r1: int
    c0: int
    c1: int
    height_m: float

    def footprint_xz(self) -> tuple[float, float, float, float]:
        """World (x_min, x_max, z_min, z_max) of the footprint, metres."""
        return (X_MIN + self.c0 * CELL_M, X_MIN + self.c1 * CELL_M, Z_MIN + self.r0 * CELL_M, Z_MIN + self.r1 * CELL_M)

    def center_xyz(self) -> tuple[float, float, float]:
        """World centre of the object's box, metres."""
        x0, x1, z0, z1 = self.footprint_xz()
        return ((x0 + x1) / 2, self.height_m / 2, (z0 + z1) / 2)


@dataclass(frozen=True)
class Scene:
    """One apartment (see the module docstring for the arrays' meaning and frames)."""

    height: np.ndarray
    category: np.ndarray
    instance: np.ndarray
    room: np.ndarray
    rooms: tuple[Room, ...]
    objects: tuple[SceneObject, ...]
    seed: int = 0

    def object_by_instance(self, instance_id: int) -> SceneObject:
        for obj in self.objects:
            if obj.instance_id == instance_id:
                return obj
        raise KeyError(instance_id)


def cell_to_world(row: np.ndarray, col: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World (x, z) metres of cell coordinates (float rows/cols; +0.5 gives cell centres)."""
    return X_MIN + np.asarray(col) * CELL_M, Z_MIN + np.asarray(row) * CELL_M


def world_to_cell(x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Float cell coordinates (row, col) of world (x, z); the cell index is the floor."""
    return (np.asarray(z) - Z_MIN) / CELL_M, (np.asarray(x) - X_MIN) / CELL_M


def disc_mask(radius_m: float) -> np.ndarray:
    """bool [2k + 1, 2k + 1], centred: the cells whose square comes nearer than ``radius_m`` to
    the centre of the middle cell (a disc at a cell centre overlaps exactly these)."""
    k = int(np.ceil(radius_m / CELL_M)) + 1
    gap = np.maximum(np.abs(np.arange(-k, k + 1)) - 0.5, 0.0) * CELL_M
    return gap[:, None] ** 2 + gap[None, :] ** 2 < radius_m**2
