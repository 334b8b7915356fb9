"""The in-process batching model server: every environment's model requests go through it.

Each client call (lists in, lists out) enqueues one request per item. Worker threads serve
the queue of each call kind in batches: a batch starts when ``max_batch_size`` requests of a
kind are waiting or when the oldest has waited ``max_wait_ms``. Embeddings and detections have
a thread each (``SERVING_GROUPS``): they never wait behind a VLM batch of several seconds (was:
one thread for all kinds, so each caption's embedding, asked for right after it, queued behind
whatever VLM batch had started meanwhile). Callers on several threads (or
the Ray actor's concurrent calls) therefore share batches. Counters per kind go to
summary.json through ``stats()``.
"""

from __future__ import annotations

import collections
import functools
import threading
import time
from pathlib import Path
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from concurrent.futures import wait as wait_futures
from dataclasses import dataclass, field
from typing import Any, Self

import numpy as np

from objnav_jax.errors import UserError
from objnav_jax.models.base import FrameSet, Point, VlmRequest
from objnav_jax.models.prompts import (
    TargetDescriptionCache,
    display_name,
    fill,
    format_points,
    load_target_descriptions,
)
from objnav_jax.models.server_stats import KindStats

__all__ = ["KINDS", "ModelServer", "ModelTimeoutError", "build_models", "make_detector", "make_vlm"]

KINDS = ("embed", "caption", "describe_target", "select_frontier", "detect")
# kinds served by one thread each group: the embedder and the detector beside the VLM (a kind
# not named here, e.g. one added later, joins the last group)
SERVING_GROUPS = (("embed",), ("caption", "describe_target", "select_frontier"), ("detect",))
BatchFn = Callable[[list[Any]], Sequence[Any]]


class ModelTimeoutError(TimeoutError):
    """An embedding call got no answer within ``vlm.timeout_s``."""


@dataclass
class _Request:
    payload: Any
    enqueued: float = field(default_factory=time.monotonic)
    future: Future = field(default_factory=Future)


class ModelServer:
    """A ModelClient served by one worker thread that batches requests per kind.

    Args:
      embedder: factory of an object with ``embed(texts) -> f32 [n, D]``, called on first use.
      captioner: object with ``caption(frame_sets, prompt)`` used when ``vlm`` is None.
      vlm: object with ``generate(list[VlmRequest]) -> list[str | None]`` and ``model_key``, or None.
      offline_targets: category -> T_target, used without a VLM (and where generation failed).
      cache_dir: where VLM-generated target descriptions are cached (None: in memory only).
      detector: object with ``detect(list[(rgb, depth)]) -> list[i32 [H, W]]`` and ``counts``
        (objnav_jax.models.detectors), or None (``detect`` then raises a UserError).
      max_batch_size / max_wait_ms: VLM and caption batching; ``embed_batch_size`` for embeddings,
        ``detect_batch_size`` and ``detect_wait_ms`` (None: max_wait_ms) for detection.
      timeout_s: how long a call waits for its replies.
      embed_cache_size: embeddings kept by text (least recently used dropped): every client of
        the server (agents, Ray workers through the model actor) shares them, and a call whose
        texts are all cached returns without queueing.
    """

    def __init__(
        self,
        *,
        embedder: Callable[[], Any],
        captioner: Any,
        vlm: Any | None,
        offline_targets: dict[str, str],
        cache_dir: str | Path | None,
        max_batch_size: int = 8,
        max_wait_ms: float = 20.0,
        embed_batch_size: int = 64,
        timeout_s: float = 120.0,
        embed_cache_size: int = 20_000,
        detector: Any | None = None,
        detect_batch_size: int = 8,
        detect_wait_ms: float | None = None,
    ):
        self._embedder_factory = embedder
        self._captioner = captioner
        self._vlm = vlm
        self._detector = detector
        self._offline_targets = offline_targets
        self._target_cache = (
            TargetDescriptionCache(cache_dir, vlm.model_key, offline_targets) if vlm is not None else None
        )
        self._waits_s = {k: max_wait_ms / 1000.0 for k in KINDS}
        if detect_wait_ms is not None:
            self._waits_s["detect"] = detect_wait_ms / 1000.0
        self._timeout_s = timeout_s
        self._embed_cache: collections.OrderedDict[str, np.ndarray] = collections.OrderedDict()
        self._embed_cache_size = int(embed_cache_size)
        self._caps = {k: max_batch_size for k in KINDS} | {"embed": embed_batch_size, "detect": detect_batch_size}
        self._batch_fns: dict[str, BatchFn] = {
            "embed": lambda texts: list(self._embedder.embed(texts)),
            "caption": self._caption_batch,
            "describe_target": self._vlm_batch,
            "select_frontier": self._vlm_batch,
            "detect": lambda frames: self._detector.detect(frames),
        }
        self._pending: dict[str, collections.deque[_Request]] = {k: collections.deque() for k in KINDS}
        self._stats = {k: KindStats() for k in KINDS}
        self._cond = threading.Condition()
        self._closed = False
        named = {k for group in SERVING_GROUPS for k in group}
        groups = [list(g) for g in SERVING_GROUPS]
        groups[-1] += [k for k in self._pending if k not in named]
        self._threads = [
            threading.Thread(target=self._serve, args=(tuple(g),), name=f"objnav-model-server-{g[0]}", daemon=True)
            for g in groups
        ]
        for thread in self._threads:
            thread.start()

    # ------------------------------------------------------------------ ModelClient

    def embed(self, texts: Sequence[str]) -> np.ndarray:
        texts = list(texts)
        with self._cond:
            known = {t: self._embed_cache[t] for t in texts if t in self._embed_cache}
            for t in known:
                self._embed_cache.move_to_end(t)
        missing = list(dict.fromkeys(t for t in texts if t not in known))
        if missing:
            rows = self._call("embed", missing, on_timeout=None)
            if any(row is None for row in rows):
                raise ModelTimeoutError(f"embedding got no answer within {self._timeout_s} s")
            with self._cond:
                for t, row in zip(missing, rows):
                    known[t] = self._embed_cache[t] = np.asarray(row, np.float32)
                while len(self._embed_cache) > self._embed_cache_size:
                    self._embed_cache.popitem(last=False)
        out = [known[t] for t in texts]
        return np.stack(out).astype(np.float32) if out else np.zeros((0, self._embedder.dim), np.float32)

    def caption(self, frame_sets: Sequence[FrameSet], prompt: str) -> list[str]:
        text = fill(prompt)  # a template error is a UserError before anything is queued
        out = self._call("caption", [(fs, text) for fs in frame_sets], on_timeout="")
        return [c if c is not None else "" for c in out]  # a failed request (openai) gives ""

    def describe_target(self, categories: Sequence[str], prompt: str) -> list[str]:
        with self._cond:
            self._stats["describe_target"].calls += 1
        missing = [c for c in categories if c not in self._offline_targets]
        if missing:
            raise UserError(f"no target description for unknown categories {missing}")
        if self._target_cache is None:
            return [self._offline_targets[c] for c in categories]

        def generate(cats: list[str]) -> list[str | None]:
            requests = [VlmRequest(fill(prompt, target=display_name(c))) for c in cats]
            return self._call("describe_target", requests, on_timeout=None, count=False)

        return self._target_cache.get(list(categories), prompt, generate)

    def select_frontier(
        self,
        semantic_images: Sequence[np.ndarray],
        value_images: Sequence[np.ndarray],
        points: Sequence[Sequence[Point]],
        semantic_infos: Sequence[str],
        prompt: str,
        targets: Sequence[str] | None = None,
    ) -> list[str | None]:
        n = len(semantic_images)
        targets = list(targets) if targets is not None else ["object"] * n
        if not (len(value_images) == len(points) == len(semantic_infos) == len(targets) == n):
            raise ValueError("select_frontier: all argument lists must have the same length")
        if self._vlm is None:
            raise UserError("agent.selector=vlm needs a VLM: set vlm.backend=transformers, openai or sleep")
        requests = [
            VlmRequest(
                fill(prompt, points=format_points(p), semantic_info=info, target=display_name(t)),
                (np.asarray(sem), np.asarray(val)),
            )
            for sem, val, p, info, t in zip(semantic_images, value_images, points, semantic_infos, targets)
        ]
        return self._call("select_frontier", requests, on_timeout=None)

    def detect(self, rgbs: Sequence[np.ndarray], depths: Sequence[np.ndarray] | None = None) -> list[np.ndarray | None]:
        if self._detector is None:
            raise UserError("no detector is served: set detection.mode=model, detection.backend and detection.model")
        depths = list(depths) if depths is not None else [None] * len(rgbs)
        if len(depths) != len(rgbs):
            raise ValueError("detect: rgbs and depths must have the same length")
        return self._call("detect", list(zip(rgbs, depths)), on_timeout=None)

    def queue_length(self) -> int:
        """Requests waiting now (cheap: no percentiles; what a progress line polls)."""
        with self._cond:
            return sum(len(q) for q in self._pending.values())

    def stats(self) -> dict:
        """``{"queue": requests waiting now, kind: counters}`` for each kind of ``KINDS``
        (percentiles over the last 10,000 waits per kind: not for polling in a loop); the
        ``detect`` counters add the backend's (frames, detections kept, unknown labels)."""
        with self._cond:
            waiting = sum(len(q) for q in self._pending.values())
            out = {"queue": waiting} | {k: s.as_dict() for k, s in self._stats.items()}
            if self._detector is not None:
                out["detect"] |= {k: int(v) for k, v in dict(self._detector.counts).items()}
            return out

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        for thread in self._threads:
            thread.join()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ batches

    @functools.cached_property
    def _embedder(self) -> Any:
        return self._embedder_factory()

    def _caption_batch(self, items: list[tuple[FrameSet, str]]) -> list[str | None]:
        if self._vlm is None:
            return [self._captioner.caption([fs], text)[0] for fs, text in items]
        return self._vlm.generate([VlmRequest(text, tuple(fs.rgb)) for fs, text in items])

    def _vlm_batch(self, requests: list[VlmRequest]) -> list[str | None]:
        return self._vlm.generate(requests)

    # ------------------------------------------------------------------ queue

    def _call(self, kind: str, payloads: list[Any], on_timeout: Any, count: bool = True) -> list[Any]:
        """Enqueue one request per payload and wait (at most ``timeout_s``) for all results."""
        requests = [_Request(p) for p in payloads]
        with self._cond:
            if self._closed:
                raise RuntimeError("the model server is closed")
            self._stats[kind].calls += int(count)
            self._stats[kind].requests += len(requests)
            self._pending[kind].extend(requests)
            self._cond.notify_all()  # one thread per serving group waits on it
        done, _ = wait_futures([r.future for r in requests], timeout=self._timeout_s)
        out = []
        for r in requests:
            if r.future in done:
                out.append(r.future.result())  # re-raises a backend error
            else:
                r.future.cancel()
                with self._cond:
                    self._stats[kind].timeouts += 1
                out.append(on_timeout)
        return out

    def _next_batch(self, kinds: tuple[str, ...]) -> tuple[str, list[_Request]] | None:
        """Block until one of ``kinds`` has a batch ready; None once closed and drained."""
        with self._cond:
            while True:
                now = time.monotonic()
                ready = [
                    k
                    for k, q in self._pending.items()
                    if k in kinds
                    and q
                    and (self._closed or len(q) >= self._caps[k] or now - q[0].enqueued >= self._waits_s[k])
                ]
                if ready:
                    kind = min(ready, key=lambda k: self._pending[k][0].enqueued)
                    q = self._pending[kind]
                    return kind, [q.popleft() for _ in range(min(len(q), self._caps[kind]))]
                if self._closed:
                    return None
                deadlines = [q[0].enqueued + self._waits_s[k] for k, q in self._pending.items() if q and k in kinds]
                self._cond.wait(timeout=max(min(deadlines) - now, 0.0) if deadlines else None)

    def _serve(self, kinds: tuple[str, ...]) -> None:
        while (item := self._next_batch(kinds)) is not None:
            kind, batch = item
            batch = [r for r in batch if r.future.set_running_or_notify_cancel()]
            if not batch:
                continue
            start = time.monotonic()
            try:
                if kind == "embed":
                    self._embedder  # noqa: B018 - load on first use, outside the timed region
                    start = time.monotonic()
                results = list(self._batch_fns[kind]([r.payload for r in batch]))
                if len(results) != len(batch):
                    raise RuntimeError(f"{kind}: backend returned {len(results)} results for {len(batch)}")
                error = None
            except Exception as err:  # noqa: BLE001 - handed to the callers, who re-raise it
                error = err
            elapsed = time.monotonic() - start
            with self._cond:
                st = self._stats[kind]
                st.batches += 1
                st.batch_sizes[len(batch)] += 1
                st.model_time_s += elapsed
                st.errors += error is not None
                st.no_replies += 0 if error is not None else sum(r is None for r in results)
                for r in batch:
                    wait_ms = (start - r.enqueued) * 1000.0
                    st.waits_ms.append(wait_ms)
                    st.wait_sum_ms += wait_ms
                    st.wait_max_ms = max(st.wait_max_ms, wait_ms)
            for i, r in enumerate(batch):
                if error is not None:
                    r.future.set_exception(error)
                else:
                    r.future.set_result(results[i])


def make_vlm(vlm_cfg: Any) -> Any | None:
    """The VLM backend named by ``VlmConfig.backend`` (None for ``none``)."""
    if vlm_cfg.backend == "transformers":
        from objnav_jax.models.transformers_vlm import TransformersVlm

        return TransformersVlm.from_config(vlm_cfg)
    if vlm_cfg.backend == "openai":
        from objnav_jax.models.openai_vlm import OpenAiVlm

        return OpenAiVlm.from_config(vlm_cfg)
    if vlm_cfg.backend == "sleep":
        from objnav_jax.models.sleep_vlm import SleepVlm

        return SleepVlm.from_config(vlm_cfg)
    return None


def make_detector(det_cfg: Any) -> Any | None:
    """The detector backend of ``DetectionConfig`` (None unless ``mode=model``), loaded now."""
    if det_cfg.mode != "model":
        return None
    from objnav_jax.models.detectors import make_detector as make

    return make(det_cfg)


def build_models(cfg: Any, vlm: Any | None = None) -> ModelServer:
    """The ModelClient for a run of ``cfg`` (objnav_jax.config.Config): the embedder of
    ``cfg.embedder`` (loaded on first use), the VLM of ``cfg.vlm`` (or ``vlm`` if given, e.g.
    an already loaded backend), else the ground-truth captioner and the offline target file,
    and the detector of ``cfg.detection`` when its mode is ``model`` (loaded now)."""
    from objnav_jax.models.captioner import GroundTruthCaptioner
    from objnav_jax.models.embedder import SentenceEmbedder
    from objnav_jax.user_cache import cache_dir

    e = cfg.embedder
    return ModelServer(
        embedder=lambda: SentenceEmbedder(e.model, e.device, e.max_batch_size),
        captioner=GroundTruthCaptioner(),
        vlm=vlm if vlm is not None else make_vlm(cfg.vlm),
        offline_targets=load_target_descriptions(cfg.vlm.target_descriptions_file),
        cache_dir=cache_dir(cfg.vlm.cache_dir, "vlm"),
        max_batch_size=cfg.vlm.max_batch_size,
        max_wait_ms=cfg.vlm.max_wait_ms,
        embed_batch_size=e.max_batch_size,
        timeout_s=cfg.vlm.timeout_s,
        detector=make_detector(cfg.detection),
        detect_batch_size=cfg.detection.max_batch_size,
        detect_wait_ms=cfg.detection.max_wait_ms,
    )
