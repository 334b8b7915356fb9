"""``agent.rollout=jit`` through the CLI: records, summary and report are written, a bad episode is
one error record and the run goes on, and a chunk's rollouts give the host loop's records
(detection figures and failure causes included) on the small map too (the full-size comparison is tests/agent/test_behaviour_floor.py)."""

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
    for key in ("success", "spl", "num_steps", "trajectory", "failure_reason", "collisions", "detection",
                "failure_cause"):
        assert {k: r[key] for k, r in jit.items()} == {k: r[key] for k, r in host.items()}, key
    assert any(r["detection"]["goal_instances_in_view"] > 0 for r in jit.values())  # the tally saw goals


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


def _failing_rollout(bad_episode: str, monkeypatch) -> list:
    """Make every rollout chunk that holds ``bad_episode`` raise; returns the tries seen."""
    from objnav_jax.eval import jit_runner

    seen = []
    real = jit_runner.JitRunner._inputs

    def inputs(self, rows):
        items = [row[0] for row in rows]
        seen.append([(ep.episode_id, tries) for ep, _, tries in items])
        if any(ep.episode_id == bad_episode for ep, _, _ in items):
            raise RuntimeError(f"simulated rollout failure with {bad_episode}")
        return real(self, rows)

    monkeypatch.setattr(jit_runner.JitRunner, "_inputs", inputs)
    return seen


def test_a_failed_chunk_is_retried_like_a_host_step_and_the_run_goes_on(monkeypatch):
    """One owner of retries: a jitted chunk that raises fails one try of each of its episodes,
    each runs again up to eval.max_episode_tries (as the host loop's do), then is recorded."""
    cfg = small_config("nearest", *RUN, "agent.rollout=jit", "eval.max_episode_tries=3", "sim.num_envs=1")
    episodes = load_episodes(cfg)[:3]
    bad = episodes[1].episode_id
    seen = _failing_rollout(bad, monkeypatch)
    evaluator = BatchEvaluator(cfg)
    try:
        records = {r["episode_id"]: r for r in evaluator.run(episodes)}
    finally:
        evaluator.close()
    assert sorted(records) == sorted(e.episode_id for e in episodes)
    assert [tries for chunk in seen for ep_id, tries in chunk if ep_id == bad] == [1, 2, 3]
    assert records[bad]["tries"] == 3 and records[bad]["failure_reason"].startswith("error: RuntimeError: simulated")
    for ep in episodes:
        if ep.episode_id != bad:
            assert records[ep.episode_id]["tries"] == 1 and records[ep.episode_id]["num_steps"] > 0
    assert evaluator.env_steps == sum(r["num_steps"] for r in records.values())


def test_a_chunks_wall_time_is_shared_by_steps(monkeypatch):
    """wall_s is per episode: a chunk's time split among its episodes by their steps."""
    cfg = small_config("nearest", *RUN, "agent.rollout=jit", "sim.num_envs=2", "agent.host_threads=1")
    evaluator = BatchEvaluator(cfg)
    try:
        records = list(evaluator.run(load_episodes(cfg)[:2]))
    finally:
        evaluator.close()
    a, b = records
    assert a["wall_s"] > 0 and b["wall_s"] > 0
    assert a["wall_s"] / b["wall_s"] == pytest.approx(a["num_steps"] / b["num_steps"], rel=0.05)
