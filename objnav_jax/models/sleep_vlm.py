"""A VLM backend that only sleeps: ``vlm.backend=sleep``, for planning a run at scale.

``generate(batch)`` sleeps for :func:`batch_seconds` of the batch times ``vlm.sleep_time_scale``
and answers every request with text the parsers accept: a frontier request (its prompt lists
``(x, y)`` candidate points) gets ``Selected Point: (x, y)`` of its first candidate, any other
request a short caption or description. No model is loaded; the replies carry no judgement.

Cost model (LLaVA-1.5-7B fp16 on one A100/H100-class GPU; **estimates, not measurements**, from
docs/models.md: ~0.2 s of prefill for a ~1.4 k-token frontier request, 25-40 ms per greedy
decode step, a decode step costing about the same at batch 8 as at batch 1)::

    t(batch) = PREFILL_FIXED_S + PREFILL_S_PER_1K_TOKENS * sum(prompt tokens) / 1000
             + max_new_tokens * DECODE_S_PER_TOKEN * (1 + DECODE_GROWTH_PER_REQUEST * (batch - 1))

with prompt tokens = ``IMAGE_TOKENS`` per image + len(text) / 4. A frontier request (2 images,
~1.45 k tokens) at batch 1: 0.1 + 0.1 + 64 x 0.03 = 2.1 s; 8 of them: 0.1 + 0.8 + 64 x 0.0363
= 3.2 s (0.40 s per decision). A caption request (5 images, ~3 k tokens) adds ~0.2 s of prefill.
"""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Sequence
from typing import Any

from objnav_jax.models.base import VlmRequest

__all__ = ["SleepVlm", "batch_seconds"]

PREFILL_FIXED_S = 0.1  # per batch (vision tower launch, scheduling)
PREFILL_S_PER_1K_TOKENS = 0.07  # compute-bound: grows with the batch's prompt tokens
DECODE_S_PER_TOKEN = 0.030  # one greedy step at batch 1 (memory-bound)
DECODE_GROWTH_PER_REQUEST = 0.03  # a step at batch b costs (1 + 0.03 (b - 1)) x the batch-1 step
IMAGE_TOKENS = 576  # CLIP ViT-L/14 at 336 px: 24 x 24 patches per image

_POINT = re.compile(r"\((-?\d+), (-?\d+)\)")


def prompt_tokens(request: VlmRequest) -> float:
    """Estimated prompt tokens of one request: images x ``IMAGE_TOKENS`` + 4 characters a token."""
    return IMAGE_TOKENS * len(request.images) + len(request.text) / 4.0


def batch_seconds(requests: Sequence[VlmRequest], max_new_tokens: int) -> float:
    """Estimated seconds of one batched ``generate`` on the GPU (the module's cost model)."""
    if not requests:
        return 0.0
    prefill = PREFILL_FIXED_S + PREFILL_S_PER_1K_TOKENS * sum(map(prompt_tokens, requests)) / 1000.0
    step = DECODE_S_PER_TOKEN * (1.0 + DECODE_GROWTH_PER_REQUEST * (len(requests) - 1))
    return prefill + max_new_tokens * step


def _reply(request: VlmRequest) -> str:
    head, sep, tail = request.text.partition("points:")
    points = _POINT.findall(tail) if sep else []
    if points:
        x, y = points[0]
        return f"Selected Point: ({x}, {y}) Reason: the first candidate (sleep backend)"
    return "a room with a floor and a wall"


class SleepVlm:
    """``generate(requests) -> list[str]`` that sleeps as the cost model says (see the module)."""

    def __init__(self, max_new_tokens: int = 64, time_scale: float = 1.0):
        self.max_new_tokens = int(max_new_tokens)
        self.time_scale = float(time_scale)
        self.model_key = "sleep:llava-1.5-7b-cost-model"
        self._lock = threading.Lock()
        self.slept_s = 0.0  # real seconds slept, all batches
        self.batches = 0

    @classmethod
    def from_config(cls, vlm_cfg: Any) -> SleepVlm:
        return cls(vlm_cfg.max_new_tokens, vlm_cfg.sleep_time_scale)

    def generate(self, requests: Sequence[VlmRequest]) -> list[str]:
        seconds = batch_seconds(requests, self.max_new_tokens) * self.time_scale
        time.sleep(seconds)
        with self._lock:
            self.slept_s += seconds
            self.batches += 1
        return [_reply(r) for r in requests]
