"""The environment worker actor: a slice of ``ray.envs_per_worker`` environments on one process.

Each worker owns one :class:`~objnav_jax.eval.runner.BatchEvaluator` (its environments, their
batched map state and the jitted ops) and runs it on a background thread over an inbox of
episodes that the driver keeps topped up: each ``run`` takes what the inbox holds when it
starts; finished records wait in an outbox until the driver's next
:meth:`EnvWorker.exchange`. Model calls go to the shared model actor.

The evaluator retries and records per-episode errors itself; an exception that escapes it
fails the worker's unfinished episodes: the next exchange reports it (with the records
finished before it), and the worker starts over with a fresh evaluator and an empty inbox. A dead process is restarted by Ray (``max_restarts``) and comes
back empty; the driver re-runs what it had given it.
"""

from __future__ import annotations

import os
import queue
import threading
import time
import traceback

import ray

from objnav_jax.errors import UserError
from objnav_jax.eval.records import error_text

__all__ = ["EnvWorker", "make_env_worker"]


class EnvWorker:
    """Runs episodes on ``cfg.ray.envs_per_worker`` environments; see the module docstring."""

    def __init__(self, cfg, index: int, model_actor: str | None = None):
        self._cfg = cfg
        self.index = index
        self._model_actor = model_actor  # the model actor's name (a handle would pin the args)
        self._lock = threading.Lock()
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._outbox: queue.SimpleQueue = queue.SimpleQueue()
        self._wake = threading.Event()
        self._error: str | None = None
        self._fatal = False  # a UserError (bad config, missing model): the run must stop
        self._evaluator = self._build()
        threading.Thread(target=self._loop, name=f"env-worker-{index}", daemon=True).start()

    def _build(self):
        from objnav_jax.eval.runner import BatchEvaluator

        models = None
        if self._model_actor is not None:
            from objnav_jax_workers.model_actor import RayModelClient

            models = RayModelClient(ray.get_actor(self._model_actor))
        return BatchEvaluator(self._cfg, num_envs=self._cfg.ray.envs_per_worker, models=models)

    def _feed(self):
        """Episodes from the inbox until it is empty (then the evaluator drains its slots)."""
        while True:
            try:
                yield self._inbox.get_nowait()
            except queue.Empty:
                return

    def _loop(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            with self._lock:
                if self._error is not None or self._inbox.empty():
                    continue
                evaluator = self._evaluator
            try:
                for record in evaluator.run(self._feed()):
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
        at least one record: ``{"records": [...], "error": str | None, "fatal": bool}``. After
        an error the worker's unfinished episodes (including ``episodes``) are dropped and it
        starts over; ``fatal`` marks a UserError, which no retry can mend."""
        with self._lock:
            if self._error is None and episodes:
                for ep in episodes:
                    self._inbox.put(ep)
                self._wake.set()
        records = self._drain(wait_s)
        with self._lock:
            error, fatal = self._error, self._fatal
            if error is not None:
                while not self._inbox.empty():
                    self._inbox.get_nowait()
                records += self._drain(0.0)
                self._evaluator.close()
                self._evaluator = self._build()
                self._error, self._fatal = None, False
        return {"records": records, "error": error, "fatal": fatal}

    def _drain(self, wait_s: float) -> list[dict]:
        """Finished records; blocks up to ``wait_s`` for the first unless an error is pending."""
        records: list[dict] = []
        deadline = time.monotonic() + wait_s
        while True:
            timeout = deadline - time.monotonic()
            block = not records and self._error is None and timeout > 0
            try:
                item = self._outbox.get(timeout=timeout) if block else self._outbox.get_nowait()
            except queue.Empty:
                return records
            if item is not None:
                records.append(item)

    def info(self) -> dict:
        """Where this worker runs: ``{"index", "pid", "node_ip"}`` (a new pid after a restart)."""
        return {"index": self.index, "pid": os.getpid(), "node_ip": ray.util.get_node_ip_address()}


def make_env_worker(cfg, index: int, model_actor: str | None = None):
    """Start worker ``index`` as a Ray actor with the config's CPUs and restart budget;
    ``model_actor`` is the name of the shared model actor (None: models in the worker)."""
    actor = ray.remote(EnvWorker).options(
        num_cpus=cfg.ray.cpus_per_worker,
        max_restarts=cfg.ray.max_worker_restarts,
        max_task_retries=0,
    )
    return actor.remote(cfg, index, model_actor)
