"""The model actors of the distributed run: ``vlm.replicas`` Ray actors, each one
``ModelServer`` (objnav_jax.models) that batches the requests reaching it.

An actor is asynchronous: each call runs the server's blocking method on a thread pool of the
actor, so many callers wait at once while the server's own thread batches their requests.
``ModelActor.call(method, *args)`` runs any ModelServer method by name (the router's way in;
the named methods stay for direct use). ``create_model_actors(cfg, name)`` starts the replicas,
each with ``vlm.num_gpus`` GPUs and ``ray.model_actor_cpus`` CPUs; environment workers reach
them through ``RayModelClient`` (workers/model_router.py), which sends each call to the
least-loaded replica and retries a call whose replica died on another one.

Test hook: with ``OBJNAV_TEST_MODEL_HOLD=DIR`` the first model call of the run (over all
replicas: whoever creates ``DIR/held`` first) writes its process id to that file and never
returns, so a test kills that replica while a call is known to be in flight on it.
"""

from __future__ import annotations

import asyncio
import functools
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import ray

from objnav_jax_workers.model_router import RayModelClient

__all__ = ["HOLD_ENV", "ModelActor", "RayModelClient", "create_model_actor", "create_model_actors", "replica_names"]

HOLD_ENV = "OBJNAV_TEST_MODEL_HOLD"
_CONTROL = frozenset({"stats", "info", "queue", "close", "queue_length"})


def _hold_if_asked() -> None:
    folder = os.environ.get(HOLD_ENV)
    if not folder:
        return
    try:
        fd = os.open(Path(folder, "held"), os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    threading.Event().wait()  # until the test kills this process


class ModelActor:
    """The ModelClient methods as async actor methods around ``build_models(cfg)``."""

    def __init__(self, cfg: Any, max_concurrency: int = 256):
        from objnav_jax.models import build_models

        self._server = build_models(cfg)
        self._pool = ThreadPoolExecutor(max_workers=max_concurrency, thread_name_prefix="model-actor")
        self._calls = 0  # model calls answered (stats / info / close not counted)
        self._calls_lock = threading.Lock()

    def _blocking(self, method: str, *args: Any, **kwargs: Any) -> Any:
        if method not in _CONTROL:
            _hold_if_asked()
        out = getattr(self._server, method)(*args, **kwargs)
        if method not in _CONTROL:
            with self._calls_lock:
                self._calls += 1
        return out

    async def _run(self, method: str, *args: Any, **kwargs: Any) -> Any:
        call = functools.partial(self._blocking, method, *args, **kwargs)
        return await asyncio.get_running_loop().run_in_executor(self._pool, call)

    async def call(self, method: str, *args: Any, **kwargs: Any) -> Any:
        """``ModelServer.<method>(*args, **kwargs)``, any public method (the router's entry)."""
        if method.startswith("_"):
            raise AttributeError(f"ModelActor.call: {method!r} is not a model method")
        return await self._run(method, *args, **kwargs)

    async def embed(self, texts: list[str]) -> np.ndarray:
        return await self._run("embed", texts)

    async def caption(self, frame_sets: list, prompt: str) -> list[str]:
        return await self._run("caption", frame_sets, prompt)

    async def describe_target(self, categories: list[str], prompt: str) -> list[str]:
        return await self._run("describe_target", categories, prompt)

    async def select_frontier(self, *args: Any, **kwargs: Any) -> list[str | None]:
        return await self._run("select_frontier", *args, **kwargs)

    async def detect(self, rgbs: list, depths: list | None) -> list:
        return await self._run("detect", rgbs, depths)

    async def stats(self) -> dict:
        return self._server.stats()

    async def queue(self) -> int:
        """Requests waiting in this replica now (cheap; the driver's progress line)."""
        return self._server.queue_length()

    async def info(self) -> dict:
        """``{"pid", "gpu_ids", "node_ip", "calls"}``: where this replica runs, what it served
        (``calls``: model calls answered by this process, i.e. since its last restart)."""
        return {"pid": os.getpid(), "gpu_ids": [str(g) for g in ray.get_gpu_ids()],
                "node_ip": ray.util.get_node_ip_address(), "calls": self._calls}

    async def close(self) -> None:
        await self._run("close")


def replica_names(name: str, replicas: int) -> list[str]:
    """The actor names of the replicas of the model actor ``name``."""
    return [f"{name}-{k}" for k in range(replicas)]


def create_model_actors(cfg: Any, name: str, **options: Any) -> list[ray.actor.ActorHandle]:
    """Start the ``cfg.vlm.replicas`` model actors (named :func:`replica_names`); ``options``
    go to ``.options()``. The caller owns the handles (``ray.kill`` them when done).

    ``max_task_retries=0``: a call in flight on a replica that dies fails to its caller, whose
    router sends it to another replica; Ray restarts the dead one (``max_restarts``)."""
    actor = ray.remote(ModelActor)
    return [
        actor.options(
            num_gpus=cfg.vlm.num_gpus,
            num_cpus=cfg.ray.model_actor_cpus,
            max_concurrency=256,
            max_restarts=cfg.ray.max_worker_restarts,
            max_task_retries=0,
            name=replica,
            **options,
        ).remote(cfg)
        for replica in replica_names(name, cfg.vlm.replicas)
    ]


def create_model_actor(cfg: Any, **options: Any) -> ray.actor.ActorHandle:
    """One model actor for ``cfg`` (``options`` to ``.options()``, e.g. ``name=``), whatever
    ``vlm.replicas`` says; a call in flight when it dies is retried by Ray on the restarted actor."""
    return ray.remote(ModelActor).options(
        num_gpus=cfg.vlm.num_gpus,
        num_cpus=cfg.ray.model_actor_cpus,
        max_concurrency=256,
        max_restarts=cfg.ray.max_worker_restarts,
        max_task_retries=-1,
        **options,
    ).remote(cfg)
