"""Value map updates against a numpy implementation of both modes (full map, float64)."""

from __future__ import annotations

import math
import sys
from functools import partial
from pathlib import Path

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
from reference_fusion import synthetic_observation, view_cone_numpy

from objnav_jax.maps import MapSpec, batched_update_value, init_map, observed_mask, update_value

SPEC = MapSpec(rows=240, cols=240, width=64, height=48)
UPDATE = jax.jit(update_value, static_argnums=0, static_argnames="mode")


def _numpy_update(spec, value, conf, score, depth, pose, decay, mode):
    seen, angle = view_cone_numpy(spec, depth, pose)
    if mode == "decay":
        value = (1 - decay) * value + np.where(seen, score, 0.0)
        return value, np.where(seen, 1.0, conf), seen
    c0 = (1 - decay) * conf
    w = np.where(seen, np.cos(np.clip(angle / math.radians(spec.hfov_deg / 2), -1, 1) * math.pi / 2) ** 2, 0.0)
    total = c0 + w
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(total > 0, (c0 * value + w * score) / total, value)
        c = np.where(total > 0, (c0**2 + w**2) / total, c0)
    return v, c, seen


@pytest.mark.parametrize("mode", ["decay", "confidence"])
def test_matches_numpy_over_steps(mode):
    rng = np.random.default_rng(4)
    state = init_map(SPEC)
    value = np.zeros((SPEC.rows, SPEC.cols))
    conf = np.zeros_like(value)
    ever = np.zeros(value.shape, bool)
    for step in range(4):
        depth, _, pose = synthetic_observation(SPEC, rng)
        pose[:2] *= 0.2  # stay close so the cones overlap
        score = float(rng.uniform(0.1, 0.9))
        state = UPDATE(SPEC, state, score, depth, pose, 0.1, mode=mode)
        value, conf, seen = _numpy_update(SPEC, value, conf, score, depth, pose, 0.1, mode)
        mask = np.asarray(observed_mask(SPEC, depth, pose))
        assert (mask != seen).sum() <= 0.002 * seen.sum(), "observed cones differ"
        assert seen.sum() > 100
        ever |= mask != seen
    ok = ~ever
    np.testing.assert_allclose(np.asarray(state.value)[ok], value[ok], atol=1e-5)
    np.testing.assert_allclose(np.asarray(state.confidence)[ok], conf[ok], atol=1e-5)


def _wall(spec, distance):
    f, cy = spec.focal_px, (spec.height - 1) / 2.0
    up = (cy - np.arange(spec.height)) / f
    floor = np.where(up < 0, spec.camera_height_m / np.maximum(-up, 1e-9), np.inf)
    depth = np.minimum(floor, distance)[:, None].repeat(spec.width, 1)
    return np.clip(depth, spec.min_depth_m, spec.max_depth_m).astype(np.float32)


def test_occluded_cells_are_not_observed():
    pose = np.zeros(3, np.float32)  # looking along +x = +col
    r, c = SPEC.rows // 2, SPEC.cols // 2
    seen = np.asarray(observed_mask(SPEC, _wall(SPEC, 2.0), pose))
    assert seen[r, c + 1 : c + 40].all() and not seen[r, c + 41 :].any()
    seen_far = np.asarray(observed_mask(SPEC, np.full((SPEC.height, SPEC.width), SPEC.max_depth_m, np.float32), pose))
    assert seen_far[r, c + 1 : c + 100].all() and not seen_far[r, c + 101 :].any()
    assert not seen_far[:, : c - 1].any()  # nothing behind the camera


def test_decay_formula_and_bad_inputs():
    depth = _wall(SPEC, 3.0)
    pose = np.zeros(3, np.float32)
    s1 = UPDATE(SPEC, init_map(SPEC), 0.5, depth, pose, 0.2, mode="decay")
    s2 = UPDATE(SPEC, s1, 0.25, depth, pose, 0.2, mode="decay")
    cell = (SPEC.rows // 2, SPEC.cols // 2 + 20)
    assert float(s2.value[cell]) == pytest.approx(0.25 + 0.8 * 0.5)
    s3 = UPDATE(SPEC, s2, float("nan"), depth, pose, 0.2, mode="decay")  # NaN score: decay only
    assert float(s3.value[cell]) == pytest.approx(0.8 * (0.25 + 0.8 * 0.5))
    bad = np.full_like(depth, np.nan)
    for mode in ("decay", "confidence"):
        out = UPDATE(SPEC, s2, 0.7, bad, pose, 0.2, mode=mode)
        assert np.isfinite(np.asarray(out.value)).all() and np.isfinite(np.asarray(out.confidence)).all()
        if mode == "decay":
            np.testing.assert_allclose(out.value, 0.8 * np.asarray(s2.value), rtol=1e-6)


def test_batched_equals_loop_jit_equals_eager_no_retrace():
    rng = np.random.default_rng(9)
    obs = [synthetic_observation(SPEC, rng) for _ in range(3)]
    depth, _, pose = (np.stack(x) for x in zip(*obs))
    score = np.array([0.2, 0.5, 0.9], np.float32)
    def states_fresh():
        return jax.vmap(lambda _: init_map(SPEC))(jnp.arange(3))

    for mode in ("decay", "confidence"):
        states = states_fresh()
        batched = batched_update_value(SPEC, states, score, depth, pose, 0.1, mode=mode)
        single = jax.jit(partial(update_value, SPEC, mode=mode))
        for i in range(3):
            one = single(init_map(SPEC), score[i], depth[i], pose[i], 0.1)
            assert float(one.value.max()) > 0
            np.testing.assert_allclose(batched.value[i], one.value, atol=1e-5)
            np.testing.assert_allclose(batched.confidence[i], one.confidence, atol=1e-5)
        shared = jax.vmap(partial(update_value, SPEC, mode=mode), in_axes=(0, 0, 0, 0, None))
        np.testing.assert_allclose(shared(states_fresh(), score, depth, pose, 0.1).value, batched.value, atol=1e-5)
        eager = update_value(SPEC, init_map(SPEC), score[0], depth[0], pose[0], 0.1, mode=mode)
        np.testing.assert_allclose(eager.value, single(init_map(SPEC), score[0], depth[0], pose[0], 0.1).value, atol=1e-5)

    @jax.jit
    @chex.assert_max_traces(n=1)
    def traced(state, score, depth, pose):
        return update_value(SPEC, state, score, depth, pose, 0.1)

    state = traced(init_map(SPEC), score[0], depth[0], pose[0])
    traced(state, score[1], depth[1], pose[1]).value.block_until_ready()


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    pose=st.tuples(st.floats(-7, 7), st.floats(-7, 7), st.floats(-7, 7)),
    seed=st.integers(0, 2**31 - 1),
    score=st.one_of(st.floats(-1, 1), st.just(float("nan")), st.just(float("inf"))),
    mode=st.sampled_from(["decay", "confidence"]),
)
def test_property_finite_and_bounded(pose, seed, score, mode):
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.0, SPEC.max_depth_m + 1.0, (SPEC.height, SPEC.width)).astype(np.float32)
    bad = rng.random(depth.shape) < 0.3
    depth[bad] = rng.choice(np.array([0.0, np.nan, np.inf, -1.0], np.float32), int(bad.sum()))
    pose = np.array(pose, np.float32)
    first = UPDATE(SPEC, init_map(SPEC), 0.5, *_room(rng), 0.1, mode=mode)
    out = UPDATE(SPEC, first, score, depth, pose, 0.1, mode=mode)
    value, conf = np.asarray(out.value), np.asarray(out.confidence)
    assert np.isfinite(value).all() and np.isfinite(conf).all()
    assert (conf >= 0).all() and (conf <= 1 + 1e-6).all()
    if np.isfinite(score):  # the first step left 0 or 0.5; decay: s + 0.9 V; confidence: a weighted mean
        hi = 0.9 * 0.5 + max(score, 0.0) if mode == "decay" else max(score, 0.5)
        assert value.min() >= min(score, 0.0) - 1e-5 and value.max() <= hi + 1e-5
    else:
        assert value.max() <= 0.5 + 1e-6


def _room(rng):
    depth, _, pose = synthetic_observation(SPEC, rng)
    return depth, pose
