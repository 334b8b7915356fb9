"""Frontier selectors (``agent.selector``): which frontier an environment explores next.

One module per selector, sharing the types and helpers of :mod:`.base` (a leaf):

* ``nearest`` (:mod:`.nearest`): the reachable frontier of least geodesic distance;
* ``value`` (:mod:`.value`): the highest value-map score around the frontier (VLFM-like);
* ``lm`` (:mod:`.lm`): an offline language score of the categories mapped near the frontier;
* ``vlm`` (:mod:`.vlm`): the paper's choice by the VLM, from map images;
* ``oracle`` (:mod:`.oracle`): privileged, the headroom of frontier selection (not a method).

``random`` is no frontier selector: Table I's Random Walking is a random action policy (the
agent's, see objnav_jax/agent/decide.py). :func:`make_selector` is the one factory.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from objnav_jax.agent.selectors.base import (
    Choice,
    FrontierInfo,
    MapCrop,
    Selector,
    SelectRequest,
    frontier_sentence,
    nearest_index,
    value_index,
)
from objnav_jax.agent.selectors.lm import LmSelector

__all__ = [
    "Choice",
    "FrontierInfo",
    "LmSelector",
    "MapCrop",
    "SelectRequest",
    "Selector",
    "frontier_sentence",
    "make_selector",
    "nearest_index",
    "value_index",
]


def make_selector(cfg, models=None, scorer=None, spec=None,
                  ground_truth: Callable[[int], np.ndarray] | None = None) -> Selector | None:
    """The selector of ``cfg.agent.selector`` (None for ``random``, which picks actions).

    models: the ModelClient (``vlm``); scorer: the TextScorer (``lm``); spec and ground_truth
    (``slot -> f32 [N, M]`` geodesic field of the slot's episode): ``oracle`` only."""
    kind = cfg.agent.selector
    if kind == "random":
        return None
    if kind == "nearest":
        from objnav_jax.agent.selectors.nearest import NearestSelector

        return NearestSelector()
    if kind == "value":
        from objnav_jax.agent.selectors.value import ValueSelector

        return ValueSelector(cfg.agent.value_distance_weight)
    if kind == "lm":
        return LmSelector(scorer)
    if kind == "vlm":
        from objnav_jax.agent.selectors.vlm import VlmSelector

        return VlmSelector(cfg, models)
    if kind == "oracle":  # a diagnostic that reads the simulator's geodesic field
        if ground_truth is None:
            raise ValueError("agent.selector=oracle needs the simulator's ground truth (sim.backend=procedural)")
        from objnav_jax.agent.selectors.oracle import OracleSelector

        return OracleSelector(spec, ground_truth)
    raise ValueError(f"agent.selector: unknown selector {kind!r}")
