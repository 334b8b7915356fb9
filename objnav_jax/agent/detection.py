"""Semantic sources: the simulator's ground truth, noisy ground truth, or a detector model.

``gt`` passes the simulator's category image through (the paper's "with ground truth semantic").
``noisy`` reproduces the paper's detection failure modes (VI) on the ground truth, per
environment, deterministically from (agent.seed, episode salt, step):

* missed detections: an object instance is never labelled with probability ``miss_rate``
  (drawn once per instance and episode, so a missed goal stays missed -> max_steps);
* false positives: with probability ``false_positive_rate`` a frame gets a wrong blob of a goal
  category (1/8 of the image side) -> the agent may stop at it (stopped_too_far);
* position offsets: every instance's labels shift sideways by a per-instance offset drawn from
  N(0, offset_m) metres, converted to pixels at each pixel's depth -> labels land beside the
  object.

``model`` asks the model server's ``detect`` (objnav_jax.models.detectors: Mask2Former or
OWLv2 through transformers) every ``detection.every_steps``-th step of an episode; the agent
(``BatchAgent._semantics``) batches the slots that detect into one call (docs/detection.md).
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from objnav_jax.categories import GOAL_CATEGORIES, category_id
from objnav_jax.config import Config, DetectionConfig

__all__ = ["NoiseParams", "detects_at", "needs_model_server", "noisy_labels"]

_GOAL_IDS = tuple(category_id(c) for c in GOAL_CATEGORIES)


class NoiseParams(NamedTuple):
    """Noise settings: rates and offset std (metres), and the camera's focal length (pixels)."""

    miss_rate: float
    false_positive_rate: float
    offset_m: float
    focal_px: float

    @classmethod
    def from_config(cls, det: DetectionConfig, focal_px: float) -> NoiseParams:
        return cls(det.miss_rate, det.false_positive_rate, det.offset_m, float(focal_px))


def _hash_uniform(ids: jnp.ndarray, salt: jnp.ndarray) -> jnp.ndarray:
    """f32 in [0, 1) from uint32 ids and a uint32 salt (a murmur3 finaliser); same shape as ids."""
    h = ids.astype(jnp.uint32) * jnp.uint32(0x9E3779B1) ^ salt.astype(jnp.uint32)
    h = h ^ (h >> 16)
    h = h * jnp.uint32(0x85EBCA6B)
    h = h ^ (h >> 13)
    h = h * jnp.uint32(0xC2B2AE35)
    h = h ^ (h >> 16)
    return (h >> 8).astype(jnp.float32) / jnp.float32(1 << 24)


def _noisy_one(
    focal_px: float,
    rates: jnp.ndarray,
    key: jnp.ndarray,
    semantic: jnp.ndarray,
    instance: jnp.ndarray,
    depth: jnp.ndarray,
    salt: jnp.ndarray,
) -> jnp.ndarray:
    """One frame: rates f32 [3] (miss_rate, false_positive_rate, offset_m), semantic i32 [H, W],
    instance i32 [H, W], depth f32 [H, W] (m), salt u32 [] -> noisy category ids i32 [H, W]."""
    h, w = semantic.shape
    miss_rate, fp_rate, offset_m = rates[0], rates[1], rates[2]
    label = semantic.astype(jnp.int32)
    missed = _hash_uniform(instance, salt) < miss_rate
    label = jnp.where(missed & (instance > 0), 0, label)
    # position offsets: every instance's labels move sideways by N(0, offset_m) metres
    u1 = _hash_uniform(instance, salt ^ jnp.uint32(0x5BD1E995))
    u2 = _hash_uniform(instance, salt ^ jnp.uint32(0x27D4EB2F))
    normal = jnp.sqrt(-2.0 * jnp.log1p(-u1)) * jnp.cos(2.0 * jnp.pi * u2)  # Box-Muller
    du = jnp.round(focal_px * offset_m * normal / jnp.maximum(depth, 0.1)).astype(jnp.int32)
    cols = jnp.arange(w, dtype=jnp.int32)[None, :] + du
    rows = jnp.broadcast_to(jnp.arange(h, dtype=jnp.int32)[:, None], (h, w))
    dest = jnp.where((label > 0) & (cols >= 0) & (cols < w), rows * w + cols, h * w)
    label = jnp.zeros(h * w, jnp.int32).at[dest.ravel()].max(label.ravel(), mode="drop").reshape(h, w)
    # false positives: a blob of a goal category, 1/8 of the image side
    k_fire, k_r, k_c, k_cat = jax.random.split(key, 4)
    fire = jax.random.uniform(k_fire) < fp_rate
    bh, bw = max(h // 8, 1), max(w // 8, 1)
    r0 = jax.random.randint(k_r, (), h // 3, max(h - bh, h // 3 + 1))
    c0 = jax.random.randint(k_c, (), 0, max(w - bw, 1))
    cat = jnp.asarray(_GOAL_IDS, jnp.int32)[jax.random.randint(k_cat, (), 0, len(_GOAL_IDS))]
    rr = jnp.arange(h)[:, None]
    cc = jnp.arange(w)[None, :]
    blob = fire & (rr >= r0) & (rr < r0 + bh) & (cc >= c0) & (cc < c0 + bw)
    return jnp.where(blob, cat, label)


@partial(jax.jit, static_argnums=0)
def _noisy_batch(focal_px, rates, seed, step, semantic, instance, depth, salt):
    base = jax.random.PRNGKey(seed)
    keys = jax.vmap(lambda s, t: jax.random.fold_in(jax.random.fold_in(base, s), t))(salt, step)
    one = partial(_noisy_one, focal_px, rates)
    return jax.vmap(one)(keys, semantic, instance, depth, salt)


def noisy_labels(
    params: NoiseParams,
    seed: jnp.ndarray,
    step: jnp.ndarray,
    semantic: jnp.ndarray,
    instance: jnp.ndarray,
    depth: jnp.ndarray,
    salt: jnp.ndarray,
) -> jnp.ndarray:
    """Batched noisy ground truth: seed u32 [], step i32 [B], semantic/instance i32 [B, H, W],
    depth f32 [B, H, W], salt u32 [B] (one per episode) -> i32 [B, H, W]. Jitted once per
    focal length (the rates are traced, so sweeping them does not recompile)."""
    rates = jnp.array([params.miss_rate, params.false_positive_rate, params.offset_m], jnp.float32)
    return _noisy_batch(params.focal_px, rates, seed, step, semantic, instance, depth, salt)


def needs_model_server(cfg: Config) -> bool:
    """Whether a run of ``cfg`` needs the model server (``build_models``; the Ray model actor):
    its selector calls models, or ``detection.mode=model``."""
    from objnav_jax.agent.selectors import selector_info

    return selector_info(cfg.agent.selector).needs.models or cfg.detection.mode == "model"


def detects_at(step: int, every_steps: int) -> bool:
    """Whether an episode's ``step``-th observation (0: the first) is sent to the detector."""
    return step % every_steps == 0
