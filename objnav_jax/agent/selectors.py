"""Frontier selectors (``agent.selector``): which frontier an environment explores next.

Every selector sees, per environment that reselects, a :class:`FrontierInfo` (host numpy, K
fixed) and returns a :class:`Choice`; requests of all environments arrive together so that
model calls batch. ``random`` is no frontier selector: Table I's Random Walking is a random
action policy (see :mod:`objnav_jax.agent.loop`).

* ``nearest``: the reachable frontier of least geodesic distance (classic frontier-based
  exploration, Yamauchi 1997).
* ``value``: the reachable frontier of highest value-map score around it (VLFM-like), ties to
  the nearest.
* ``lm``: an offline language score: the categories mapped around each frontier written as a
  sentence, its cosine similarity with T_target (same embedder as the value map), plus the
  normalised value score, minus the normalised path distance (weights below).
* ``vlm``: the paper's choice by the VLM (:mod:`objnav_jax.agent.vlm_selector`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple, Protocol

import numpy as np

from objnav_jax.agent.scoring import TextScorer
from objnav_jax.categories import CATEGORIES

__all__ = [
    "Choice",
    "FrontierInfo",
    "LmSelector",
    "SelectRequest",
    "Selector",
    "frontier_sentence",
    "make_selector",
    "nearest_index",
    "value_index",
]

LM_WEIGHTS = (1.0, 0.5, 0.5)  # (text similarity, value / max value, distance / max distance)


class FrontierInfo(NamedTuple):
    """One environment's candidate frontiers (K fixed, host numpy).

    points  f32 [K, 2]     fine map (row, col)
    valid   bool [K]       a frontier, reachable and not given up on
    dist_m  f32 [K]        geodesic metres from the agent on the planning grid (inf: unreachable)
    value   f32 [K]        largest value-map score within the value radius of the point
    near    bool [K, 16]   categories (objnav_jax.categories order) mapped near the point
    """

    points: np.ndarray
    valid: np.ndarray
    dist_m: np.ndarray
    value: np.ndarray
    near: np.ndarray


class SelectRequest(NamedTuple):
    """A reselection: the slot, its goal category, its frontiers, and for ``vlm`` the prompt
    (semantic map, value map, uint8 [H, W, 3], frontier pixels (x, y) i32 [K, 2], colour legend)."""

    slot: int
    category: str
    info: FrontierInfo
    images: tuple[np.ndarray, np.ndarray, np.ndarray, str] | None = None


class Choice(NamedTuple):
    """index: the chosen frontier (None: no valid frontier); for ``vlm``: whether the model was
    asked, its raw reply, and the fallback reason when the value choice was used instead."""

    index: int | None
    called: bool = False
    reply: str | None = None
    fallback: str | None = None


class Selector(Protocol):
    needs_images: bool

    def choose(self, requests: Sequence[SelectRequest]) -> list[Choice]: ...


def nearest_index(info: FrontierInfo) -> int | None:
    """The valid frontier of least dist_m."""
    if not info.valid.any():
        return None
    return int(np.argmin(np.where(info.valid, info.dist_m, np.inf)))


def value_index(info: FrontierInfo, distance_weight: float = 0.0) -> int | None:
    """The valid frontier of largest ``value / max value - distance_weight * dist / max dist``
    (weight 0: the largest value, VLFM's choice); ties (within 1e-6) go to the nearest."""
    if not info.valid.any():
        return None
    value = np.where(info.valid, info.value, -np.inf)
    if distance_weight > 0.0:
        top = max(float(value.max()), 1e-6)
        far = max(float(np.max(np.where(info.valid, info.dist_m, 0.0))), 1e-6)
        value = np.where(info.valid, info.value / top - distance_weight * info.dist_m / far, -np.inf)
    best = value >= value.max() - 1e-6
    return int(np.argmin(np.where(best & info.valid, info.dist_m, np.inf)))


def frontier_sentence(near: np.ndarray) -> str:
    """The lm selector's description of a frontier from its nearby categories bool [16]."""
    names = [CATEGORIES[k].replace("_", " ") for k in np.flatnonzero(near)]
    if not names:
        return "An unexplored doorway or corridor with no objects seen nearby."
    return "An unexplored area next to " + ", ".join(f"a {n}" for n in names) + "."


class _FnSelector:
    needs_images = False

    def __init__(self, fn: Callable[[FrontierInfo], int | None]):
        self.fn = fn

    def choose(self, requests: Sequence[SelectRequest]) -> list[Choice]:
        return [Choice(self.fn(r.info)) for r in requests]


class LmSelector:
    """The offline language-scored choice; one batched embedding call per reselection step."""

    needs_images = False

    def __init__(self, scorer: TextScorer, weights: tuple[float, float, float] = LM_WEIGHTS):
        self.scorer = scorer
        self.weights = weights

    def scores(self, requests: Sequence[SelectRequest]) -> list[np.ndarray]:
        """f32 [K] per request (-inf on invalid frontiers)."""
        texts, cats, spans = [], [], []
        for r in requests:
            idx = np.flatnonzero(r.info.valid)
            spans.append(idx)
            texts += [frontier_sentence(r.info.near[k]) for k in idx]
            cats += [r.category] * len(idx)
        sims = self.scorer.similarity(texts, cats)
        out, start = [], 0
        w_text, w_value, w_dist = self.weights
        for r, idx in zip(requests, spans):
            score = np.full(r.info.valid.shape, -np.inf, np.float32)
            if len(idx):
                sim = sims[start : start + len(idx)]
                value = r.info.value[idx]
                dist = r.info.dist_m[idx]
                score[idx] = (
                    w_text * sim
                    + w_value * value / max(float(value.max()), 1e-6)
                    - w_dist * dist / max(float(dist.max()), 1e-6)
                )
            start += len(idx)
            out.append(score)
        return out

    def choose(self, requests: Sequence[SelectRequest]) -> list[Choice]:
        return [
            Choice(int(np.argmax(s)) if np.isfinite(s).any() else None) for s in self.scores(requests)
        ]


def make_selector(cfg, models, scorer: TextScorer | None) -> Selector | None:
    """The selector of ``cfg.agent.selector`` (None for ``random``, which picks actions)."""
    kind = cfg.agent.selector
    if kind == "random":
        return None
    if kind == "nearest":
        return _FnSelector(nearest_index)
    if kind == "value":
        weight = cfg.agent.value_distance_weight
        return _FnSelector(lambda info: value_index(info, weight))
    if kind == "lm":
        return LmSelector(scorer)
    if kind == "vlm":
        from objnav_jax.agent.vlm_selector import VlmSelector

        return VlmSelector(cfg, models)
    raise ValueError(f"agent.selector: unknown selector {kind!r}")
