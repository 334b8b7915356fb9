"""Paired comparison of two runs on the same episodes: the mean difference of a metric and its
bootstrap confidence interval (episodes resampled with replacement, the pairing kept)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from objnav_jax.errors import UserError
from objnav_jax.eval.results import episode_key

__all__ = ["PairedDifference", "paired_difference"]


class PairedDifference(NamedTuple):
    """mean of (run - baseline) over the shared episodes, its [low, high] interval, the count."""

    mean: float
    low: float
    high: float
    episodes: int


def paired_difference(run: list[dict], baseline: list[dict], metric: str = "spl", resamples: int = 10_000,
                      level: float = 0.95, seed: int = 0) -> PairedDifference:
    """Bootstrap ``level`` interval of mean(run[metric] - baseline[metric]) over the episodes
    both record lists hold (matched by scene and episode id); UserError when they share none
    or their episode sets differ."""
    a = {episode_key(r): float(r[metric]) for r in run}
    b = {episode_key(r): float(r[metric]) for r in baseline}
    if not a or set(a) != set(b):
        raise UserError(f"paired comparison: the runs hold different episodes ({len(set(a) & set(b))} shared, "
                        f"{len(a)} and {len(b)} in all)")
    keys = sorted(a)
    diff = np.array([a[k] - b[k] for k in keys])
    rng = np.random.default_rng(seed)
    means = diff[rng.integers(0, len(diff), size=(resamples, len(diff)))].mean(axis=1)
    tail = (1.0 - level) / 2 * 100
    low, high = np.percentile(means, [tail, 100 - tail])
    return PairedDifference(float(diff.mean()), float(low), float(high), len(diff))
