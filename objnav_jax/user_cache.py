"""The folders of objnav-jax's caches in the user's cache directory (settings ``auto`` / a path /
``none``): JAX's compiled programs (``eval.compile_cache``) and the simulator's ground-truth
geodesic fields (``sim.ground_truth_cache``). Both hold only what can be recomputed."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_dir"]


def cache_dir(setting: str, name: str) -> Path | None:
    """The folder of ``setting``: ``auto`` -> ``$XDG_CACHE_HOME/objnav-jax/<name>`` (default
    ``~/.cache``), ``none`` or empty -> None, anything else a path (``~`` expanded)."""
    if setting in ("", "none"):
        return None
    if setting == "auto":
        return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "objnav-jax" / name
    return Path(setting).expanduser()
