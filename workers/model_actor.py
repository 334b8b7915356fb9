"""The model actor of the distributed run: one ``ModelServer`` (objnav_jax.models) in a Ray
actor that every environment worker's requests go through, so they share batches.

The actor is asynchronous: each call runs the server's blocking method on a thread pool of the
actor, so many callers wait at once while the server's own thread batches their requests.
``create_model_actor(cfg)`` starts it with ``vlm.num_gpus`` GPUs and ``ray.model_actor_cpus``
CPUs; ``RayModelClient(handle)`` is the ModelClient that workers pass to the agent.
"""

from __future__ import annotations

import asyncio
import functools
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import ray

__all__ = ["ModelActor", "RayModelClient", "create_model_actor"]


class ModelActor:
    """The ModelClient methods as async actor methods around ``build_models(cfg)``."""

    def __init__(self, cfg: Any, max_concurrency: int = 256):
        from objnav_jax.models import build_models

        self._server = build_models(cfg)
        self._pool = ThreadPoolExecutor(max_workers=max_concurrency, thread_name_prefix="model-actor")

    async def _run(self, method: str, *args: Any, **kwargs: Any) -> Any:
        call = functools.partial(getattr(self._server, method), *args, **kwargs)
        return await asyncio.get_running_loop().run_in_executor(self._pool, call)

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

    async def close(self) -> None:
        await self._run("close")


def create_model_actor(cfg: Any, **options: Any) -> ray.actor.ActorHandle:
    """Start the model actor for ``cfg`` (objnav_jax.config.Config); ``options`` go to
    ``.options()`` (e.g. ``name=``). The caller owns the handle (``ray.kill`` it when done)."""
    actor = ray.remote(ModelActor).options(
        num_gpus=cfg.vlm.num_gpus,
        num_cpus=cfg.ray.model_actor_cpus,
        max_concurrency=256,
        # a dead model actor (killed, out of memory) comes back; calls in flight are retried on it
        max_restarts=cfg.ray.max_worker_restarts,
        max_task_retries=-1,
        **options,
    )
    return actor.remote(cfg)


class RayModelClient:
    """A ModelClient whose calls go to a ``ModelActor`` handle (blocking ``ray.get``)."""

    def __init__(self, handle: ray.actor.ActorHandle):
        self._handle = handle

    def embed(self, texts: Sequence[str]) -> np.ndarray:
        return ray.get(self._handle.embed.remote(list(texts)))

    def caption(self, frame_sets: Sequence[Any], prompt: str) -> list[str]:
        return ray.get(self._handle.caption.remote(list(frame_sets), prompt))

    def describe_target(self, categories: Sequence[str], prompt: str) -> list[str]:
        return ray.get(self._handle.describe_target.remote(list(categories), prompt))

    def select_frontier(
        self,
        semantic_images: Sequence[np.ndarray],
        value_images: Sequence[np.ndarray],
        points: Sequence[Sequence[tuple[float, float]]],
        semantic_infos: Sequence[str],
        prompt: str,
        targets: Sequence[str] | None = None,
    ) -> list[str | None]:
        ref = self._handle.select_frontier.remote(
            list(semantic_images),
            list(value_images),
            [list(p) for p in points],
            list(semantic_infos),
            prompt,
            None if targets is None else list(targets),
        )
        return ray.get(ref)

    def detect(self, rgbs: Sequence[np.ndarray], depths: Sequence[np.ndarray] | None = None) -> list:
        return ray.get(self._handle.detect.remote(list(rgbs), None if depths is None else list(depths)))

    def stats(self) -> dict:
        return ray.get(self._handle.stats.remote())

    def close(self) -> None:
        ray.get(self._handle.close.remote())
