"""JAX's persistent compilation cache: the agent's kernels compile once per machine, not once
per run (``eval.compile_cache``: ``auto`` = the user's cache directory, a path, or ``none``)."""

from __future__ import annotations

from pathlib import Path

from objnav_jax.user_cache import cache_dir

__all__ = ["compile_cache_dir", "enable_compile_cache"]


def compile_cache_dir(setting: str) -> Path | None:
    """The folder of ``setting``: ``auto`` -> ``$XDG_CACHE_HOME/objnav-jax/jax`` (default
    ``~/.cache``), ``none`` or empty -> None, anything else a path (``~`` expanded)."""
    return cache_dir(setting, "jax")


def enable_compile_cache(setting: str) -> Path | None:
    """Point JAX's persistent cache at the folder of ``setting`` (before the first compilation
    of the process; later calls with the same folder are no-ops). Every program is cached: the
    agent's kernels compile in 0.1-5 s each, under JAX's default 1 s threshold for many."""
    path = compile_cache_dir(setting)
    if path is None:
        return None
    import jax

    path.mkdir(parents=True, exist_ok=True)
    if jax.config.jax_compilation_cache_dir != str(path):
        jax.config.update("jax_compilation_cache_dir", str(path))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path
