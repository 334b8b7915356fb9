"""A goal category beyond the built-in sixteen is found as any other is (issue 27 item 4).

The built-in homes with ``dataset.extra_categories=cushion`` also hold floor cushions (category
id 18, MP3D's ``cushion``) and the dataset asks for them; ``map.num_channels: auto`` then gives
the map 4 + 18 = 22 channels. Frontier-nearest with ground-truth semantics runs cushion episodes
and episodes of the built-in goal categories of the same homes in one run.

Floor: cushion SR >= 4/6 and >= the built-in categories' SR - 2/6, on the first 6 episodes of
each side within 8 m geodesic (measured when this was added: 6/6 cushion, 6/6 built-in, every
episode under 190 of its 200 steps). Two episodes of slack per side leave room for benign
planner changes; an agent that cannot see cushions (fusion dropping ids above 16, a map of 20
channels, a wrong target channel) runs out of steps or stops at another object, and fails."""

from __future__ import annotations

import numpy as np
import pytest

from objnav_jax.agent.map_config import map_spec
from objnav_jax.agent.params import step_params, target_channel
from objnav_jax.agent.selectors import selector_info
from objnav_jax.categories import CATEGORY_TO_ID, GOAL_CATEGORIES
from objnav_jax.config import load_config
from objnav_jax.eval.runner import BatchEvaluator
from objnav_jax.maps import CATEGORY_OFFSET, MapSpec, fuse, init_map
from objnav_jax.sim import load_episodes

PER_SIDE = 6
MAX_GEODESIC_M = 8.0  # episodes nearest finds within 200 steps when it maps its target
FLOOR_SR, MARGIN = 4 / 6 - 1e-9, 2 / 6 + 1e-9


def _config(tmp, *extra: str):
    return load_config("configs/procedural.yaml", [
        f"sim.scenes_dir={tmp / 'scenes'}", "dataset.extra_categories=cushion", "dataset.num_scenes=6",
        "dataset.episodes_per_scene=12", "dataset.seed=7", "detection.mode=gt", "agent.selector=nearest",
        "map.size_cells=400", "sim.max_steps=200", "sim.num_envs=12", "eval.progress=false", "eval.num_pictures=0",
        *extra])


@pytest.fixture(scope="module")
def cushion_run(tmp_path_factory):
    cfg = _config(tmp_path_factory.mktemp("cushion"))
    episodes = [e for e in load_episodes(cfg) if e.geodesic_distance <= MAX_GEODESIC_M]
    cushion = [e for e in episodes if e.object_category == "cushion"][:PER_SIDE]
    builtin = [e for e in episodes if e.object_category in GOAL_CATEGORIES][:PER_SIDE]
    assert len(cushion) == PER_SIDE and len(builtin) == PER_SIDE, (len(cushion), len(builtin))
    evaluator = BatchEvaluator(cfg, num_envs=2 * PER_SIDE)
    try:
        records = list(evaluator.run(cushion + builtin))
    finally:
        evaluator.close()
    return cfg, episodes, records


def test_the_homes_hold_cushions_and_the_map_gets_their_channel(cushion_run):
    cfg, episodes, _ = cushion_run
    assert all("+cushion/" in e.scene_id for e in episodes)
    assert map_spec(cfg).num_channels == CATEGORY_OFFSET + CATEGORY_TO_ID["cushion"] == 22
    assert target_channel("cushion", 22) == 21  # the last channel: CATEGORY_OFFSET + 18 - 1
    assert step_params(cfg, selector_info("nearest")).frontier.num_categories == 18


def test_nearest_finds_cushions_as_it_finds_the_built_in_goals(cushion_run):
    _, _, records = cushion_run
    by = {side: [r for r in records if (r["object_category"] == "cushion") == (side == "cushion")]
          for side in ("cushion", "builtin")}
    sr = {side: sum(r["success"] for r in rs) / len(rs) for side, rs in by.items()}
    why = [(r["object_category"], r["failure_reason"]) for r in records if not r["success"]]
    assert sr["cushion"] >= FLOOR_SR and sr["cushion"] >= sr["builtin"] - MARGIN, (sr, why)
    assert not any(str(r["failure_reason"]).startswith("error") for r in records), why


def test_a_map_without_the_cushion_channel_is_an_episode_error_not_a_silent_failure():
    with pytest.raises(Exception, match="needs map channel 21, beyond map.num_channels=20"):
        target_channel("cushion", 20)


def test_fusion_marks_category_channels_beyond_the_sixteen():
    """A frame whose every pixel is labelled cushion (18), above the floor band: the cushion
    channel (21 of 22) is marked where the points land, and nothing lands on channel 19
    (wardrobe, 16) or any other category channel; with 20 channels the label is dropped."""
    spec = MapSpec(rows=80, cols=80, num_channels=22, width=32, height=24)
    depth = np.full((24, 32), 1.0, np.float32)  # a wall 1 m ahead, inside the 4 m map
    semantic = np.full((24, 32), CATEGORY_TO_ID["cushion"], np.int32)
    pose = np.zeros(3, np.float32)
    grid = np.asarray(fuse(spec, init_map(spec), depth, semantic, pose).grid)
    counts = grid[CATEGORY_OFFSET:].reshape(18, -1).sum(1)
    assert counts[17] > 0 and counts[:17].sum() == 0, counts
    narrow = MapSpec(rows=80, cols=80, num_channels=20, width=32, height=24)
    assert np.asarray(fuse(narrow, init_map(narrow), depth, semantic, pose).grid)[CATEGORY_OFFSET:].sum() == 0
