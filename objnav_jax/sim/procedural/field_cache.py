"""Ground-truth geodesic fields kept on disk, addressed by their inputs' content.

A field (ground_truth.geodesic_field, ~0.35 s of fast marching on 1.25 cm cells) depends only on
the scene's obstacles, the agent radius and the goal cells; the file is named by a hash of
those bytes and of ``FIELD_VERSION``, so a cached field can never belong to other inputs. The
dataset generator computes every field for its start sampling and leaves it here, so an
evaluation (and each Table I row after the first) reads them instead of recomputing them.
A file that cannot be read is recomputed and replaced.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from objnav_jax.sim.procedural import ground_truth as gt

__all__ = ["FIELD_VERSION", "FieldCache"]

FIELD_VERSION = 1  # bump when geodesic_field's algorithm changes


class FieldCache:
    """``field(obstacle, radius_m, goal_cells)``: ground_truth.geodesic_field, read from
    ``folder`` when there (None: always computed, nothing written)."""

    def __init__(self, folder: Path | None):
        self.folder = None if folder is None else Path(folder)
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(obstacle: np.ndarray, radius_m: float, goal_cells: np.ndarray) -> str:
        h = hashlib.sha256()
        h.update(f"v{FIELD_VERSION}-{gt.GEODESIC_UPSAMPLE}-{float(radius_m)!r}-{obstacle.shape}".encode())
        h.update(np.ascontiguousarray(obstacle, bool).tobytes())
        h.update(np.ascontiguousarray(goal_cells, np.int64).tobytes())
        return h.hexdigest()[:40]

    def field(self, obstacle: np.ndarray, radius_m: float, goal_cells: np.ndarray) -> np.ndarray:
        """float32 [N, M] geodesic metres to the nearest goal cell (see ground_truth.geodesic_field)."""
        path = None if self.folder is None else self.folder / f"{self.key(obstacle, radius_m, goal_cells)}.npz"
        if path is not None and path.is_file():
            try:
                with np.load(path) as data:
                    field = data["field"]
                if field.shape == obstacle.shape and field.dtype == np.float32:
                    self.hits += 1
                    return field
            except (OSError, ValueError, KeyError, zipfile.BadZipFile):  # torn or foreign file: recompute it
                pass
        self.misses += 1
        field = gt.geodesic_field(obstacle, radius_m, goal_cells)
        if path is not None:
            self._write(path, field)
        return field

    @staticmethod
    def _write(path: Path, field: np.ndarray) -> None:
        """Atomically (a temporary file renamed): a reader never sees half a file."""
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
            with os.fdopen(fd, "wb") as f:
                np.savez_compressed(f, field=field)
            os.replace(tmp, path)
        except OSError:  # a read-only or full cache only costs the recomputation
            pass
