"""One owner of retries under Ray: a worker's evaluator hands each failed try back to the driver
(``failed`` in its exchange) and never retries it itself; the driver's ledger counts the tries,
queues the episode again and gives its finished record the try it came from. Runs the worker
class in this process, without a cluster (the Ray runs are tests/workers/test_ray_*.py)."""

from __future__ import annotations

import time

from objnav_jax.eval import runner
from objnav_jax.eval.results import episode_key
from objnav_jax.sim import load_episodes
from objnav_jax_workers.driver import EpisodeLedger
from objnav_jax_workers.env_worker import EnvWorker
from tests.agent.small import small_config
from tests.eval.test_runner import _failing_env

RUN = ("dataset.seed=23", "sim.max_steps=40", "eval.max_episode_tries=3", "ray.envs_per_worker=2")


def _exchange_until(worker: EnvWorker, episodes, want: int, timeout_s: float = 240.0) -> dict:
    out = {"records": [], "failed": []}
    reply = worker.exchange(episodes, wait_s=1.0)
    deadline = time.monotonic() + timeout_s
    while True:
        out["records"] += reply["records"]
        out["failed"] += reply["failed"]
        assert reply["error"] is None, reply["error"]
        if len(out["records"]) + len(out["failed"]) >= want or time.monotonic() > deadline:
            return out
        reply = worker.exchange([], wait_s=1.0)


def test_a_failed_try_goes_back_to_the_driver_and_is_not_retried_in_the_worker(monkeypatch):
    cfg = small_config("nearest", *RUN)
    episodes = load_episodes(cfg)[:3]
    bad = episodes[1]
    monkeypatch.setattr(runner, "make_env", _failing_env(bad.episode_id, 5))
    worker = EnvWorker(cfg, 0)
    out = _exchange_until(worker, episodes, want=3)
    assert [(e.episode_id, m.split(":")[0]) for e, m in out["failed"]] == [(bad.episode_id, "_SlotFailure")]
    assert sorted(r["episode_id"] for r in out["records"]) == sorted(e.episode_id for e in episodes if e is not bad)

    ledger = EpisodeLedger(episodes, max_tries=3, cfg=cfg)
    assert len(ledger.take(0, 3)) == 3
    episode, message = out["failed"][0]
    assert ledger.fail_episode(0, episode, message) is None  # try 1 of 3 failed: queued again
    assert [e.episode_id for e in ledger.take(1, 3)] == [bad.episode_id]
    assert ledger.attempt({"episode_id": bad.episode_id, "scene_id": bad.scene_id}) == 2
    assert ledger.fail_episode(1, bad, message) is None  # try 2: the last one runs alone
    assert ledger.take(0, 3) == []  # worker 0 still holds the two others
    for r in out["records"]:
        ledger.finish(0, r)
    assert [e.episode_id for e in ledger.take(0, 3)] == [bad.episode_id]
    record = ledger.fail_episode(0, bad, message)
    assert record["tries"] == 3 and record["failure_reason"] == f"error: {message}"
    assert ledger.done() and episode_key(record) == episode_key(bad)
