"""The model interface shared by the in-process server, the Ray actor client and the agent.

Every call takes lists and returns lists of the same length (one item per environment), so a
caller batches across environments by construction and the server batches across callers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["FrameSet", "ModelClient", "Point", "VlmRequest"]

Point = tuple[float, float]  # (x, y) pixel coordinates in an image: x = column, y = row


@dataclass(frozen=True)
class FrameSet:
    """The last frames of one environment, oldest first (paper III.B: five).

    ``rgb`` uint8 [F, H, W, 3]; ``semantic`` int32 [F, H, W] category ids
    (objnav_jax.categories, 0 = no object) or None when only RGB is known.
    """

    rgb: np.ndarray
    semantic: np.ndarray | None = None


@dataclass(frozen=True)
class VlmRequest:
    """One VLM generation: images (uint8 [H, W, 3] each, in prompt order) and the user text."""

    text: str
    images: tuple[np.ndarray, ...] = field(default=())


@runtime_checkable
class ModelClient(Protocol):
    """Batched model calls; ``n`` inputs give ``n`` outputs in the same order."""

    def embed(self, texts: Sequence[str]) -> np.ndarray:
        """Sentence embeddings, float32 [n, D], unit L2 norm (cosine similarity = dot product)."""
        ...

    def caption(self, frame_sets: Sequence[FrameSet], prompt: str) -> list[str]:
        """T_image: one description per frame set ("" where the model gave no reply in time)."""
        ...

    def describe_target(self, categories: Sequence[str], prompt: str) -> list[str]:
        """T_target: one description of the environment around each category (cached)."""
        ...

    def select_frontier(
        self,
        semantic_images: Sequence[np.ndarray],
        value_images: Sequence[np.ndarray],
        points: Sequence[Sequence[Point]],
        semantic_infos: Sequence[str],
        prompt: str,
        targets: Sequence[str] | None = None,
    ) -> list[str | None]:
        """Raw VLM replies choosing a frontier; None where no reply came (timeout, failed request).

        ``semantic_images``/``value_images`` uint8 [H, W, 3]; ``points[i]`` the candidate frontier
        points of image ``i`` as (x, y) pixels; ``prompt`` a template with ``{points}``,
        ``{semantic_info}`` and ``{target}`` placeholders. Parse with ``parse_selected_point``.
        """
        ...

    def detect(self, rgbs: Sequence[np.ndarray], depths: Sequence[np.ndarray] | None = None) -> list[np.ndarray | None]:
        """Category ids i32 [H, W] (objnav_jax.categories, 0 = none) for each rgb uint8 [H, W, 3]
        (``depths``: f32 [H, W] metres, same order; the open-vocabulary backend needs them);
        None where no reply came in time (``detection.mode=model``)."""
        ...

    def stats(self) -> dict:
        """``queue`` (requests waiting now) and, per call kind, calls, requests, batch sizes,
        queue wait, model time, timeouts and errors (JSON-ready, for summary.json)."""
        ...

    def close(self) -> None:
        """Stop serving; later calls raise RuntimeError."""
        ...
