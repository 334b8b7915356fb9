"""Counters of one call kind of the model server (``ModelServer.stats()`` in summary.json)."""

from __future__ import annotations

import collections

import numpy as np

__all__ = ["KindStats"]


class KindStats:
    """Counters of one call kind; ``as_dict`` is what summary.json shows."""

    def __init__(self, keep: int = 10000):
        self.calls = self.requests = self.batches = self.timeouts = self.errors = self.no_replies = 0
        self.model_time_s = 0.0
        self.batch_sizes: collections.Counter[int] = collections.Counter()
        self.waits_ms: collections.deque[float] = collections.deque(maxlen=keep)  # recent
        self.wait_sum_ms = self.wait_max_ms = 0.0

    def as_dict(self) -> dict:
        waits = np.asarray(self.waits_ms, np.float64)
        served = sum(size * n for size, n in self.batch_sizes.items())
        return {
            "calls": self.calls,
            "requests": self.requests,
            "batches": self.batches,
            "mean_batch_size": served / self.batches if self.batches else 0.0,
            "batch_size_hist": {str(k): v for k, v in sorted(self.batch_sizes.items())},
            "queue_wait_ms": {
                "mean": self.wait_sum_ms / served if served else 0.0,
                "p50": float(np.percentile(waits, 50)) if waits.size else 0.0,
                "p95": float(np.percentile(waits, 95)) if waits.size else 0.0,
                "max": self.wait_max_ms,
            },
            "model_time_s": self.model_time_s,
            "timeouts": self.timeouts,  # requests whose caller stopped waiting (timeout_s)
            "no_replies": self.no_replies,  # requests the backend answered with None (failed)
            "errors": self.errors,  # batches that raised
        }
