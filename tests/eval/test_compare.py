"""Paired bootstrap differences: exact on constant shifts, the normal interval on noise."""

from __future__ import annotations

import numpy as np
import pytest

from objnav_jax.errors import UserError
from objnav_jax.eval.compare import paired_difference


def _records(values, scene="s0"):
    return [{"scene_id": scene, "episode_id": str(k), "spl": float(v)} for k, v in enumerate(values)]


def test_a_constant_shift_gives_a_point_interval():
    base = np.random.default_rng(1).uniform(0, 1, 50)
    same = paired_difference(_records(base), _records(base))
    assert (same.mean, same.low, same.high, same.episodes) == (0.0, 0.0, 0.0, 50)
    up = paired_difference(_records(base + 0.1), _records(base))
    assert up.mean == pytest.approx(0.1) and up.low == pytest.approx(0.1) and up.high == pytest.approx(0.1)


def test_interval_matches_the_normal_approximation():
    """For 400 i.i.d. differences the bootstrap interval is close to mean -/+ 1.96 sd / sqrt(n)."""
    rng = np.random.default_rng(2)
    base = rng.uniform(0, 1, 400)
    diff = rng.normal(0.05, 0.3, 400)
    d = paired_difference(_records(base + diff), _records(base), resamples=4000)
    half = 1.96 * diff.std() / np.sqrt(len(diff))
    assert d.mean == pytest.approx(diff.mean())
    assert d.low < d.mean < d.high
    assert (d.high - d.low) / 2 == pytest.approx(half, rel=0.1)
    assert (d.low + d.high) / 2 == pytest.approx(diff.mean(), abs=0.2 * half)


def test_pairs_by_scene_and_episode_not_by_order():
    base = _records([0.0, 1.0])
    run = list(reversed(_records([0.0, 1.0])))
    assert paired_difference(run, base).mean == 0.0


def test_different_episodes_are_refused():
    with pytest.raises(UserError, match="different episodes"):
        paired_difference(_records([1.0, 0.0]), _records([1.0], scene="s1"))
