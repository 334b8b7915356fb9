"""The value map's scores (paper III.B): every ``caption_frames`` agent steps, every slot's last
frames are captioned together and scored cos_sim(T_image, T_target) on a model thread."""

from __future__ import annotations

from collections import deque
from concurrent.futures import ThreadPoolExecutor

import numpy as np

__all__ = ["CaptionScores"]


class _Slot:
    def __init__(self, category: str, frames: int):
        self.category = category
        self.frames: deque = deque(maxlen=frames)
        self.score = 0.0


class CaptionScores:
    """f32 [B] value scores of B slots. One caption and one embed call for all slots that are
    due; the call runs while the step goes on and its scores apply from the next step (a new
    episode scores 0 until then; an episode that ended meanwhile drops its score)."""

    def __init__(self, num_envs: int, caption_frames: int, models, scorer, caption_prompt: str):
        self.models, self.scorer, self.prompt = models, scorer, caption_prompt
        self.every = caption_frames
        self.slots: list[_Slot | None] = [None] * num_envs
        self._thread = ThreadPoolExecutor(1, thread_name_prefix="objnav-scores")
        self._job = None  # (future of the due slots' scores, [(slot index, _Slot)])

    def start(self, slot: int, category: str) -> None:
        self.slots[slot] = _Slot(category, self.every)

    def stop(self, slot: int) -> None:
        self.slots[slot] = None

    def update(self, tick: int, rgb: np.ndarray, semantic: np.ndarray) -> np.ndarray:
        """Add this step's frames (u8 [B, H, W, 3], i32 [B, H, W]); start the captions when
        ``tick`` (the agent's step count) is due; f32 [B] scores."""
        rgb, semantic = np.asarray(rgb), np.asarray(semantic)  # device images: one copy each
        if self._job is not None:
            job, owners = self._job
            self._job = None
            for (i, slot), value in zip(owners, job.result()):
                if self.slots[i] is slot:
                    slot.score = float(value)
        due = []
        for i, s in enumerate(self.slots):
            if s is not None:
                s.frames.append((rgb[i], semantic[i]))
                if tick % self.every == 0:
                    due.append(i)
        if due:
            from objnav_jax.models.base import FrameSet

            sets = [FrameSet(*(np.stack(part) for part in zip(*self.slots[i].frames))) for i in due]
            cats = [self.slots[i].category for i in due]

            def score():
                return self.scorer.similarity(self.models.caption(sets, self.prompt), cats)

            self._job = (self._thread.submit(score), [(i, self.slots[i]) for i in due])
        return np.array([s.score if s else 0.0 for s in self.slots], np.float32)
