"""Scene files: one compressed ``.npz`` per scene with its arrays and JSON metadata.

Keys: ``height`` f32 [N, M], ``category`` i32 [N, M], ``instance`` i32 [N, M], ``room`` i32
[N, M] and ``meta`` (a 0-d unicode array holding JSON: format version, seed, rooms, objects).
A missing or unreadable file raises :class:`EpisodeError` naming the file.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from dataclasses import asdict
from pathlib import Path

import numpy as np

from objnav_jax.sim.procedural.scene_types import GRID_CELLS, Room, Scene, SceneObject
from objnav_jax.sim.types import EpisodeError

__all__ = ["FORMAT_VERSION", "load_scene", "save_scene", "scene_generator_version"]

FORMAT_VERSION = 1
_ARRAYS = {"height": np.float32, "category": np.int32, "instance": np.int32, "room": np.int32}
_READ_ERRORS = (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError)  # a missing or bad file


def save_scene(path: str | Path, scene: Scene, generator_version: int | None = None) -> Path:
    """Write ``scene`` to ``path`` (atomically: a temporary sibling, then ``os.replace``);
    ``generator_version``: the procedural generator that made it (see dataset.GENERATOR_VERSION)."""
    path = Path(path)
    meta = {
        "format_version": FORMAT_VERSION,
        "generator_version": generator_version,
        "seed": scene.seed,
        "rooms": [asdict(r) for r in scene.rooms],
        "objects": [asdict(o) for o in scene.objects],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **{k: getattr(scene, k) for k in _ARRAYS}, meta=np.array(json.dumps(meta)))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def scene_generator_version(path: str | Path) -> int | None:
    """The generator version stamped in a scene file; None if missing, unreadable or unstamped."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return json.loads(str(data["meta"])).get("generator_version")
    except _READ_ERRORS:
        return None


def load_scene(path: str | Path) -> Scene:
    """Read a scene file written by :func:`save_scene`; EpisodeError if missing or corrupt."""
    path = Path(path)
    if not path.is_file():
        raise EpisodeError(f"{path}: scene file not found")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: np.asarray(data[k]) for k in _ARRAYS}
            meta = json.loads(str(data["meta"]))
    except _READ_ERRORS as err:
        raise EpisodeError(f"{path}: not a readable scene file ({type(err).__name__})") from None
    for k, dtype in _ARRAYS.items():
        a = arrays[k]
        if a.shape != (GRID_CELLS, GRID_CELLS) or a.dtype != dtype:
            raise EpisodeError(f"{path}: array {k!r} has shape {a.shape} {a.dtype}, expected "
                               f"({GRID_CELLS}, {GRID_CELLS}) {np.dtype(dtype)}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise EpisodeError(f"{path}: scene format version {meta.get('format_version')!r}, expected {FORMAT_VERSION}")
    try:
        rooms = tuple(Room(**r) for r in meta["rooms"])
        objects = tuple(SceneObject(**o) for o in meta["objects"])
    except (KeyError, TypeError) as err:
        raise EpisodeError(f"{path}: bad scene metadata ({err})") from None
    return Scene(**arrays, rooms=rooms, objects=objects, seed=int(meta.get("seed", 0)))
