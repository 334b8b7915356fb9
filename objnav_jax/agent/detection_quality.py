"""Detection quality against the simulator's ground truth, per episode, in every detection mode.

The observation already carries the ground truth (``semantic`` and ``instance`` i32 [B, H, W]);
the labels are what the agent's map fuses (``gt``: the ground truth itself, ``noisy``,
``detector``). Per step, :func:`frame_stats` (one jitted call over the batch, a pass over the
pixels per goal instance in view, at most K, on the arrays already on the device) finds each
slot's goal-category instances in the frame and how many of their pixels carry the goal label;
only K ints per slot come to the host, where a :class:`DetectionTally` per episode gathers them (the record's ``detection`` block;
``eval.failure_causes.pool_detection`` pools the blocks for summary.json). The jitted rollout
(eval/rollout.py) keeps the same tally on the device (:func:`quality_update`, the same
per-frame rule), so both drivers write the same block.

Definitions (docs/agent-eval.md, "Detection quality"):

* an instance of the goal category is **in view** in a frame when at least
  ``MIN_VIEW_PIXELS`` of its ground-truth pixels are in the frame (at most
  ``MAX_VIEW_INSTANCES`` per frame: the ones with the largest ids, the rest are not counted);
* it is **labelled** in that frame when at least one of those pixels carries the goal
  category in the labels (an offset that moves every label off the object is a miss there);
* per episode: ``goal_instances_in_view`` (distinct instances in view in some frame),
  ``goal_instances_labelled`` (those of them labelled in some frame where they were in view),
  ``goal_label_frames`` (frames with at least one goal-labelled pixel) and
  ``false_positive_frames`` (those of them whose ground truth has no goal-category pixel).
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

__all__ = [
    "MAX_VIEW_INSTANCES",
    "MIN_VIEW_PIXELS",
    "DetectionTally",
    "FrameStats",
    "QualityCounts",
    "detection_block",
    "frame_stats",
    "quality_block",
    "quality_start",
    "quality_update",
]

MIN_VIEW_PIXELS = 20  # ground-truth pixels of an instance in one frame for it to be "in view"
MAX_VIEW_INSTANCES = 16  # goal instances measured per frame (K)
INSTANCE_ID_LIMIT = 1024  # the jitted rollout's instance ids (procedural scenes) are below this


class FrameStats(NamedTuple):
    """Per slot of one step (K = MAX_VIEW_INSTANCES): ids i32 [B, K] goal-category instance ids
    in the frame (0: none), pixels i32 [B, K] their ground-truth pixels, labelled i32 [B, K] of
    those the goal label, label_frame bool [B] (some pixel is labelled the goal category),
    truth_frame bool [B] (some ground-truth pixel is of the goal category)."""

    ids: jax.Array
    pixels: jax.Array
    labelled: jax.Array
    label_frame: jax.Array
    truth_frame: jax.Array


def _one(k: int, goal, semantic, instance, labels):
    """One frame: FrameStats' fields for one slot (ids, pixels, labelled i32 [k]; label_frame,
    truth_frame bool []). The goal instances are taken largest id first, one pass over the frame
    each, until none is left or k were taken (the rest of the rows stay 0): most frames show
    none or a few, so this is a pass or a few, not k."""
    goal_px = (semantic == goal) & (instance > 0)
    hit = (labels == goal).ravel()
    rest = jnp.where(goal_px, instance, 0).ravel()

    def take(c):
        i, rest, top, ids, pixels, labelled = c
        mine = rest == top
        ids, pixels = ids.at[i].set(top), pixels.at[i].set(jnp.sum(mine, dtype=jnp.int32))
        labelled = labelled.at[i].set(jnp.sum(mine & hit, dtype=jnp.int32))
        rest = jnp.where(mine, 0, rest)
        return i + 1, rest, rest.max(), ids, pixels, labelled

    top = rest.max()
    zeros = jnp.zeros(k, jnp.int32)
    more = lambda c: (c[0] < k) & (c[2] > 0)
    _, _, _, ids, pixels, labelled = lax.while_loop(more, take, (jnp.int32(0), rest, top, zeros, zeros, zeros))
    return ids, pixels, labelled, hit.any(), top > 0


@partial(jax.jit, static_argnums=0)
def _batch(k, goal, semantic, instance, labels):
    return FrameStats(*jax.vmap(partial(_one, k))(goal, semantic, instance, labels))


def frame_stats(goal, semantic, instance, labels, k: int = MAX_VIEW_INSTANCES) -> FrameStats:
    """goal i32 [B] (objnav_jax.categories id of each slot's goal; 0: no episode), semantic /
    instance / labels i32 [B, H, W] (ground truth and the agent's labels) -> FrameStats."""
    as_i32 = lambda a: jnp.asarray(a, jnp.int32)
    return _batch(k, as_i32(goal), as_i32(semantic), as_i32(instance), as_i32(labels))


def detection_block(in_view: int, labelled: int, frames: int, label_frames: int, false_positive_frames: int,
                    min_pixels: int) -> dict:
    """The record's ``detection`` block (counts; the rate is None without a goal-label frame)."""
    return {
        "goal_instances_in_view": int(in_view),
        "goal_instances_labelled": int(labelled),
        "frames": int(frames),
        "goal_label_frames": int(label_frames),
        "false_positive_frames": int(false_positive_frames),
        "frame_false_positive_rate": false_positive_frames / label_frames if label_frames else None,
        "min_view_pixels": int(min_pixels),
    }


class QualityCounts(NamedTuple):
    """The jitted rollout's per-episode tally, on the device (the host's DetectionTally as
    arrays): in_view / labelled bool [INSTANCE_ID_LIMIT] (by instance id), frames,
    label_frames, false_positive_frames i32 []."""

    in_view: jax.Array
    labelled: jax.Array
    frames: jax.Array
    label_frames: jax.Array
    false_positive_frames: jax.Array


def quality_start() -> QualityCounts:
    """An episode's empty tally."""
    none = jnp.zeros(INSTANCE_ID_LIMIT, jnp.bool_)
    zero = jnp.int32(0)
    return QualityCounts(none, none, zero, zero, zero)


def quality_update(q: QualityCounts, goal, semantic, instance, labels, k: int = MAX_VIEW_INSTANCES,
                   min_pixels: int = MIN_VIEW_PIXELS) -> QualityCounts:
    """One frame of one slot, traceable (the jitted rollout): goal i32 [], semantic / instance /
    labels i32 [H, W] -> the tally with the frame added, by the same rule as
    ``DetectionTally.add(frame_stats(...))`` (instance ids must be below INSTANCE_ID_LIMIT).

    The frame's goal instances come from the host's per-frame rule itself (``_one``, whose
    early stop makes most frames a pass or a few); they are added by id."""
    ids, pixels, labelled_px, label_frame, truth_frame = _one(k, goal, semantic, instance, labels)
    seen = (ids > 0) & (pixels >= min_pixels)  # rows past the frame's instances: id 0, never seen
    in_view = q.in_view.at[ids].max(seen)
    labelled = q.labelled.at[ids].max(seen & (labelled_px > 0))
    return QualityCounts(
        in_view,
        labelled,
        q.frames + 1,
        q.label_frames + label_frame.astype(jnp.int32),
        q.false_positive_frames + (label_frame & ~truth_frame).astype(jnp.int32),
    )


def quality_block(in_view, labelled, frames, label_frames, false_positive_frames,
                  min_pixels: int = MIN_VIEW_PIXELS) -> dict:
    """The ``detection`` block of one episode from its QualityCounts' host values (in_view and
    labelled: the number of True ids)."""
    return detection_block(int(np.sum(in_view)), int(np.sum(labelled)), int(frames), int(label_frames),
                           int(false_positive_frames), min_pixels)


class DetectionTally:
    """One episode's detection figures, gathered on the host from its slot's FrameStats rows."""

    def __init__(self, min_pixels: int = MIN_VIEW_PIXELS):
        self.min_pixels = int(min_pixels)
        self.in_view: set[int] = set()
        self.labelled: set[int] = set()
        self.frames = 0
        self.label_frames = 0
        self.false_positive_frames = 0

    def add(self, ids, pixels, labelled, label_frame, truth_frame) -> None:
        """One frame: ids / pixels / labelled int [K], label_frame / truth_frame bool (one
        slot's row of FrameStats, host values)."""
        ids, pixels, labelled = np.asarray(ids), np.asarray(pixels), np.asarray(labelled)
        seen = (ids > 0) & (pixels >= self.min_pixels)
        self.in_view.update(int(i) for i in ids[seen])
        self.labelled.update(int(i) for i in ids[seen & (labelled > 0)])
        self.frames += 1
        self.label_frames += bool(label_frame)
        self.false_positive_frames += bool(label_frame) and not bool(truth_frame)

    def result(self) -> dict:
        """The record's ``detection`` block (detection_block)."""
        return detection_block(len(self.in_view), len(self.labelled), self.frames, self.label_frames,
                               self.false_positive_frames, self.min_pixels)
