"""Least-loaded choice among N backends (model replicas, OpenAI-compatible servers).

``LeastLoaded(n)`` counts the calls in flight per backend; ``acquire(avoid)`` picks the backend
with the fewest (ties: ``home`` if given, then the one served least so far, then the lowest
index) and counts the call on it, ``release(i)`` ends it. Thread-safe; no Ray, no I/O.

``home``: the counts are one process's own, so callers in many processes that each make one
call at a time would all see the same empty counts and make the same choices, in step (every
worker on replica 0, then every worker on replica 1, ...). Giving each process a different home
(worker index mod n) spreads them; a call finds its home busy only when the process has
another call in flight there, and then takes the least loaded of the others.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable

__all__ = ["LeastLoaded"]


class LeastLoaded:
    """In-flight and total call counts of ``n`` backends, and the least-loaded choice."""

    def __init__(self, n: int, home: int | None = None):
        if n < 1:
            raise ValueError(f"need at least one backend, got {n}")
        self.home = None if home is None else home % n
        self._lock = threading.Lock()
        self.in_flight = [0] * n
        self.calls = [0] * n  # calls started on each backend (retries included)

    def acquire(self, avoid: Iterable[int] = ()) -> int:
        """The backend for the next call (counted in flight): the least loaded of those not in
        ``avoid`` (all of them when ``avoid`` names every backend)."""
        with self._lock:
            avoid = set(avoid)
            pool = [i for i in range(len(self.in_flight)) if i not in avoid] or list(range(len(self.in_flight)))
            i = min(pool, key=lambda k: (self.in_flight[k], k != self.home, self.calls[k], k))
            self.in_flight[i] += 1
            self.calls[i] += 1
            return i

    def release(self, i: int) -> None:
        with self._lock:
            self.in_flight[i] -= 1
