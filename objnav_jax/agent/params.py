"""The agent's static parameters from a Config, shared by the host loop and the jitted rollout:
built once, when a driver is built; nothing reads the config during a step."""

from __future__ import annotations

import zlib

from objnav_jax.agent.kernels import FrontierParams
from objnav_jax.agent.map_config import map_spec, planner_params
from objnav_jax.agent.navigation import NavParams
from objnav_jax.agent.rules import Rules
from objnav_jax.agent.selectors.registry import SelectorInfo
from objnav_jax.agent.step import StepParams
from objnav_jax.categories import ALL_CATEGORIES, category_for_name, category_id
from objnav_jax.config import Config
from objnav_jax.maps import CATEGORY_OFFSET, MapSpec
from objnav_jax.sim.types import Episode, EpisodeError

__all__ = [
    "BLACKLIST_RADIUS_M",
    "NEAR_RADIUS_M",
    "VALUE_RADIUS_M",
    "decision_rules",
    "episode_salt",
    "frontier_params",
    "our_category",
    "step_params",
    "target_channel",
]

VALUE_RADIUS_M = 0.5  # value selector: max of the value map within this of a frontier
NEAR_RADIUS_M = 2.0  # lm selector: categories mapped within this of a frontier
BLACKLIST_RADIUS_M = 0.5  # a given-up goal excludes frontiers this close


def frontier_params(cfg: Config, spec: MapSpec) -> FrontierParams:
    res = spec.resolution_m
    return FrontierParams(
        cfg.agent.max_frontiers,
        cfg.agent.min_frontier_size,
        max(1, round(VALUE_RADIUS_M / res)),
        max(1, round(NEAR_RADIUS_M / res)),
        min(len(ALL_CATEGORIES), spec.num_channels - CATEGORY_OFFSET),
    )


def decision_rules(cfg: Config, spec: MapSpec, nav: NavParams) -> Rules:
    # the target goal zone is the target dilated by dilation + 1 fine cells: add that back
    return Rules.from_config(cfg.agent, (nav.dilation_cells + 1) * spec.resolution_m, nav.planner.resolution_m)


def step_params(cfg: Config, info: SelectorInfo) -> StepParams:
    """The per-slot step's static parameters for ``cfg`` and its selector."""
    spec = map_spec(cfg)
    nav = NavParams.from_config(cfg)
    return StepParams(
        spec=spec,
        nav=nav,
        planner=planner_params(cfg),
        frontier=frontier_params(cfg, spec),
        rules=decision_rules(cfg, spec, nav),
        value_mode=cfg.map.value_fusion if info.needs.value_map else None,
        decay=float(cfg.map.value_decay),
        explores=info.explores,
        blacklist_radius_cells=BLACKLIST_RADIUS_M / spec.resolution_m,
    )


def our_category(category: str) -> str:
    """Our name of an episode's goal category, accepting the datasets' spellings (HSSD's
    ``couch`` -> ``sofa``, MP3D's ``tv`` -> ``tv_monitor``); EpisodeError if it has none of ours.
    The agent speaks to the models in these names (target descriptions, prompts)."""
    if category in ALL_CATEGORIES:
        return category
    found = category_for_name(category)
    if not found:
        raise EpisodeError(f"episode category {category!r} maps to none of objnav-jax's categories")
    return ALL_CATEGORIES[found - 1]


def target_channel(category: str, num_channels: int | None = None) -> int:
    """The map channel of an episode's goal category (any spelling :func:`our_category` takes):
    ``CATEGORY_OFFSET + id - 1`` (cushion, id 18: channel 21). EpisodeError where it is not below
    ``num_channels`` (a map without it: the episode could never see its target)."""
    channel = CATEGORY_OFFSET + category_id(our_category(category)) - 1
    if num_channels is not None and channel >= num_channels:
        raise EpisodeError(f"episode category {category!r} needs map channel {channel}, beyond "
                           f"map.num_channels={num_channels} (map.num_channels: auto maps it)")
    return channel


def episode_salt(ep: Episode) -> int:
    """u32 of the episode's identity: the per-episode random streams (Random Walking, noise)."""
    return zlib.crc32(f"{ep.scene_id}::{ep.episode_id}".encode()) & 0xFFFFFFFF
