"""Text similarity for the value map and the lm selector: cos_sim(embed(a), embed(b)).

Embeddings come from the ModelClient (unit rows, so the cosine is a dot product) and are cached
by text: the offline captioner repeats itself, so most calls are cache hits. Every call takes
the texts of all environments at once (one batched ``embed`` for the misses).
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

import numpy as np

from objnav_jax.models.base import ModelClient

__all__ = ["TextScorer"]


class TextScorer:
    """``similarity(texts, categories) -> f32 [n]``: cos_sim(T_text_i, T_target(category_i))."""

    def __init__(self, models: ModelClient, describe_prompt: str, max_cache: int = 100_000):
        self.models = models
        self.describe_prompt = describe_prompt
        self.max_cache = max_cache
        self._emb: dict[str, np.ndarray] = {}
        self._target_text: dict[str, str] = {}
        self._lock = threading.Lock()  # the agent scores from its model thread and its main thread

    def target_description(self, category: str) -> str:
        """T_target of a category (asked once, then cached)."""
        with self._lock:
            known = self._target_text.get(category)
        if known is None:
            known = self.models.describe_target([category], self.describe_prompt)[0]
            with self._lock:
                self._target_text[category] = known
        return known

    def embed(self, texts: Sequence[str]) -> np.ndarray:
        """f32 [n, D] unit rows; one ModelClient call for the texts not cached yet (thread-safe)."""
        with self._lock:
            rows = {t: self._emb[t] for t in texts if t in self._emb}
        missing = list(dict.fromkeys(t for t in texts if t not in rows))
        if missing:
            new = {t: np.asarray(e, np.float32) for t, e in zip(missing, self.models.embed(missing))}
            rows.update(new)
            with self._lock:
                if len(self._emb) + len(new) > self.max_cache:
                    self._emb.clear()
                self._emb.update(new)
        return np.stack([rows[t] for t in texts]) if texts else np.zeros((0, 1), np.float32)

    def similarity(self, texts: Sequence[str], categories: Sequence[str]) -> np.ndarray:
        """f32 [n]: cosine similarity of texts[i] and the target description of categories[i]."""
        if not texts:
            return np.zeros(0, np.float32)
        targets = [self.target_description(c) for c in categories]
        emb = self.embed(list(texts) + targets)
        n = len(texts)
        return np.sum(emb[:n] * emb[n:], axis=1).astype(np.float32)
