"""The built-in procedural simulator: seeded 2.5D apartments, a batched JAX renderer and
no-slide dynamics behind :class:`ProceduralEnv` (a BatchedEnv), ground truth by scikit-fmm,
and ObjectNav v1 datasets sampled like habitat-lab's.

Modules: ``scene`` (the generator), ``scene_types`` (the scene types, grid <-> world), ``layout``
(rooms, walls, doorways), ``furniture``, ``scene_io`` (scene files), ``render``, ``dynamics``,
``ground_truth``, ``env``, ``dataset``.
"""

from objnav_jax.sim.procedural.dataset import ensure_dataset, generate_dataset
from objnav_jax.sim.procedural.env import ProceduralEnv, SlotTruth
from objnav_jax.sim.procedural.scene import Scene, cell_to_world, generate_scene, world_to_cell
from objnav_jax.sim.procedural.scene_io import load_scene, save_scene

__all__ = [
    "ProceduralEnv",
    "Scene",
    "SlotTruth",
    "cell_to_world",
    "ensure_dataset",
    "generate_dataset",
    "generate_scene",
    "load_scene",
    "save_scene",
    "world_to_cell",
]
