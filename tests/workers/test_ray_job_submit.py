"""``ray job submit --working-dir . -- python -m objnav_jax eval ... --ray`` on a real head."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from tests.workers.conftest import (
    CONFIG,
    REPO,
    RUN_TIMEOUT_S,
    TINY,
    assert_exactly_once,
    dataset_keys,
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
