"""A floor on what the agent achieves, not only that it runs: on a fixed set of 12 procedural
episodes with ground-truth semantics (full-size map, habitat-lab's 500 steps and 0.1 m success
rule), frontier-nearest exploration must reach SR >= 0.8, and a random walk must stay below it.
A broken planner, stop rule or map fusion fails this test (an agent that only turns left
scores 0).

The jitted rollout (``agent.rollout=jit``) is held to the host loop on the same episodes: the
same record for every episode with ``nearest`` (success, SPL, steps, the whole trajectory), and
the same floor for Random Walking, whose actions it draws with jax.random instead of numpy."""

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
SAME_FIELDS = ("success", "spl", "soft_spl", "num_steps", "path_length", "distance_to_goal", "geodesic_distance",
               "stop_called", "collisions", "failure_reason", "trajectory", "distance_to_goal_trace", "multi_floor")


def _records(selector: str, rollout: str = "host") -> dict[str, dict]:
    cfg = load_config("configs/procedural.yaml",
                      EPISODES + [f"agent.selector={selector}", "sim.num_envs=12", f"agent.rollout={rollout}"])
    episodes = load_episodes(cfg)
    assert len(episodes) == 12
    models = build_models(cfg) if rollout == "host" else None
    evaluator = BatchEvaluator(cfg, num_envs=12, models=models)
    try:
        records = list(evaluator.run(episodes))
    finally:
        evaluator.close()
        if models is not None:
            models.close()
    assert sorted(r["episode_id"] for r in records) == sorted(e.episode_id for e in episodes)
    return {r["episode_id"]: r for r in records}


def _success_rate(records: dict[str, dict]) -> float:
    return sum(r["success"] for r in records.values()) / len(records)


@pytest.fixture(scope="module")
def nearest_host() -> dict[str, dict]:
    return _records("nearest")


def test_nearest_frontier_reaches_the_floor_and_random_walk_does_not(nearest_host):
    nearest = _success_rate(nearest_host)
    why = [str(r["failure_reason"]) for r in nearest_host.values()]
    assert nearest >= FLOOR_SR, f"nearest SR {nearest:.2f} < {FLOOR_SR} (failures: {why})"
    random_sr = _success_rate(_records("random"))
    assert random_sr < FLOOR_SR and random_sr < nearest, random_sr


def test_jitted_rollout_gives_the_host_loops_records(nearest_host):
    jit = _records("nearest", "jit")
    for episode_id, host in nearest_host.items():
        for key in SAME_FIELDS:
            assert jit[episode_id][key] == host[key], (episode_id, key, jit[episode_id][key], host[key])
    assert _success_rate(jit) >= FLOOR_SR


def test_jitted_random_walk_stays_below_the_floor(nearest_host):
    random_sr = _success_rate(_records("random", "jit"))
    assert random_sr < FLOOR_SR and random_sr < _success_rate(nearest_host), random_sr
