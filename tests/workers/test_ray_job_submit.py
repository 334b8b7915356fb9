"""``ray job submit --working-dir . -- python -m objnav_jax eval ... --ray`` on a real head."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from objnav_jax.config import load_config
from tests.workers.conftest import (
    CONFIG,
    REPO,
    RUN_TIMEOUT_S,
    TINY,
    assert_exactly_once,
    dataset_keys,
    eval_cmd,
    sets,
    summary_of,
)

pytestmark = pytest.mark.ray


def test_job_submit_evaluates_the_dataset_on_the_cluster(ray_head, head_env, tmp_path):
    keys = dataset_keys([])
    out = tmp_path / "job"
    cmd = [
        str(Path(head_env["PATH"].split(":")[0]) / "ray"),
        "job",
        "submit",
        "--address",
        ray_head.dashboard_url,
        "--working-dir",
        ".",
        "--",
        "python",
        "-m",
        "objnav_jax",
        "eval",
        "--config",
        str(CONFIG.relative_to(REPO)),
        "--out",
        str(out),
        "--ray",
        *sets(TINY),
    ]
    done = subprocess.run(
        cmd, cwd=REPO, env=head_env, capture_output=True, text=True, timeout=RUN_TIMEOUT_S, check=False
    )
    assert done.returncode == 0, (done.stdout + done.stderr)[-3000:]
    assert "succeeded" in done.stdout + done.stderr
    assert_exactly_once(out, keys)
    summary = summary_of(out)
    assert summary["episodes"] == len(keys)
    ray_part = summary["ray"]
    assert ray_part["cluster_resources"]["CPU"] == ray_head.num_cpus  # it ran on this cluster
    assert len(ray_part["workers"]) == 2
    assert sum(w["episodes"] for w in ray_part["workers"]) == len(keys)
    assert all(w["restarts"] == 0 and w["failures"] == 0 for w in ray_part["workers"])


def test_job_submit_on_habitat_sim(ray_head, head_env, tmp_path):
    """The real path: ``ray job submit ... --ray`` with the habitat backend (one simulator per
    worker) on exported homes: every episode once, records with the built-in backend's fields."""
    pytest.importorskip("habitat_sim", reason="habitat-sim is not importable (make install-habitat HABITAT_WHEEL=...)")
    from objnav_jax.eval.results import read_records
    from objnav_jax.sim.episodes import read_episodes
    from objnav_jax.sim.habitat.export import export_habitat_dataset

    episodes_file = export_habitat_dataset(load_config(CONFIG), 2, 2, 3, tmp_path / "homes", progress=False)
    habitat = [*TINY, f"dataset.path={episodes_file}", "ray.envs_per_worker=1", "sim.max_steps=30"]
    out = tmp_path / "job"
    cmd = [str(Path(head_env["PATH"].split(":")[0]) / "ray"), "job", "submit", "--address", ray_head.dashboard_url,
           "--working-dir", ".", "--", "python", "-m", "objnav_jax", "eval", "--config",
           "configs/habitat_procedural.yaml", "--out", str(out), "--ray", *sets(habitat)]
    done = subprocess.run(cmd, cwd=REPO, env=head_env, capture_output=True, text=True, timeout=RUN_TIMEOUT_S,
                          check=False)
    assert done.returncode == 0, (done.stdout + done.stderr)[-3000:]
    records = read_records(out / "episodes.jsonl")
    want = {(e.scene_id, e.episode_id) for e in read_episodes(episodes_file)}
    assert sorted((r["scene_id"], r["episode_id"]) for r in records) == sorted(want)
    assert all(r["failure_reason"] is None or not r["failure_reason"].startswith("error") for r in records)
    assert all(r["num_steps"] > 0 and r["geodesic_distance"] > 0 for r in records)
    local = tmp_path / "local"  # the same episode on the built-in backend, one process: the same record fields
    subprocess.run(eval_cmd(local, [f"dataset.path={episodes_file}"], "--episodes", "1"), cwd=REPO, env=head_env,
                   capture_output=True, text=True, timeout=RUN_TIMEOUT_S, check=True)
    assert set(read_records(local / "episodes.jsonl")[0]) == set(records[0])
