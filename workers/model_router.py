"""Model calls spread over replicas: each call goes to the least-loaded ``ModelActor``.

:class:`ModelRouter` routes any method name: ``router.call("embed", texts)`` runs
``ModelActor.call("embed", texts)`` (``ModelServer.embed``) on the replica with the fewest calls
in flight from this process (:class:`~objnav_jax.models.balance.LeastLoaded`; on a tie the
worker's own "home" replica, worker index mod replicas, so that workers that each make one call
at a time spread over the replicas instead of choosing alike). A call whose
replica dies (``RayActorError``: killed, out of memory, its node gone) is sent again to another
replica (the dead one only when it is the only one; Ray restarts it, ``max_restarts``), and
for ``DOWN_S`` no call of this process goes to the failed replica unless every one failed:
a replica dead for good (restarts spent) answers at once with an error, so it would otherwise
look like the least-loaded one to every call. A model
call changes no episode state and its reply is deterministic (greedy decoding, cached
embeddings), so a call that failed and ran again still gives the caller exactly one reply:
the environment worker's episodes neither stop nor run twice.

:class:`RayModelClient` is the ModelClient of an environment worker: the four methods of
``objnav_jax.models.base.ModelClient`` by name, and any other method (``detect``, ...) through
``__getattr__``, all through one router. :func:`merge_model_stats` adds up the replicas'
``ModelServer.stats()`` for summary.json.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import ray
from ray.exceptions import RayActorError

from objnav_jax.models.balance import LeastLoaded

__all__ = ["DOWN_S", "ModelRouter", "RayModelClient", "merge_model_stats"]

DOWN_S = 10.0  # seconds a replica that failed under a call is passed over


class ModelRouter:
    """Calls by method name on the least-loaded of ``handles`` (ModelActor handles), with retries
    on another replica when one dies. ``max_tries``: sends of one call before its last error is
    raised (default: every replica twice, plus 2); ``home``: the replica preferred on a tie
    (the worker's index: see :class:`~objnav_jax.models.balance.LeastLoaded`)."""

    def __init__(self, handles: Sequence[Any], max_tries: int | None = None, home: int | None = None):
        self.handles = list(handles)
        self._balance = LeastLoaded(len(self.handles), home=home)
        self.max_tries = max_tries if max_tries is not None else 2 * len(self.handles) + 2
        self._lock = threading.Lock()
        self._down_until = [0.0] * len(self.handles)  # time.monotonic() until which a replica is passed over
        self.retries = 0  # sends after a replica died under a call

    def call(self, method: str, *args: Any, **kwargs: Any) -> Any:
        """``method(*args, **kwargs)`` of the model server on one replica; blocks for the reply."""
        failed: list[int] = []
        for attempt in range(self.max_tries):
            now = time.monotonic()
            with self._lock:
                down = [j for j, t in enumerate(self._down_until) if t > now]
            i = self._balance.acquire(avoid=[*failed, *down])
            try:
                return ray.get(self.handles[i].call.remote(method, *args, **kwargs))
            except RayActorError:
                if attempt + 1 == self.max_tries:
                    raise
                failed.append(i)
                with self._lock:
                    self.retries += 1
                    self._down_until[i] = time.monotonic() + DOWN_S
            finally:
                self._balance.release(i)
        raise AssertionError("unreachable")

    def sent(self) -> list[int]:
        """Calls sent to each replica from this process (retries included)."""
        return list(self._balance.calls)


class RayModelClient:
    """A ModelClient whose calls go through a :class:`ModelRouter` over ModelActor handles (one
    handle or a list). Methods not written out below are routed by name."""

    def __init__(self, handles: Any, home: int | None = None):
        self.router = ModelRouter(handles if isinstance(handles, (list, tuple)) else [handles], home=home)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_") or name == "router":
            raise AttributeError(name)
        router = self.__dict__["router"]
        return lambda *args, **kwargs: router.call(name, *args, **kwargs)

    def embed(self, texts: Sequence[str]) -> np.ndarray:
        return self.router.call("embed", list(texts))

    def caption(self, frame_sets: Sequence[Any], prompt: str) -> list[str]:
        return self.router.call("caption", list(frame_sets), prompt)

    def describe_target(self, categories: Sequence[str], prompt: str) -> list[str]:
        return self.router.call("describe_target", list(categories), prompt)

    def select_frontier(
        self,
        semantic_images: Sequence[np.ndarray],
        value_images: Sequence[np.ndarray],
        points: Sequence[Sequence[tuple[float, float]]],
        semantic_infos: Sequence[str],
        prompt: str,
        targets: Sequence[str] | None = None,
    ) -> list[str | None]:
        return self.router.call(
            "select_frontier",
            list(semantic_images),
            list(value_images),
            [list(p) for p in points],
            list(semantic_infos),
            prompt,
            None if targets is None else list(targets),
        )

    def detect(self, rgbs: Sequence[np.ndarray], depths: Sequence[np.ndarray] | None = None) -> list:
        return self.router.call("detect", list(rgbs), None if depths is None else list(depths))

    def stats(self) -> dict:
        """The replicas' ``ModelServer.stats()`` added up (:func:`merge_model_stats`)."""
        return merge_model_stats(ray.get([h.stats.remote() for h in self.router.handles]))

    def close(self) -> None:
        ray.get([h.close.remote() for h in self.router.handles])


_SUMMED = ("calls", "requests", "batches", "model_time_s", "timeouts", "no_replies", "errors")


def merge_model_stats(parts: Sequence[dict]) -> dict:
    """``ModelServer.stats()`` of several replicas as one: counts and model time summed, batch
    sizes and the mean queue wait over all requests; ``p50`` / ``p95`` / ``max`` of the queue
    wait are the largest replica's (an upper bound, not a pooled percentile)."""
    parts = [p for p in parts if p]
    if len(parts) <= 1:
        return dict(parts[0]) if parts else {}
    out: dict = {"queue": sum(int(p.get("queue", 0)) for p in parts)}
    kinds = [k for k in parts[0] if isinstance(parts[0][k], dict)]
    for kind in kinds:
        rows = [p[kind] for p in parts if isinstance(p.get(kind), dict)]
        merged: dict = {key: sum(r.get(key, 0) for r in rows) for key in _SUMMED}
        for key, value in rows[0].items():  # a kind's own counters (detect: frames, detections, ...)
            if key not in merged and isinstance(value, int) and not isinstance(value, bool):
                merged[key] = sum(int(r.get(key, 0)) for r in rows)
        hist: dict[str, int] = {}
        for r in rows:
            for size, n in r.get("batch_size_hist", {}).items():
                hist[size] = hist.get(size, 0) + n
        served = sum(int(s) * n for s, n in hist.items())
        merged["mean_batch_size"] = served / merged["batches"] if merged["batches"] else 0.0
        merged["batch_size_hist"] = dict(sorted(hist.items(), key=lambda kv: int(kv[0])))
        waits = [r.get("queue_wait_ms", {}) for r in rows]
        sizes = [sum(int(s) * n for s, n in r.get("batch_size_hist", {}).items()) for r in rows]
        merged["queue_wait_ms"] = {
            "mean": sum(w.get("mean", 0.0) * n for w, n in zip(waits, sizes)) / served if served else 0.0,
            **{q: max(w.get(q, 0.0) for w in waits) for q in ("p50", "p95", "max")},
        }
        out[kind] = merged
    return out
