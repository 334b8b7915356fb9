"""A node used whole, on logical GPUs: two model replicas and two environment workers on an
in-process loopback cluster that declares 4 GPUs (``ray.init(num_gpus=4)``, nothing renders on
them). One run, checked twice: where everything was placed, and that killing a replica while a
call is in flight on it (``OBJNAV_TEST_MODEL_HOLD``: the first model call of the run never
returns, so the kill lands at a known point) loses and duplicates no episode."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from objnav_jax_workers.model_actor import HOLD_ENV
from tests.workers.conftest import RUN_TIMEOUT_S, alive, assert_exactly_once, dataset_keys, eval_cmd, summary_of

pytestmark = pytest.mark.ray

NODE = ["agent.selector=lm", "vlm.replicas=2", "vlm.num_gpus=1", "ray.gpus_per_worker=1", "dataset.episodes_per_scene=2"]


@pytest.fixture(scope="module")
def replica_run(tmp_path_factory, ray_head):
    """The run: (its folder, the pid of the replica killed with a call in flight, the keys)."""
    env = dict(ray_head.env)
    env.pop("RAY_ADDRESS", None)
    env.pop("RAY_API_SERVER_ADDRESS", None)
    base = tmp_path_factory.mktemp("replicas")
    out, hold = base / "run", base / "hold"
    hold.mkdir()
    keys = dataset_keys(NODE)
    proc = subprocess.Popen(eval_cmd(out, NODE, "--ray"), env={**env, HOLD_ENV: str(hold)}, start_new_session=True)
    try:
        deadline = time.monotonic() + RUN_TIMEOUT_S
        while not (held := hold / "held").exists() or not held.read_text():
            assert proc.poll() is None, f"the run ended with {proc.returncode} before a model call"
            assert time.monotonic() < deadline, "no model call reached a replica"
            time.sleep(0.05)
        victim = int(held.read_text())
        os.kill(victim, signal.SIGKILL)  # a call is in flight on it (it never returns)
        assert proc.wait(RUN_TIMEOUT_S) == 0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert not alive(victim)
    return out, victim, keys


def test_each_replica_and_worker_gets_its_own_gpu(replica_run):
    out, _, _ = replica_run
    summary = summary_of(out)
    assert summary["ray"]["cluster_resources"]["GPU"] == 4.0
    replicas, workers = summary["model_server"]["replicas"], summary["workers"]
    assert len(replicas) == 2 and len(workers) == 2
    ids = [r["gpu_ids"] for r in replicas] + [w["gpu_ids"] for w in workers]
    assert all(len(g) == 1 for g in ids) and sorted(g[0] for g in ids) == ["0", "1", "2", "3"]
    for w in workers:  # Ray hid every other GPU; the render device is the assigned one as numbered there
        assert w["cuda_visible_devices"] == w["gpu_ids"][0]
        assert w["render_device"] == 0 and w["jax_device"] is None  # JAX on the CPU here
    assert all(r["requests"] > 0 for r in replicas)  # both served


def test_a_replica_killed_under_a_call_loses_and_duplicates_no_episode(replica_run):
    out, victim, keys = replica_run
    records = assert_exactly_once(out, keys)
    errors = [r for r in records if str(r["failure_reason"]).startswith("error")]
    assert not errors, errors[0]["failure_reason"]
    summary = summary_of(out)
    server = summary["model_server"]
    assert server["retries"] >= 1  # the held call ran again elsewhere
    assert sorted(r["restarts"] for r in server["replicas"]) == [0, 1]
    assert victim not in [r["pid"] for r in server["replicas"]]  # the restarted process answered
    workers = summary["ray"]["workers"]
    assert sum(w["failures"] for w in workers) == 0 and sum(w["episodes"] for w in workers) == len(keys)
