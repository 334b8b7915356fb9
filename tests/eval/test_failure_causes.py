"""Failure causes (eval/failure_causes.py) on constructed episodes, and one run through the CLI
whose records, summary and report carry the new fields."""

from __future__ import annotations

import json

import pytest

from objnav_jax.cli import main
from objnav_jax.eval.failure_causes import CAUSES, band_of, cause_table, failure_cause
from tests.agent.small import SMALL

PAPER_M = 1.0


def _det(in_view: int, labelled: int) -> dict:
    return {"goal_instances_in_view": in_view, "goal_instances_labelled": labelled}


@pytest.mark.parametrize("success, stop, d_obj, det, gave_up, error, cause", [
    (True, True, 0.5, _det(1, 1), False, False, None),
    (False, True, 4.0, _det(0, 0), False, False, "wrong_detection"),  # stopped at a false positive
    (False, True, 4.0, _det(1, 1), False, False, "wrong_detection"),  # a goal labelled, stopped elsewhere
    (False, True, 1.6, _det(0, 0), False, False, "wrong_detection"),  # near, but nothing true labelled
    (False, True, 1.6, _det(1, 1), False, False, "detection_offset"),
    (False, True, 2.0, _det(2, 1), False, False, "detection_offset"),  # the margin's edge
    (False, False, 3.0, _det(1, 0), False, False, "missed_detection"),
    (False, True, 3.0, _det(2, 0), True, False, "missed_detection"),  # the give-up STOP is no STOP
    (False, False, 3.0, _det(0, 0), False, False, "never_seen"),
    (False, True, 3.0, _det(0, 0), True, False, "never_seen"),
    (False, False, 3.0, _det(1, 1), False, False, "not_reached"),
    (False, False, None, None, False, True, "error"),
    (False, False, 3.0, None, False, False, "unknown"),
])
def test_each_cause_on_a_constructed_episode(success, stop, d_obj, det, gave_up, error, cause):
    got = failure_cause(success, stop, d_obj, det, PAPER_M, gave_up=gave_up, error=error)
    assert got == cause and (got is None or got in CAUSES)


def test_bands_and_the_cause_table():
    assert [band_of(g) for g in (0.5, 1.0, 6.0, 6.01, 8.0, 8.5, None, float("inf"))] == [
        "easy", "easy", "easy", "medium", "medium", "hard", "unknown", "unknown"]
    recs = [{"geodesic_distance": 3.0, "failure_cause": None}, {"geodesic_distance": 3.0, "failure_cause": "never_seen"},
            {"geodesic_distance": 9.0, "failure_cause": "never_seen"},
            {"geodesic_distance": 7.0, "failure_cause": "wrong_detection"}]
    t = cause_table(recs)
    assert t["counts"] == {"wrong_detection": 1, "never_seen": 2}
    assert t["band_episodes"] == {"easy": 2, "medium": 1, "hard": 1}
    assert t["by_band"]["easy"] == {"wrong_detection": 0, "never_seen": 1}
    assert t["by_band"]["hard"] == {"wrong_detection": 0, "never_seen": 1}


@pytest.mark.parametrize("mode", ["gt", "noisy"])
def test_cli_run_records_summary_and_report_carry_detection_and_causes(mode, tmp_path):
    out = tmp_path / mode
    sets = [*SMALL, "eval.num_pictures=0", "sim.max_steps=60", f"detection.mode={mode}"]
    if mode == "noisy":
        sets += ["detection.miss_rate=0.3", "detection.false_positive_rate=0.0", "detection.offset_m=0.0"]
    argv = ["eval", "--config", "configs/procedural.yaml", "--out", str(out), "--episodes", "3"]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 0
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(records) == 3
    for r in records:
        det = r["detection"]
        assert det["frames"] == r["num_steps"] and 0 <= det["goal_instances_labelled"] <= det["goal_instances_in_view"]
        assert (r["failure_cause"] is None) == r["success"]
        assert r["failure_cause"] is None or r["failure_cause"] in CAUSES
        if mode == "gt":  # the labels are the ground truth
            assert det["goal_instances_labelled"] == det["goal_instances_in_view"]
            assert det["false_positive_frames"] == 0
    summary = json.loads((out / "summary.json").read_text())
    d = summary["detection"]
    assert d["episodes"] == 3 and d["goal_instances_in_view"] == sum(r["detection"]["goal_instances_in_view"] for r in records)
    if mode == "gt":
        assert d["goal_instances_in_view"] > 0  # these episodes see their goal: the figures are measured
        assert d["instance_recall"] == 1.0 and d["frame_false_positive_rate"] == 0.0
    causes = summary["failure_causes"]
    assert sum(causes["counts"].values()) == sum(not r["success"] for r in records)
    assert sum(causes["band_episodes"].values()) == 3
    md = (out / "summary.md").read_text()
    assert "instance recall" in md
    html = (out / "report.html").read_text()
    assert "id=causes" in html and "Detection against the ground truth" in html
    for cause in causes["counts"]:
        assert cause in md and cause in html
