"""Text similarity for the value map and the lm selector: cos_sim(embed(a), embed(b)).

Embeddings come from the ModelClient (unit rows, so the cosine is a dot product) and are cached
by text: the offline captioner repeats itself, so most calls are cache hits. Every call takes
the texts of all environments at once (one batched ``embed`` for the misses).
"""

from __future__ import annotations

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

    def target_description(self, category: str) -> str:
        """T_target of a category (asked once, then cached)."""
        if category not in self._target_text:
            self._target_text[category] = self.models.describe_target([category], self.describe_prompt)[0]
        return self._target_text[category]

    def embed(self, texts: Sequence[str]) -> np.ndarray:
        """f32 [n, D] unit rows; one ModelClient call for the texts not cached yet."""
        missing = list(dict.fromkeys(t for t in texts if t not in self._emb))
        if missing:
            if len(self._emb) + len(missing) > self.max_cache:
                self._emb.clear()
            for t, e in zip(missing, self.models.embed(missing)):
                self._emb[t] = np.asarray(e, np.float32)
        return np.stack([self._emb[t] for t in texts]) if texts else np.zeros((0, 1), np.float32)

    def similarity(self, texts: Sequence[str], categories: Sequence[str]) -> np.ndarray:
        """f32 [n]: cosine similarity of texts[i] and the target description of categories[i]."""
        if not texts:
            return np.zeros(0, np.float32)
        targets = [self.target_description(c) for c in categories]
        emb = self.embed(list(texts) + targets)
        n = len(texts)
        return np.sum(emb[:n] * emb[n:], axis=1).astype(np.float32)
