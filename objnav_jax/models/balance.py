"""Least-loaded choice among N backends (model replicas, OpenAI-compatible servers).

``LeastLoaded(n)`` counts the calls in flight per backend; ``acquire(avoid)`` picks the backend
with the fewest (ties: the one served least so far, then the lowest index) and counts the call
on it, ``release(i)`` ends it. Thread-safe; no Ray, no I/O.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable

__all__ = ["LeastLoaded"]


class LeastLoaded:
    """In-flight and total call counts of ``n`` backends, and the least-loaded choice."""

    def __init__(self, n: int):
        if n < 1:
            raise ValueError(f"need at least one backend, got {n}")
        self._lock = threading.Lock()
        self.in_flight = [0] * n
        self.calls = [0] * n  # calls started on each backend (retries included)

    def acquire(self, avoid: Iterable[int] = ()) -> int:
        """The backend for the next call (counted in flight): the least loaded of those not in
        ``avoid`` (all of them when ``avoid`` names every backend)."""
        with self._lock:
            avoid = set(avoid)
            pool = [i for i in range(len(self.in_flight)) if i not in avoid] or list(range(len(self.in_flight)))
            i = min(pool, key=lambda k: (self.in_flight[k], self.calls[k], k))
            self.in_flight[i] += 1
            self.calls[i] += 1
            return i

    def release(self, i: int) -> None:
        with self._lock:
            self.in_flight[i] -= 1
