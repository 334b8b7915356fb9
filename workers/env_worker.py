"""The environment worker actor: a slice of ``ray.envs_per_worker`` environments on one process.

Each worker owns one :class:`~objnav_jax.eval.runner.BatchEvaluator` (its environments, their
batched map state and the jitted ops) and runs it on a background thread over an inbox of
episodes that the driver keeps topped up: a slot takes its next episode from the inbox when it
is free; finished records wait in an outbox until the driver's next :meth:`EnvWorker.exchange`.
Model calls go to the model actors (``vlm.replicas`` of them; workers/model_router.py sends
each to the least-loaded one).

Placement: a worker that reserved GPUs (``ray.gpus_per_worker``) renders on the first GPU Ray
assigned it: :func:`~objnav_jax_workers.placement.render_device` maps ``ray.get_gpu_ids()``
through ``CUDA_VISIBLE_DEVICES`` to the CUDA ordinal that becomes ``sim.gpu_device_id`` of its
environments (habitat; on a machine without an NVIDIA GPU habitat still falls back to -1), and
JAX, when it has a GPU backend, puts its arrays on that device (on a CPU, nothing changes).

After the driver's SIGTERM, :meth:`EnvWorker.stop` (a concurrency group of its own, so it does
not wait behind an exchange) closes the inbox: no slot takes an episode after it, and the
episodes still in the inbox go back to the driver unstarted. The running ones finish.

Retries are the driver's (its ledger counts every episode's tries): an episode whose try fails
inside the evaluator is handed back as ``failed`` (episode, message) in the next exchange, not
retried here. An exception that escapes the evaluator fails the worker's unfinished episodes: the next exchange reports it (with the records
finished before it), and the worker starts over with a fresh evaluator and an empty inbox. A dead process is restarted by Ray (``max_restarts``) and comes
back empty; the driver re-runs what it had given it.
"""

from __future__ import annotations

import collections
import dataclasses
import os
import queue
import threading
import time
import traceback
from typing import NamedTuple

import ray

from objnav_jax_workers.placement import render_device

from objnav_jax.errors import UserError
from objnav_jax.eval.records import error_text

__all__ = ["EnvWorker", "make_env_worker"]


class _FailedTry(NamedTuple):
    episode: object  # objnav_jax.sim.Episode
    message: str  # "Type: message"


class _Returned(NamedTuple):
    episode: object  # queued in the evaluator to run again, not started before the stop


class _Inbox:
    """Episodes handed to this worker and not started yet. ``take`` (a free slot) and ``stop``
    hold one lock, so an episode is either started before the stop or handed back by it."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._items: collections.deque = collections.deque()
        self.stopped = False

    def put(self, episodes: list) -> list:
        """Add ``episodes``; returns those refused (all of them once stopped)."""
        with self._lock:
            if self.stopped:
                return list(episodes)
            self._items.extend(episodes)
            return []

    def take(self, n: int) -> list:
        with self._lock:
            if self.stopped:
                return []
            return [self._items.popleft() for _ in range(min(n, len(self._items)))]

    def stop(self) -> list:
        """Start nothing more; returns the episodes that were waiting."""
        with self._lock:
            self.stopped = True
            waiting = list(self._items)
            self._items.clear()
            return waiting

    def clear(self) -> None:
        with self._lock:
            self._items.clear()

    def __bool__(self) -> bool:
        with self._lock:
            return bool(self._items) and not self.stopped


class EnvWorker:
    """Runs episodes on ``cfg.ray.envs_per_worker`` environments; see the module docstring."""

    def __init__(self, cfg, index: int, model_actor: str | list[str] | None = None):
        self._gpu_ids = [str(g) for g in ray.get_gpu_ids()]
        self._render_device = render_device(self._gpu_ids, os.environ.get("CUDA_VISIBLE_DEVICES"),
                                            cfg.sim.gpu_device_id)
        if self._gpu_ids:
            cfg = dataclasses.replace(cfg, sim=dataclasses.replace(cfg.sim, gpu_device_id=self._render_device))
        self._jax_device = _use_jax_device(self._render_device) if self._gpu_ids else None
        self._cfg = cfg
        self.index = index
        # the model actors' names (handles would pin the args); one name: a single actor
        self._model_actor = [model_actor] if isinstance(model_actor, str) else model_actor
        self._router = None
        self._retries_before = self._retries_reported = 0
        self._lock = threading.Lock()
        self._inbox = _Inbox()
        self._outbox: queue.SimpleQueue = queue.SimpleQueue()
        self._wake = threading.Event()
        self._error: str | None = None
        self._fatal = False  # a UserError (bad config, missing model): the run must stop
        self._steps_before = 0  # env-steps of the evaluators replaced after an error
        self._steps_reported = 0
        self._evaluator = self._build()
        threading.Thread(target=self._loop, name=f"env-worker-{index}", daemon=True).start()

    def _build(self):
        from objnav_jax.eval.runner import BatchEvaluator

        models = None
        if self._model_actor is not None:
            from objnav_jax_workers.model_router import RayModelClient

            if self._router is not None:
                self._retries_before += self._router.retries
            models = RayModelClient([ray.get_actor(name) for name in self._model_actor], home=self.index)
            self._router = models.router
        return BatchEvaluator(self._cfg, num_envs=self._cfg.ray.envs_per_worker, models=models,
                              on_failed_try=self._failed_try,
                              on_unstarted=lambda episode: self._outbox.put(_Returned(episode)))

    def _failed_try(self, episode, message: str) -> None:
        self._outbox.put(_FailedTry(episode, message))

    def _loop(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            with self._lock:
                if self._error is not None or not self._inbox:
                    continue
                evaluator = self._evaluator
            try:
                for record in evaluator.run(self._inbox, may_start=lambda: not self._inbox.stopped):
                    self._outbox.put(record)
            except Exception as err:  # noqa: BLE001 - reported to the driver, never swallowed
                traceback.print_exc()
                with self._lock:
                    self._error = error_text(err)
                    self._fatal = isinstance(err, UserError)
            finally:
                self._outbox.put(None)  # wakes a waiting exchange
            self._wake.set()

    def exchange(self, episodes: list, wait_s: float = 1.0) -> dict:
        """Add ``episodes`` to the inbox and return what finished, waiting up to ``wait_s`` for
        at least one record: ``{"records": [...], "failed": [(episode, message)], "returned":
        [episode], "env_steps": int, "error": str | None, "fatal": bool, "pid": int}`` (``failed``:
        tries that failed, for the driver to retry; ``returned``: episodes not started after
        :meth:`stop`; ``env_steps``: steps simulated since the last exchange, failed tries
        included; ``model_retries``: model calls sent again since the last exchange because a
        replica died under them; ``pid``: this process, so the driver sees a restart between exchanges). After
        an error the worker's unfinished episodes (including ``episodes``) are dropped and it
        starts over; ``fatal`` marks a UserError, which no retry can mend."""
        refused: list = []
        with self._lock:
            if self._error is None and episodes:
                refused = self._inbox.put(episodes)
                self._wake.set()
        items = self._drain(wait_s)
        with self._lock:
            error, fatal = self._error, self._fatal
            if error is not None:
                self._inbox.clear()
                items += self._drain(0.0)
                self._evaluator.close()
                self._steps_before += self._evaluator.env_steps
                self._evaluator = self._build()
                self._error, self._fatal = None, False
        records = [x for x in items if isinstance(x, dict)]
        failed = [(x.episode, x.message) for x in items if isinstance(x, _FailedTry)]
        refused += [x.episode for x in items if isinstance(x, _Returned)]
        with self._lock:
            total = self._steps_before + self._evaluator.env_steps
            steps, self._steps_reported = total - self._steps_reported, total
            retries = self._retries_before + (self._router.retries if self._router is not None else 0)
            model_retries, self._retries_reported = retries - self._retries_reported, retries
        return {"records": records, "failed": failed, "returned": refused, "env_steps": steps, "error": error,
                "fatal": fatal, "pid": os.getpid(), "model_retries": model_retries}

    @ray.method(concurrency_group="control")
    def stop(self) -> list:
        """Start no episode from now on (the driver's SIGTERM); returns the inbox's episodes,
        never started. Runs beside a waiting exchange."""
        return self._inbox.stop()

    def _drain(self, wait_s: float) -> list:
        """Finished records and failed tries; blocks up to ``wait_s`` for the first unless an
        error is pending."""
        items: list = []
        deadline = time.monotonic() + wait_s
        while True:
            timeout = deadline - time.monotonic()
            block = not items and self._error is None and timeout > 0
            try:
                item = self._outbox.get(timeout=timeout) if block else self._outbox.get_nowait()
            except queue.Empty:
                return items
            if item is not None:
                items.append(item)

    def info(self) -> dict:
        """Where this worker runs: ``{"index", "pid", "node_ip", "gpu_ids", "cuda_visible_devices",
        "render_device", "jax_device"}`` (a new pid after a restart; ``gpu_ids``: Ray's assignment, node ids;
        ``render_device``: the ``sim.gpu_device_id`` its environments use; ``jax_device``: the
        JAX GPU its arrays go to, None when JAX has no GPU or none was assigned)."""
        return {"index": self.index, "pid": os.getpid(), "node_ip": ray.util.get_node_ip_address(),
                "gpu_ids": self._gpu_ids, "cuda_visible_devices": os.environ.get("CUDA_VISIBLE_DEVICES"),
                "render_device": self._render_device, "jax_device": self._jax_device}


def _use_jax_device(ordinal: int) -> str | None:
    """Make GPU ``ordinal`` (as this process numbers them) JAX's default device; returns its
    name, or None when JAX has no GPU backend (CPU: JAX is left as it is)."""
    import jax

    try:
        gpus = jax.devices("gpu")
    except RuntimeError:
        return None
    if not 0 <= ordinal < len(gpus):
        return None
    jax.config.update("jax_default_device", gpus[ordinal])
    return str(gpus[ordinal])


def make_env_worker(cfg, index: int, model_actor: str | list[str] | None = None):
    """Start worker ``index`` as a Ray actor with the config's CPUs, GPUs (``ray.gpus_per_worker``)
    and restart budget; ``model_actor``: the names of the model actors (None: models in the worker)."""
    actor = ray.remote(concurrency_groups={"control": 1})(EnvWorker).options(  # stop() beside an exchange
        num_cpus=cfg.ray.cpus_per_worker,
        num_gpus=cfg.ray.gpus_per_worker,
        max_restarts=cfg.ray.max_worker_restarts,
        max_task_retries=0,
    )
    return actor.remote(cfg, index, model_actor)
