"""Metrics on hand-computed trajectories, against habitat-lab's nav.py definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from objnav_jax.eval.metrics import EpisodeMetrics, is_success
from objnav_jax.sim.types import ACTION_MOVE_FORWARD, ACTION_STOP, ACTION_TURN_LEFT, ACTION_TURN_RIGHT

FWD, LEFT, RIGHT, STOP = ACTION_MOVE_FORWARD, ACTION_TURN_LEFT, ACTION_TURN_RIGHT, ACTION_STOP


def _run(start, d0, steps, max_steps=500, obj0=10.0):
    """steps: (position, distance_to_goal, distance_to_object, action) after each action."""
    m = EpisodeMetrics(max_steps)
    m.reset(np.asarray(start, np.float64), d0, obj0)
    for position, d, obj, action in steps:
        m.update(np.asarray(position, np.float64), d, obj, action)
    return m


def test_straight_success() -> None:
    # goal view point 1.0 m ahead along -z; four 0.25 m moves reach it, then STOP
    steps = [((0, 0, -0.25 * k), 1.0 - 0.25 * k, 2.0, FWD) for k in range(1, 5)]
    steps.append(((0, 0, -1.0), 0.0, 2.0, STOP))
    r = _run((0, 0, 0), 1.0, steps).result()
    assert r["success"] == 1.0 and r["stop_called"] is True
    assert r["spl"] == pytest.approx(1.0) and r["soft_spl"] == pytest.approx(1.0)
    assert r["path_length"] == pytest.approx(1.0)
    assert r["num_steps"] == 5
    assert r["distance_trace"] == pytest.approx([1.0, 0.75, 0.5, 0.25, 0.0, 0.0])


def test_detour_spl_and_soft_spl() -> None:
    # d_start = 2.0, path 0.25 * 16 = 4.0 m with turns in between, STOP at 0.05 m
    steps = [((0, 0, 0), 2.0, 3.0, LEFT), ((0, 0, 0), 2.0, 3.0, RIGHT)]
    for k in range(1, 17):
        steps.append(((0.25 * k, 0, 0), max(0.05, 2.0 - 0.125 * k), 3.0, FWD))
    steps.append(((4.0, 0, 0), 0.05, 3.0, STOP))
    r = _run((0, 0, 0), 2.0, steps).result()
    assert r["path_length"] == pytest.approx(4.0)
    assert r["success"] == 1.0
    assert r["spl"] == pytest.approx(2.0 / 4.0)
    assert r["soft_spl"] == pytest.approx((1 - 0.05 / 2.0) * 0.5)
    assert r["num_steps"] == 19


def test_path_length_is_3d_euclidean_sum() -> None:
    steps = [((0.3, 0.0, 0.4), 1.0, 1.0, FWD), ((0.3, 1.2, 0.4), 1.0, 1.0, FWD)]
    r = _run((0, 0, 0), 1.0, steps).result()
    assert r["path_length"] == pytest.approx(0.5 + 1.2)


def test_failure_by_distance_is_strict() -> None:
    # success_distance 0.1 m: a STOP at exactly 0.1 m fails (distance_to_target < 0.1)
    steps = [((0, 0, -0.5), 0.1, 0.5, FWD), ((0, 0, -0.5), 0.1, 0.5, STOP)]
    r = _run((0, 0, 0), 0.6, steps).result()
    assert r["success"] == 0.0 and r["spl"] == 0.0 and r["stop_called"]
    assert r["soft_spl"] == pytest.approx((1 - 0.1 / 0.6) * 1.0)  # soft success ignores STOP
    r2 = _run((0, 0, 0), 0.6, [((0, 0, -0.5), 0.0999, 0.5, FWD), ((0, 0, -0.5), 0.0999, 0.5, STOP)]).result()
    assert r2["success"] == 1.0 and r2["spl"] == pytest.approx(0.6 / 0.6)


def test_never_stopped_fails_even_at_the_goal() -> None:
    m = EpisodeMetrics(max_steps=500)
    m.reset(np.zeros(3), 0.25, 1.0)
    m.update(np.array([0.0, 0.0, -0.25]), 0.0, 0.5, FWD)
    for _ in range(499):
        assert not m.done
        m.update(np.array([0.0, 0.0, -0.25]), 0.0, 0.5, LEFT)
    assert m.done
    with pytest.raises(RuntimeError, match="after the episode ended"):
        m.update(np.array([0.0, 0.0, -0.25]), 0.0, 0.5, STOP)
    r = m.result()
    assert r["num_steps"] == 500 and r["stop_called"] is False
    assert r["success"] == 0.0 and r["spl"] == 0.0
    assert r["soft_spl"] == pytest.approx(1.0)  # soft success: d_final 0
    assert m.result("paper")["success"] == 0.0


def test_stop_as_the_last_allowed_action_counts() -> None:
    m = EpisodeMetrics(max_steps=3)
    m.reset(np.zeros(3), 0.5, 1.0)
    m.update(np.array([0.0, 0.0, -0.25]), 0.25, 1.0, FWD)
    m.update(np.array([0.0, 0.0, -0.5]), 0.0, 1.0, FWD)
    m.update(np.array([0.0, 0.0, -0.5]), 0.0, 1.0, STOP)
    assert m.done
    assert m.result()["success"] == 1.0 and m.result()["spl"] == pytest.approx(1.0)


def test_stop_ends_the_episode() -> None:
    m = EpisodeMetrics()
    m.reset(np.zeros(3), 3.0, 3.0)
    m.update(np.zeros(3), 3.0, 3.0, STOP)
    assert m.done
    r = m.result()
    assert r["success"] == 0.0 and r["soft_spl"] == 0.0 and r["path_length"] == 0.0


def test_soft_spl_clamps_when_moving_away() -> None:
    steps = [((0, 0, 1.0 * k), 1.0 + k, 5.0, FWD) for k in range(1, 3)] + [((0, 0, 2.0), 3.0, 5.0, STOP)]
    r = _run((0, 0, 0), 1.0, steps).result()
    assert r["soft_spl"] == 0.0 and r["success"] == 0.0


def test_soft_spl_partial_progress_with_long_path() -> None:
    # d_start 4, ends at 1 m after 6 m of walking: soft success 0.75, efficiency 4/6
    steps = [((1.0 * k, 0, 0), 4.0 - 0.5 * k, 5.0, FWD) for k in range(1, 7)]
    r = _run((0, 0, 0), 4.0, steps).result()
    assert r["soft_spl"] == pytest.approx(0.75 * 4.0 / 6.0)


def test_paper_rule_uses_object_distance_within_one_metre() -> None:
    def stop_at(obj: float, d: float):
        return _run((0, 0, 0), 2.0, [((1.0, 0, 0), d, obj, FWD), ((1.0, 0, 0), d, obj, STOP)], obj0=2.5)

    near = stop_at(0.9, 0.6)
    assert near.result("habitat")["success"] == 0.0  # 0.6 m from the view points
    assert near.result("paper", 0.1, 1.0)["success"] == 1.0
    assert near.result("paper", 0.1, 1.0)["spl"] == pytest.approx(2.0 / 2.0)
    assert stop_at(1.0, 0.6).result("paper", 0.1, 1.0)["success"] == 1.0  # "within 1 m": inclusive
    assert stop_at(1.01, 0.6).result("paper", 0.1, 1.0)["success"] == 0.0
    assert stop_at(1.4, 0.6).result("paper", 0.1, 1.5)["success"] == 1.0


def test_success_distance_is_configurable() -> None:
    m = _run((0, 0, 0), 2.0, [((1.0, 0, 0), 0.2, 0.5, FWD), ((1.0, 0, 0), 0.2, 0.5, STOP)])
    assert m.result("habitat", 0.1)["success"] == 0.0
    assert m.result("habitat", 0.25)["success"] == 1.0


def test_is_success_rules() -> None:
    assert is_success(True, 0.05, 9.0, "habitat", 0.1, 1.0)
    assert not is_success(False, 0.05, 0.0, "habitat", 0.1, 1.0)
    assert is_success(True, 5.0, 0.5, "paper", 0.1, 1.0)
    with pytest.raises(ValueError, match="success_rule"):
        is_success(True, 0.0, 0.0, "other", 0.1, 1.0)  # type: ignore[arg-type]


def test_degenerate_start_distances() -> None:
    zero = _run((0, 0, 0), 0.0, [((0, 0, 0), 0.0, 0.5, STOP)]).result()
    assert zero["success"] == 1.0 and zero["spl"] == 1.0 and zero["soft_spl"] == 1.0
    far = _run((0, 0, 0), math.inf, [((0, 0, 0), math.inf, 0.5, STOP)]).result()
    assert far["success"] == 0.0 and far["spl"] == 0.0 and far["soft_spl"] == 0.0


def test_metric_ranges_on_random_walks() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        m = EpisodeMetrics(max_steps=40)
        d0 = float(rng.uniform(0.5, 8.0))
        m.reset(np.zeros(3), d0, d0 + 0.3)
        pos = np.zeros(3)
        while not m.done:
            action = int(rng.integers(0, 4)) if rng.random() < 0.1 else int(rng.integers(1, 4))
            if action == FWD:
                pos = pos + np.array([0.25, 0.0, 0.0])
            m.update(pos, float(rng.uniform(0.0, 10.0)), float(rng.uniform(0.0, 3.0)), action)
        r = m.result()
        assert 0.0 <= r["spl"] <= r["success"] <= 1.0
        assert 0.0 <= r["soft_spl"] <= 1.0
        assert len(r["distance_trace"]) == r["num_steps"] + 1 <= 41


def test_use_before_reset_raises() -> None:
    with pytest.raises(RuntimeError, match="before reset"):
        EpisodeMetrics().result()
