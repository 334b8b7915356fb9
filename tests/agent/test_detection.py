"""Noisy ground truth: each failure mode on its own, determinism; the model mode's config."""

from __future__ import annotations

import numpy as np
import pytest

from objnav_jax.agent.detection import NoiseParams, detects_at, needs_model_server, noisy_labels
from objnav_jax.categories import GOAL_CATEGORIES, category_id
from objnav_jax.config import ConfigError, load_config

H, W = 24, 32


def _frame():
    sem = np.zeros((2, H, W), np.int32)
    inst = np.zeros((2, H, W), np.int32)
    sem[:, 8:16, 10:18], inst[:, 8:16, 10:18] = 2, 5  # a bed, instance 5
    sem[:, 4:8, 24:28], inst[:, 4:8, 24:28] = 11, 9  # a cabinet, instance 9
    depth = np.full((2, H, W), 2.0, np.float32)
    return sem, inst, depth


def _run(params, step=0, salt=(1, 2)):
    sem, inst, depth = _frame()
    out = noisy_labels(params, np.uint32(0), np.full(2, step, np.int32), sem, inst, depth, np.array(salt, np.uint32))
    return np.asarray(out), sem


def test_no_noise_is_identity():
    out, sem = _run(NoiseParams(0.0, 0.0, 0.0, 20.0))
    np.testing.assert_array_equal(out, sem)


def test_missed_instances_vanish_whole_and_stay_missed():
    out, sem = _run(NoiseParams(1.0, 0.0, 0.0, 20.0))
    assert not out.any()
    # at 0.5 an instance is either fully kept or fully dropped, the same at every step
    a, _ = _run(NoiseParams(0.5, 0.0, 0.0, 20.0), step=0, salt=(3, 4))
    b, _ = _run(NoiseParams(0.5, 0.0, 0.0, 20.0), step=7, salt=(3, 4))
    np.testing.assert_array_equal(a, b)
    for k in range(2):
        for cat in (2, 11):
            kept = (a[k] == cat).sum()
            assert kept in (0, (sem[k] == cat).sum())


def test_false_positive_adds_a_goal_category_blob():
    out, sem = _run(NoiseParams(0.0, 1.0, 0.0, 20.0))
    added = (out != sem) & (out > 0)
    assert added.any(axis=(1, 2)).all()
    goal_ids = {category_id(c) for c in GOAL_CATEGORIES}
    assert set(np.unique(out[added]).tolist()) <= goal_ids


def test_offset_moves_labels_sideways_by_depth():
    out, sem = _run(NoiseParams(0.0, 0.0, 0.5, 20.0))
    assert (out != sem).any()
    rows_in = np.flatnonzero((sem[0] == 2).any(axis=1))
    rows_out = np.flatnonzero((out[0] == 2).any(axis=1))
    assert set(rows_out.tolist()) <= set(rows_in.tolist())  # only columns move


def test_model_mode_needs_a_model_and_the_model_server():
    with pytest.raises(ConfigError, match="detection.model is required with detection.mode=model"):
        load_config(None, ["detection.mode=model"])
    with pytest.raises(ConfigError, match="detection.mode: expected one of"):
        load_config(None, ["detection.mode=detector"])  # the old hook's mode is gone
    nearest = ["agent.selector=nearest"]
    assert not needs_model_server(load_config(None, nearest))
    assert needs_model_server(load_config(None, [*nearest, "detection.mode=model", "detection.model=org/name"]))
    assert needs_model_server(load_config(None, ["agent.selector=lm"]))
    assert [s for s in range(10) if detects_at(s, 4)] == [0, 4, 8]
    assert all(detects_at(s, 1) for s in range(5))
