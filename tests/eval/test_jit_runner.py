"""``agent.rollout=jit`` through the CLI: records, summary and report are written, a bad episode is
one error record and the run goes on, and a chunk's rollouts give the host loop's records on the
small map too (the full-size comparison is tests/agent/test_behaviour_floor.py)."""

from __future__ import annotations

import dataclasses
import json

import pytest

from objnav_jax.cli import main
from objnav_jax.eval.results import read_records
from objnav_jax.eval.runner import BatchEvaluator
from objnav_jax.sim import load_episodes
from tests.agent.small import SMALL, small_config

RUN = ("dataset.seed=23", "sim.max_steps=60", "dataset.max_episodes=4", "eval.num_pictures=0")


@pytest.mark.parametrize("selector", ["nearest", "oracle"])
def test_jit_eval_writes_the_run_and_matches_the_host_loop(tmp_path, selector):
    out = tmp_path / "run"
    args = ["eval", "--config", "configs/procedural.yaml", "--out", str(out)]
    for s in SMALL + list(RUN) + ["agent.rollout=jit", f"agent.selector={selector}"]:
        args += ["--set", s]
    assert main(args) == 0
    jit = {r["episode_id"]: r for r in read_records(out / "episodes.jsonl")}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 4 and summary["env_steps"] == sum(r["num_steps"] for r in jit.values())
    assert (out / "report.html").exists()

    cfg = small_config(selector, *RUN)
    evaluator = BatchEvaluator(cfg)
    try:
        host = {r["episode_id"]: r for r in evaluator.run(load_episodes(cfg))}
    finally:
        evaluator.close()
    for key in ("success", "spl", "num_steps", "trajectory", "failure_reason", "collisions"):
        assert {k: r[key] for k, r in jit.items()} == {k: r[key] for k, r in host.items()}, key


def test_a_bad_episode_is_one_error_record_and_the_rest_run(tmp_path):
    cfg = small_config("nearest", *RUN, "agent.rollout=jit")
    episodes = load_episodes(cfg)
    bad = dataclasses.replace(episodes[1], scene_id="no_such_scene", episode_id="bad")
    evaluator = BatchEvaluator(cfg)
    try:
        records = list(evaluator.run([episodes[0], bad, episodes[2]]))
    finally:
        evaluator.close()
    by_id = {r["episode_id"]: r for r in records}
    assert sorted(by_id) == sorted(["bad", episodes[0].episode_id, episodes[2].episode_id])
    assert by_id["bad"]["failure_reason"].startswith("error: ") and "no_such_scene" in by_id["bad"]["failure_reason"]
    assert all(by_id[e.episode_id]["num_steps"] > 0 for e in (episodes[0], episodes[2]))
