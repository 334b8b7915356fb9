"""The agent's static parameters from a Config, shared by the host loop and the jitted rollout."""

from __future__ import annotations

import zlib

from objnav_jax.agent.decide import Rules
from objnav_jax.agent.kernels import FrontierParams
from objnav_jax.agent.navigation import NavParams
from objnav_jax.categories import CATEGORIES, category_id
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
        min(len(CATEGORIES), spec.num_channels - CATEGORY_OFFSET),
    )


def decision_rules(cfg: Config, spec: MapSpec, nav: NavParams) -> Rules:
    # the target goal zone is the target dilated by dilation + 1 fine cells: add that back
    return Rules.from_config(cfg.agent, (nav.dilation_cells + 1) * spec.resolution_m, nav.planner.resolution_m)


def target_channel(category: str) -> int:
    """The map channel of an episode's goal category, accepting the datasets' spellings (HSSD's
    ``couch``, MP3D's ``tv``); EpisodeError if it has none of ours."""
    if category in CATEGORIES:
        return CATEGORY_OFFSET + category_id(category) - 1
    from objnav_jax.sim.habitat.semantics import category_for_name  # pure Python, no habitat_sim

    found = category_for_name(category)
    if not found:
        raise EpisodeError(f"episode category {category!r} maps to none of objnav-jax's categories")
    return CATEGORY_OFFSET + found - 1


def episode_salt(ep: Episode) -> int:
    """u32 of the episode's identity: the per-episode random streams (Random Walking, noise)."""
    return zlib.crc32(f"{ep.scene_id}::{ep.episode_id}".encode()) & 0xFFFFFFFF
