"""Environments and episodes.

``make_env(cfg, num_envs)`` builds the configured backend; ``dataset_num_channels(cfg)`` is
the map's channel count the dataset's goal categories need; ``load_episodes(cfg)`` reads the
configured ObjectNav v1 dataset, or generates the built-in one from ``dataset.seed``.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from objnav_jax.sim.types import (
    ACTION_MOVE_FORWARD,
    ACTION_NAMES,
    ACTION_STOP,
    ACTION_TURN_LEFT,
    ACTION_TURN_RIGHT,
    BatchedEnv,
    Episode,
    EpisodeError,
    ObjectGoal,
    Observation,
    StepResult,
)

if TYPE_CHECKING:
    from objnav_jax.config import Config

__all__ = [
    "ACTION_MOVE_FORWARD",
    "ACTION_NAMES",
    "ACTION_STOP",
    "ACTION_TURN_LEFT",
    "ACTION_TURN_RIGHT",
    "BatchedEnv",
    "Episode",
    "EpisodeError",
    "ObjectGoal",
    "Observation",
    "StepResult",
    "dataset_num_channels",
    "load_episodes",
    "make_env",
]


def make_env(cfg: "Config", num_envs: int | None = None) -> BatchedEnv:
    """The configured backend with ``num_envs`` slots (default ``cfg.sim.num_envs``)."""
    n = cfg.sim.num_envs if num_envs is None else num_envs
    if cfg.sim.backend == "procedural":
        from objnav_jax.sim.procedural.env import ProceduralEnv

        return ProceduralEnv(cfg, n)
    if cfg.sim.backend == "habitat":
        from objnav_jax.sim.habitat.env import HabitatEnv

        return HabitatEnv(cfg, n)
    raise EpisodeError(f"sim.backend: unknown backend {cfg.sim.backend!r}")


@lru_cache(maxsize=8)
def _file_channels(path: str, mtime_ns: int, size: int) -> int:
    from objnav_jax.categories import channels_for
    from objnav_jax.sim.episodes import read_episodes

    return channels_for({ep.object_category for ep in read_episodes(path)})


def dataset_num_channels(cfg: Config) -> int:
    """Map channels C of ``cfg``: ``map.num_channels``, or for ``auto``
    ``objnav_jax.categories.channels_for`` the dataset's goal categories: those of the episode
    file (read once per process per file version), or the built-in homes' (the sixteen and
    ``dataset.extra_categories``). 20 for HM3D / HSSD / the built-in homes, 30 for MP3D."""
    from objnav_jax.categories import category_list, channels_for

    c = cfg.map.num_channels
    if c != "auto":
        return int(c)
    if not cfg.dataset.path:
        return channels_for(category_list(cfg.dataset.extra_categories))
    st = Path(cfg.dataset.path).stat()
    return _file_channels(str(cfg.dataset.path), st.st_mtime_ns, st.st_size)


def load_episodes(cfg: "Config") -> list[Episode]:
    """Episodes to evaluate, in dataset order, truncated to ``dataset.max_episodes`` if set."""
    if cfg.dataset.path:
        from objnav_jax.sim.episodes import read_episodes

        episodes = read_episodes(cfg.dataset.path)
    else:
        from objnav_jax.sim.procedural.dataset import ensure_dataset

        from objnav_jax.sim.episodes import read_episodes

        episodes = read_episodes(ensure_dataset(cfg))
    if cfg.dataset.skip_multi_floor:
        from objnav_jax.sim.episodes import is_multi_floor

        episodes = [e for e in episodes if not is_multi_floor(e, cfg.dataset.floor_height_m)]
    if cfg.dataset.max_episodes:
        episodes = episodes[: cfg.dataset.max_episodes]
    return episodes

