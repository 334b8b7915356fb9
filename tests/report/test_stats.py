"""The report's statistics: bootstrap intervals against a direct numpy computation, groups,
failure buckets, and the comparison's paired rows and disagreement order."""

from __future__ import annotations

import numpy as np
import pytest

from objnav_jax.eval.compare import paired_difference
from objnav_jax.report.compare import disagreements, paired_rows
from objnav_jax.report.load import Run
from objnav_jax.report.stats import bootstrap_interval, failure_groups, group_rows, rates


def _rec(i: int, cat: str, success: bool, spl: float, reason: str | None = None, scene: str = "s") -> dict:
    return {"episode_id": str(i), "scene_id": scene, "object_category": cat, "success": success, "spl": spl,
            "soft_spl": spl, "distance_to_goal": 0.1 if success else 3.0, "failure_reason": reason}


def test_bootstrap_interval_is_the_percentile_bootstrap():
    x = np.random.default_rng(5).uniform(0, 1, 37)
    iv = bootstrap_interval(x, resamples=500, seed=3)
    rng = np.random.default_rng(3)
    draws = rng.integers(0, len(x), size=(500, len(x)))
    means = np.array([x[row].mean() for row in draws])
    assert iv.mean == pytest.approx(x.mean())
    assert iv.low == pytest.approx(np.percentile(means, 2.5))
    assert iv.high == pytest.approx(np.percentile(means, 97.5))


def test_bootstrap_interval_of_a_proportion_is_near_the_normal_one():
    x = (np.random.default_rng(0).random(2000) < 0.3).astype(float)
    iv = bootstrap_interval(x, resamples=4000)
    half = 1.96 * np.sqrt(x.mean() * (1 - x.mean()) / len(x))
    assert (iv.high - iv.low) / 2 == pytest.approx(half, rel=0.1)
    assert bootstrap_interval(np.ones(10)) == (1.0, 1.0, 1.0)


def test_groups_hold_their_records_and_rates():
    recs = [_rec(0, "bed", True, 0.5), _rec(1, "bed", False, 0.0, "max_steps"), _rec(2, "chair", True, 1.0),
            _rec(3, "bed", True, 0.7)]
    rows = group_rows(recs, lambda r: r["object_category"], resamples=200)
    assert [(r["group"], r["episodes"]) for r in rows] == [("bed", 3), ("chair", 1)]
    assert rows[0]["sr"].mean == pytest.approx(2 / 3) and rows[0]["spl"].mean == pytest.approx(0.4)
    assert rows[1]["sr"] == (1.0, 1.0, 1.0)
    r = rates(recs)
    assert (r["episodes"], r["success_rate"], r["spl"]) == (4, 0.75, pytest.approx(0.55))
    assert r["distance_to_goal"] == pytest.approx((0.3 + 3.0) / 4)


def test_failure_groups_bucket_errors_and_sort_by_count():
    recs = [_rec(0, "bed", False, 0.0, "no_path"), _rec(1, "bed", False, 0.0, "error: OSError: gone"),
            _rec(2, "bed", False, 0.0, "error: ValueError: x"), _rec(3, "bed", True, 1.0)]
    assert failure_groups(recs) == {"error": ["s::1", "s::2"], "no_path": ["s::0"]}


def _run(name: str, recs: list[dict]) -> Run:
    from pathlib import Path

    return Run(Path(name), recs, {}, "")


def test_paired_rows_are_paired_difference_per_category():
    rng = np.random.default_rng(1)
    base = [_rec(i, "bed" if i % 3 else "sofa", bool(rng.random() < 0.8), float(rng.random())) for i in range(30)]
    other = [dict(r, spl=min(r["spl"] + 0.1, 1.0)) for r in reversed(base)]
    rows = paired_rows([_run("a", base), _run("b", other)], resamples=300)
    assert [r["group"] for r in rows] == ["all episodes", "bed", "sofa"]
    assert rows[0]["diffs"]["b"]["spl"] == paired_difference(other, base, "spl", 300)
    sofa = [r for r in base if r["object_category"] == "sofa"]
    sofa_b = [r for r in other if r["object_category"] == "sofa"]
    assert rows[2]["episodes"] == len(sofa) == 10
    assert rows[2]["diffs"]["b"]["success"] == paired_difference(sofa_b, sofa, "success", 300)


def test_disagreements_put_the_widest_first_and_skip_agreement():
    a = [_rec(0, "bed", True, 0.9), _rec(1, "bed", True, 0.5), _rec(2, "bed", False, 0.0, "max_steps")]
    b = [_rec(0, "bed", False, 0.0, "max_steps"), _rec(1, "bed", True, 0.4), _rec(2, "bed", False, 0.0, "no_path")]
    assert disagreements([_run("a", a), _run("b", b)]) == ["s::0", "s::1"]
