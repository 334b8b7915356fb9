"""What every frontier selector shares: what it needs, the request and choice types, the two
protocols, and the scoring helpers. A leaf: it imports no selector and nothing of the agent.

A selector chooses among one reselecting slot's candidates (objnav_jax/agent/step.py's
``Candidates``, K fixed). Two kinds:

* a :class:`DeviceSelector` chooses inside the compiled step, ``choose_on_device(cands, inputs)
  -> i32 []`` (-1: none), traced by both drivers; it must be hashable (a frozen dataclass);
* a :class:`HostSelector` (a model in the loop) gets, per reselecting slot, a
  :class:`SelectRequest` of host numpy arrays and returns a :class:`Choice`; the requests of all
  slots arrive together so that model calls batch.

Each declares its :class:`Needs`; the runners ask it, never a list of names.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

from objnav_jax.categories import ALL_CATEGORIES
from objnav_jax.sim.types import Episode

__all__ = [
    "Choice",
    "DeviceSelector",
    "FrontierInfo",
    "HostSelector",
    "MapCrop",
    "Needs",
    "SelectRequest",
    "frontier_sentence",
    "value_index",
]


@dataclass(frozen=True)
class Needs:
    """What a selector needs from the run.

    models        a ModelClient (the sentence embedder; the VLM when ``vlm``)
    vlm           a VLM backend (vlm.backend transformers or openai), not only the offline models
    value_map     the value map (captions scored every ``agent.caption_frames`` steps)
    map_crop      host requests carry a MapCrop of the slot's maps
    ground_truth  privileged: the simulator's geodesic field (procedural backend only)
    """

    models: bool = False
    vlm: bool = False
    value_map: bool = False
    map_crop: bool = False
    ground_truth: bool = False


class FrontierInfo(NamedTuple):
    """One environment's candidate frontiers (K fixed, host numpy).

    points  f32 [K, 2]     fine map (row, col)
    valid   bool [K]       a frontier, reachable and not given up on
    dist_m  f32 [K]        geodesic metres from the agent on the planning grid (inf: unreachable)
    value   f32 [K]        largest value-map score within the value radius of the point
    near    bool [K, 16]   categories (objnav_jax.categories order) mapped near the point
    sizes   i32 [K]        cells of the frontier (largest first)
    """

    points: np.ndarray
    valid: np.ndarray
    dist_m: np.ndarray
    value: np.ndarray
    near: np.ndarray
    sizes: np.ndarray


class MapCrop(NamedTuple):
    """A slot's maps around its explored area and frontiers (host copies, for selectors that
    look at the map: ``needs.map_crop``).

    grid    u8 [C, h, w]  map channels of rows r0..r0+h, columns c0..c0+w
    value   f32 [h, w]    value map of the same cells
    origin  i32 [2]       (r0, c0): fine cell of the crop's top-left corner
    """

    grid: np.ndarray
    value: np.ndarray
    origin: np.ndarray


class SelectRequest(NamedTuple):
    """A reselection: the slot, its goal category, its frontiers, the map crop (selectors with
    ``needs.map_crop``) and the episode."""

    slot: int
    category: str
    info: FrontierInfo
    maps: MapCrop | None = None
    episode: Episode | None = None


class Choice(NamedTuple):
    """index: the chosen frontier (None: no valid frontier); for ``vlm``: whether the model was
    asked, its raw reply, and the fallback reason when the value choice was used instead."""

    index: int | None
    called: bool = False
    reply: str | None = None
    fallback: str | None = None


class HostSelector(Protocol):
    needs: Needs

    def choose(self, requests: Sequence[SelectRequest]) -> list[Choice]: ...


class DeviceSelector(Protocol):
    """Hashable; ``inputs``: the per-slot arrays it needs (the oracle's ground truth), else None."""

    needs: Needs

    def choose_on_device(self, cands: Any, inputs: Any) -> Any: ...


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
    """The lm selector's description of a frontier from its nearby categories bool [C - 4]."""
    names = [ALL_CATEGORIES[k].replace("_", " ") for k in np.flatnonzero(near)]
    if not names:
        return "An unexplored doorway or corridor with no objects seen nearby."
    return "An unexplored area next to " + ", ".join(f"a {n}" for n in names) + "."
