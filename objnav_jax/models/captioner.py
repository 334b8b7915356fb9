"""The offline captioner: T_image written from the ground-truth labels visible in the frames.

The categories of the largest pixel shares over all frames of a set (at most ``max_objects``,
each above ``min_share``) are listed in the fixed category order (objnav_jax.categories), so a
set of objects always gives the same sentence: most captions repeat, and their embeddings are
cache hits (listed by share, the same objects made several sentences, each a MiniLM call).
The room type is the one whose indicative objects
(``ROOM_OBJECTS``) cover the most pixels, e.g. "A robot observes a bedroom-like scene with a
bed, a nightstand and a wardrobe." The same frames always give the same sentence.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from objnav_jax.categories import ALL_CATEGORIES, CATEGORY_TO_ID
from objnav_jax.models.base import FrameSet

__all__ = ["ROOM_OBJECTS", "GroundTruthCaptioner", "describe_labels"]

# Room type -> the categories that suggest it (the first room wins a tie).
ROOM_OBJECTS: dict[str, tuple[str, ...]] = {
    "bedroom": ("bed", "nightstand", "wardrobe"),
    "bathroom": ("toilet", "bathtub", "sink"),
    "kitchen": ("refrigerator", "counter"),
    "living-room": ("sofa", "tv_monitor"),
    "office": ("desk", "bookshelf"),
    "dining-room": ("table",),
}


def _phrase(name: str) -> str:
    words = name.replace("_", " ")
    return ("an " if words[0] in "aeiou" else "a ") + words


def _join(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def describe_labels(semantic: np.ndarray, min_share: float = 0.002, max_objects: int = 5) -> str:
    """One sentence from category-id images int [..., H, W] (ids 1..26, 0 = nothing)."""
    ids = np.asarray(semantic).ravel()
    counts = np.bincount(np.clip(ids, 0, len(ALL_CATEGORIES)), minlength=len(ALL_CATEGORIES) + 1)[1:]
    share = counts / max(ids.size, 1)
    order = sorted(i for i in np.argsort(-share, kind="stable")[:max_objects] if share[i] >= min_share)
    if not order:
        return "A robot observes a part of a home with no recognisable objects."
    room_share = {
        room: sum(share[CATEGORY_TO_ID[c] - 1] for c in objs) for room, objs in ROOM_OBJECTS.items()
    }
    room = max(room_share, key=room_share.get)
    scene = f"a {room}-like scene" if room_share[room] >= min_share else "a scene"
    return f"A robot observes {scene} with {_join([_phrase(ALL_CATEGORIES[i]) for i in order])}."


class GroundTruthCaptioner:
    """``caption(frame_sets, prompt) -> list[str]`` from ``FrameSet.semantic`` (the prompt is
    not used: the sentence depends on the labels only)."""

    def __init__(self, min_share: float = 0.002, max_objects: int = 5):
        self.min_share = min_share
        self.max_objects = max_objects

    def caption(self, frame_sets: Sequence[FrameSet], prompt: str = "") -> list[str]:
        out = []
        for fs in frame_sets:
            if fs.semantic is None:
                raise ValueError("the ground-truth captioner needs FrameSet.semantic (category ids)")
            out.append(describe_labels(fs.semantic, self.min_share, self.max_objects))
        return out
