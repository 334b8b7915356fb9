"""A floor on what the agent achieves, not only that it runs: on a fixed set of 12 procedural
episodes with ground-truth semantics (full-size map, habitat-lab's 500 steps and 0.1 m success
rule), frontier-nearest exploration must reach SR >= 0.8, and a random walk must stay below it.
A broken planner, stop rule or map fusion fails this test (an agent that only turns left
scores 0)."""

from __future__ import annotations

import pytest

from objnav_jax.config import load_config
from objnav_jax.eval.runner import BatchEvaluator
from objnav_jax.models import build_models
from objnav_jax.sim import load_episodes

pytestmark = pytest.mark.slow

EPISODES = ["dataset.num_scenes=6", "dataset.episodes_per_scene=2", "dataset.seed=3", "eval.progress=false",
            "eval.num_pictures=0", "detection.mode=gt"]
FLOOR_SR = 0.8


def _success_rate(selector: str) -> tuple[float, list[str]]:
    cfg = load_config("configs/procedural.yaml", EPISODES + [f"agent.selector={selector}", "sim.num_envs=12"])
    episodes = load_episodes(cfg)
    assert len(episodes) == 12
    models = build_models(cfg)
    try:
        records = list(BatchEvaluator(cfg, num_envs=12, models=models).run(episodes))
    finally:
        models.close()
    assert sorted(r["episode_id"] for r in records) == sorted(e.episode_id for e in episodes)
    return sum(r["success"] for r in records) / len(records), [str(r["failure_reason"]) for r in records]


def test_nearest_frontier_reaches_the_floor_and_random_walk_does_not():
    nearest, why = _success_rate("nearest")
    assert nearest >= FLOOR_SR, f"nearest SR {nearest:.2f} < {FLOOR_SR} (failures: {why})"
    random_sr, _ = _success_rate("random")
    assert random_sr < FLOOR_SR and random_sr < nearest, random_sr
