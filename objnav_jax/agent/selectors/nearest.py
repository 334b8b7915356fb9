"""``agent.selector: nearest``: the reachable frontier of least geodesic distance (classic
frontier-based exploration, Yamauchi 1997; Table I's Frontier Based Method)."""

from __future__ import annotations

from collections.abc import Sequence

from objnav_jax.agent.selectors.base import Choice, SelectRequest, nearest_index

__all__ = ["NearestSelector"]


class NearestSelector:
    needs_maps = False

    def choose(self, requests: Sequence[SelectRequest]) -> list[Choice]:
        return [Choice(nearest_index(r.info)) for r in requests]
