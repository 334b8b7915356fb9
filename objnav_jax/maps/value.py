"""Value map (paper III.B): the VLM caption's similarity to the target spread over what was seen.

Observed cells are the field-of-view cone clipped by the depth: a cell is observed when its
centre lies in the horizontal field of view, no farther (z) than its image column's free depth
(:func:`geometry.column_free_depth`), so cells behind an obstacle are not observed. Only a
window of ``spec.window_shape`` cells is evaluated.

Two fusion modes, chosen by the static ``mode`` argument:

* ``"decay"`` (the paper's formula, our documented reading): observed cells get
  ``V <- s + (1 - d) V``, all other cells ``V <- (1 - d) V``; ``confidence`` becomes 1 where
  ever observed.
* ``"confidence"`` (VLFM's fusion): an observation has the weight
  ``c = cos^2(angle off the optical axis / (hfov / 2) * pi / 2)``; with the old weight
  ``c0 = (1 - d) confidence``, ``V <- (c0 V + c s) / (c0 + c)`` and
  ``confidence <- (c0^2 + c^2) / (c0 + c)`` where ``c0 + c > 0`` (``d = 0`` is VLFM exactly).

A non-finite score updates nothing but the decay.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Literal

import jax
import jax.numpy as jnp
from jax import lax

from objnav_jax.maps.geometry import column_free_depth, view_cone, window_origin
from objnav_jax.maps.spec import MapSpec
from objnav_jax.maps.state import MapState

__all__ = ["ValueMode", "batched_update_value", "observed_cone", "observed_mask", "update_value"]

ValueMode = Literal["decay", "confidence"]


def observed_cone(spec: MapSpec, depth: jnp.ndarray, pose: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """The cells observed from ``pose``, within the update window.

    depth f32 [H, W], pose f32 [3] -> (origin i32 [2] window top-left, seen bool [h, w],
    angle f32 [h, w] radians off the optical axis), (h, w) = ``spec.window_shape``."""
    shape = spec.window_shape
    origin = window_origin(spec, pose, shape)
    seen, angle = view_cone(spec, column_free_depth(spec, jnp.asarray(depth, jnp.float32)), pose, origin, shape)
    return origin, seen, angle


def observed_mask(spec: MapSpec, depth: jnp.ndarray, pose: jnp.ndarray) -> jnp.ndarray:
    """bool [N, M]: the observed cells of :func:`observed_cone` placed on the whole map."""
    origin, seen, _ = observed_cone(spec, depth, pose)
    full = jnp.zeros((spec.rows, spec.cols), jnp.bool_)
    return lax.dynamic_update_slice(full, seen, (origin[0], origin[1]))


def update_value(
    spec: MapSpec,
    state: MapState,
    score: jnp.ndarray,
    depth: jnp.ndarray,
    pose: jnp.ndarray,
    decay: jnp.ndarray,
    mode: ValueMode = "decay",
) -> MapState:
    """One value-map update of one environment.

    score f32 [] (cos_sim(T_image, T_target)), depth f32 [H, W] (m), pose f32 [3], decay f32 []
    (d in [0, 1]); ``mode`` is static. Returns the state with new ``value`` and ``confidence``."""
    score = jnp.asarray(score, jnp.float32)
    keep = 1.0 - jnp.asarray(decay, jnp.float32)
    origin, seen, angle = observed_cone(spec, depth, pose)
    seen = seen & jnp.isfinite(score)
    score = jnp.where(jnp.isfinite(score), score, 0.0)
    start = (origin[0], origin[1])
    shape = spec.window_shape
    if mode == "decay":
        value = state.value * keep
        window = lax.dynamic_slice(value, start, shape)
        value = lax.dynamic_update_slice(value, jnp.where(seen, window + score, window), start)
        conf = lax.dynamic_slice(state.confidence, start, shape)
        confidence = lax.dynamic_update_slice(state.confidence, jnp.where(seen, 1.0, conf), start)
        return state._replace(value=value, confidence=confidence)
    if mode != "confidence":
        raise ValueError(f"update_value: unknown mode {mode!r} (decay, confidence)")
    confidence = state.confidence * keep
    half_fov = math.radians(spec.hfov_deg) / 2.0
    weight = jnp.where(seen, jnp.cos(jnp.clip(angle / half_fov, -1.0, 1.0) * (math.pi / 2.0)) ** 2, 0.0)
    c0 = lax.dynamic_slice(confidence, start, shape)
    v0 = lax.dynamic_slice(state.value, start, shape)
    total = c0 + weight
    safe = jnp.where(total > 0.0, total, 1.0)
    v1 = jnp.where(total > 0.0, (c0 * v0 + weight * score) / safe, v0)
    c1 = jnp.where(total > 0.0, (c0 * c0 + weight * weight) / safe, c0)
    value = lax.dynamic_update_slice(state.value, v1, start)
    confidence = lax.dynamic_update_slice(confidence, c1, start)
    return state._replace(value=value, confidence=confidence)


@partial(jax.jit, static_argnums=(0, 6), donate_argnums=1)
def batched_update_value(
    spec: MapSpec, states: MapState, score, depth, pose, decay, mode: ValueMode = "decay"
) -> MapState:
    """:func:`update_value` over a batch: states [B, ...], score f32 [B], depth f32 [B, H, W],
    pose f32 [B, 3], decay f32 [] or [B]. Jitted (``mode`` static); ``states`` is donated."""
    decay = jnp.broadcast_to(jnp.asarray(decay, jnp.float32), score.shape)
    return jax.vmap(partial(update_value, spec, mode=mode))(states, score, depth, pose, decay)
