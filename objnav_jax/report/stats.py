"""Statistics of the report: rates of a set of records, bootstrap intervals, groups.

Rates follow :mod:`objnav_jax.eval.summary`: SR, SPL and SoftSPL average over every episode
(a missing SPL counts 0), distance to goal over the finite values.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from objnav_jax.eval.results import episode_key
from objnav_jax.eval.summary import failure_key

__all__ = ["Interval", "bootstrap_interval", "failure_groups", "group_rows", "rates", "values"]

RESAMPLES = 2000
LEVEL = 0.95


class Interval(NamedTuple):
    """The mean of the values and its bootstrap [low, high] interval."""

    mean: float
    low: float
    high: float


def values(records: list[dict], metric: str) -> np.ndarray:
    """f64 [N]: ``metric`` of each record; success as 0/1, a missing value as 0."""
    return np.array([float(r[metric] or 0.0) for r in records], np.float64)


def bootstrap_interval(x: np.ndarray, resamples: int = RESAMPLES, level: float = LEVEL, seed: int = 0) -> Interval:
    """Percentile bootstrap ``level`` interval of mean(x): ``resamples`` resamples of len(x)
    values drawn with replacement by ``np.random.default_rng(seed)``."""
    x = np.asarray(x, np.float64)
    if len(x) == 0:
        return Interval(math.nan, math.nan, math.nan)
    idx = np.random.default_rng(seed).integers(0, len(x), size=(resamples, len(x)))
    means = x[idx].mean(axis=1)
    tail = (1.0 - level) / 2 * 100
    low, high = np.percentile(means, [tail, 100 - tail])
    return Interval(float(x.mean()), float(low), float(high))


def rates(records: list[dict]) -> dict[str, float | int | None]:
    """episodes, success_rate, spl, soft_spl, distance_to_goal (None without finite values)."""
    dtg = [float(r["distance_to_goal"]) for r in records
           if r["distance_to_goal"] is not None and math.isfinite(float(r["distance_to_goal"]))]
    n = len(records)
    return {
        "episodes": n,
        "success_rate": float(values(records, "success").mean()) if n else None,
        "spl": float(values(records, "spl").mean()) if n else None,
        "soft_spl": float(values(records, "soft_spl").mean()) if n else None,
        "distance_to_goal": sum(dtg) / len(dtg) if dtg else None,
    }


def group_rows(records: list[dict], key: Callable[[dict], str], resamples: int = RESAMPLES) -> list[dict]:
    """One row per group (sorted by name): group, episodes, and SR / SPL with their intervals
    (``sr``, ``spl``: :class:`Interval`)."""
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in records:
        groups[key(r)].append(r)
    return [
        {
            "group": name,
            "episodes": len(rs),
            "sr": bootstrap_interval(values(rs, "success"), resamples),
            "spl": bootstrap_interval(values(rs, "spl"), resamples),
        }
        for name, rs in sorted(groups.items())
    ]


def failure_groups(records: list[dict]) -> dict[str, list[str]]:
    """Failure bucket (summary.failure_key, success left out) -> the episode keys, most frequent first."""
    groups: dict[str, list[str]] = defaultdict(list)
    for r in records:
        reason = failure_key(r["failure_reason"])
        if reason != "success":
            groups[reason].append(episode_key(r))
    return dict(sorted(groups.items(), key=lambda kv: (-len(kv[1]), kv[0])))
