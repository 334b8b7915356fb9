"""``objnav-jax eval --set detection.mode=model`` through the CLI on the tiny detectors, for each
backend: records with the detection figures, a summary and report with the failure causes, the
detect calls in the model stats; a missing folder or extra is one line and exit 2."""

from __future__ import annotations

import importlib.util
import json

import pytest

from objnav_jax.cli import main
from objnav_jax.eval.failure_causes import CAUSES
from tests.agent.small import SMALL

# the settings of test_detectors.py's map-fusion test (one compile of the agent for both)
SETS = [*SMALL, "agent.selector=nearest", "detection.mode=model", "eval.num_pictures=0"]


def _argv(out, *sets, episodes=4):
    argv = ["eval", "--config", "configs/procedural.yaml", "--out", str(out), "--episodes", str(episodes)]
    for s in [*SETS, *sets]:
        argv += ["--set", s]
    return argv


@pytest.mark.parametrize("backend", ["mask2former", "owlv2"])
def test_cli_run_with_each_detector_backend(tiny_detector_dirs, backend, tmp_path):
    out = tmp_path / backend
    assert main(_argv(out, f"detection.backend={backend}", f"detection.model={tiny_detector_dirs[backend]}",
                      "detection.threshold=0", "sim.max_steps=12")) == 0
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(records) == 4
    for r in records:
        assert r["detection"]["frames"] == r["num_steps"] > 0
        assert (r["failure_cause"] is None) == r["success"] and r["failure_cause"] in (None, *CAUSES)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["detection"]["episodes"] == 4 and "frame_false_positive_rate" in summary["detection"]
    assert sum(summary["failure_causes"]["counts"].values()) == sum(not r["success"] for r in records)
    det = summary["model_stats"]["detect"]
    steps = sum(r["num_steps"] for r in records)
    assert det["requests"] == det["frames"] == steps and det["errors"] == det["timeouts"] == 0
    assert det["detections"] > 0 and det["mean_batch_size"] > 1  # two environments share the calls
    md, html = (out / "summary.md").read_text(), (out / "report.html").read_text()
    assert "id=causes" in html
    for cause in summary["failure_causes"]["counts"]:
        assert cause in md and cause in html


def _one_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_a_missing_detector_folder_is_one_line_exit_2(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(_argv(out, f"detection.model={tmp_path / 'nope'}")) == 2
    assert _one_line(capsys) == f"objnav-jax: error: detection.model={tmp_path / 'nope'}: folder not found"
    assert not out.exists()


def test_a_hub_id_outside_the_local_cache_is_one_line_exit_2(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(_argv(out, "detection.model=no-such-org/no-such-detector")) == 2
    assert _one_line(capsys).startswith("objnav-jax: error: detection.model=no-such-org/no-such-detector: neither a "
                                        "folder nor in the local hub cache")
    assert not out.exists()


def test_a_missing_extra_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "transformers" else real(name, *a))
    out = tmp_path / "run"
    assert main(_argv(out, "detection.model=org/detector")) == 2
    assert _one_line(capsys) == ("objnav-jax: error: detection.mode=model needs transformers, which the core "
                                 "install leaves out: pip install 'objnav-jax[models]'")
    assert not out.exists()


def test_the_jitted_rollout_rejects_model_detection(tiny_detector_dirs, tmp_path, capsys):
    assert main(_argv(tmp_path / "run", f"detection.model={tiny_detector_dirs['owlv2']}", "agent.rollout=jit")) == 2
    assert "agent.rollout=jit needs detection.mode=gt" in _one_line(capsys)
