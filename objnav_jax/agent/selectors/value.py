"""``agent.selector: value``: the reachable frontier of highest value-map score around it
(VLFM-like), less ``agent.value_distance_weight`` times its normalised distance; ties to the nearest."""

from __future__ import annotations

from collections.abc import Sequence

from objnav_jax.agent.selectors.base import Choice, SelectRequest, value_index

__all__ = ["ValueSelector"]


class ValueSelector:
    needs_maps = False

    def __init__(self, distance_weight: float = 0.0):
        self.distance_weight = distance_weight

    def choose(self, requests: Sequence[SelectRequest]) -> list[Choice]:
        return [Choice(value_index(r.info, self.distance_weight)) for r in requests]
