"""Environments and episodes.

``make_env(cfg, num_envs)`` builds the configured backend; ``load_episodes(cfg)`` reads the
configured ObjectNav v1 dataset, or generates the built-in one from ``dataset.seed``.
"""

from __future__ import annotations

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

