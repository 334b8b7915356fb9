"""Seeded procedural apartments: a 2.5D column grid with rooms, doorways and furniture.

:func:`generate_scene` is the generator: one random stream per seed, drawn first by the layout
(:mod:`~objnav_jax.sim.procedural.layout`: the home's outline, zones, rooms, walls and doorways)
and then by the furniture (:mod:`~objnav_jax.sim.procedural.furniture`: furniture by room type
with co-occurrence, clutter, passages kept open). The scene's types, its grid and the grid <->
world conversions live in :mod:`~objnav_jax.sim.procedural.scene_types`; this module also
offers them (and the generator's parameters) under their old names, so
``from objnav_jax.sim.procedural.scene import Scene, generate_scene, world_to_cell`` keeps
working. A change to any of these modules that changes the arrays or metadata of a seed's
scene needs a new ``dataset.GENERATOR_VERSION``.
"""

from __future__ import annotations

import numpy as np

from objnav_jax.sim.procedural.furniture import CATEGORY_SPECS, EXTRA_SPECS, PASSAGE_RADIUS_M, furnish
from objnav_jax.sim.procedural.layout import (
    MAX_AREA_M2, MAX_ROOMS, MIN_AREA_M2, MIN_ROOMS, SOCIAL_ROOM_TYPES, lay_out,
)
from objnav_jax.sim.procedural.scene_types import (
    CEILING_M, CELL_M, GRID_CELLS, ROOM_TYPES, X_MIN, Z_MIN, Room, Scene, SceneObject, cell_to_world, disc_mask,
    world_to_cell,
)

__all__ = [
    "CATEGORY_SPECS",
    "CEILING_M",
    "CELL_M",
    "EXTRA_SPECS",
    "GRID_CELLS",
    "MAX_AREA_M2",
    "MAX_ROOMS",
    "MIN_AREA_M2",
    "MIN_ROOMS",
    "PASSAGE_RADIUS_M",
    "ROOM_TYPES",
    "SOCIAL_ROOM_TYPES",
    "X_MIN",
    "Z_MIN",
    "Room",
    "Scene",
    "SceneObject",
    "cell_to_world",
    "disc_mask",
    "generate_scene",
    "world_to_cell",
]


def generate_scene(seed: int, extra: tuple[str, ...] = ()) -> Scene:
    """A deterministic apartment for ``seed`` (same seed, same arrays and metadata), also holding
    the ``extra`` categories (names of ``EXTRA_SPECS``; without them, the same home as ever)."""
    rng = np.random.default_rng(seed)
    height, room_map, rooms, keep_free = lay_out(rng)
    category = np.zeros((GRID_CELLS, GRID_CELLS), dtype=np.int32)
    instance = np.zeros((GRID_CELLS, GRID_CELLS), dtype=np.int32)
    objects = furnish(rng, height, category, instance, rooms, keep_free, tuple(extra))
    return Scene(height, category, instance, room_map, rooms, objects, int(seed))
