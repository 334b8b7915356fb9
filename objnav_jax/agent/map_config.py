"""The app's adapters to ``objnav_jax.maps``: its MapSpec and PlannerParams from a Config."""

from __future__ import annotations

from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path

from objnav_jax.categories import NUM_CATEGORIES, category_for_name, category_list
from objnav_jax.config import Config, ConfigError
from objnav_jax.maps import CATEGORY_OFFSET, MapInputError, MapSpec, PlannerParams

__all__ = ["channels_for", "map_spec", "num_channels", "planner_params"]


def channels_for(categories: Iterable[str]) -> int:
    """C of ``map.num_channels: auto`` for goal categories (any spelling): 4 + the highest category
    id among them and the built-in sixteen (ids of categories that map to nothing are ignored)."""
    return CATEGORY_OFFSET + max([NUM_CATEGORIES, *(category_for_name(c) for c in categories)])


@lru_cache(maxsize=8)
def _file_channels(path: str, mtime_ns: int, size: int) -> int:
    from objnav_jax.sim.episodes import read_episodes

    return channels_for({ep.object_category for ep in read_episodes(path)})


def num_channels(cfg: Config) -> int:
    """C of ``cfg``: ``map.num_channels``, or for ``auto`` :func:`channels_for` the dataset's goal
    categories: the episode file's (read once per process), the built-in homes' from the config.
    A run resolves it once in preflight (``objnav_jax.eval.preflight.prepare``); this is the same
    number where a config reaches the agent unresolved (a worker, a script)."""
    c = cfg.map.num_channels
    if c != "auto":
        return int(c)
    if not cfg.dataset.path:
        return channels_for(category_list(cfg.dataset.extra_categories))
    try:
        st = Path(cfg.dataset.path).stat()
    except OSError:
        return channels_for(())
    return _file_channels(str(cfg.dataset.path), st.st_mtime_ns, st.st_size)


def map_spec(cfg: Config) -> MapSpec:
    """The MapSpec of ``cfg.map`` and ``cfg.sim``; a bad combination is a ConfigError."""
    m, s = cfg.map, cfg.sim
    try:
        return MapSpec(
            rows=m.size_cells,
            cols=m.size_cells,
            resolution_m=m.resolution_m,
            num_channels=num_channels(cfg),
            width=s.width,
            height=s.height,
            hfov_deg=s.hfov_deg,
            camera_height_m=s.camera_height_m,
            min_depth_m=s.min_depth_m,
            max_depth_m=s.max_depth_m,
            obstacle_min_height_m=m.obstacle_min_height_m,
            obstacle_max_height_m=m.obstacle_max_height_m,
            explored_radius_m=m.explored_radius_m,
        )
    except MapInputError as err:
        raise ConfigError(f"config map/sim: {err}") from None


def planner_params(cfg: Config) -> PlannerParams:
    """The planner of the sim's step and turn at the map's resolution, stopping within
    ``agent.stop_distance_m``."""
    res = cfg.map.resolution_m
    stop = cfg.agent.stop_distance_m
    step = max(1, round(cfg.sim.forward_step_m / res))
    try:
        return PlannerParams(
            resolution_m=res,
            step_cells=step,
            turn_angle_deg=cfg.sim.turn_angle_deg,
            stop_radius_cells=stop / res,
            collision_length_cells=step,
        )
    except MapInputError as err:
        raise ConfigError(f"config agent/sim: {err}") from None
