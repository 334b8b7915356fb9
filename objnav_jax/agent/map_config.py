"""The app's adapters to ``objnav_jax.maps``: its MapSpec and PlannerParams from a Config."""

from __future__ import annotations

from objnav_jax.categories import category_list, channels_for
from objnav_jax.config import Config, ConfigError
from objnav_jax.maps import MapInputError, MapSpec, PlannerParams

__all__ = ["map_spec", "num_channels", "planner_params"]


def num_channels(cfg: Config) -> int:
    """C of ``cfg``: ``map.num_channels``; ``auto`` is resolved from the dataset by the
    evaluators before an agent is built (``objnav_jax.eval.preflight.prepare``, and
    ``BatchEvaluator`` through ``objnav_jax.sim.dataset_num_channels``); left unresolved (a
    script building an agent directly) it is the built-in homes' count: 4 + the sixteen and
    ``dataset.extra_categories``."""
    c = cfg.map.num_channels
    return int(c) if c != "auto" else channels_for(category_list(cfg.dataset.extra_categories))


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
