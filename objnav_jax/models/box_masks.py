"""Detections -> one category image: boxes become masks through the depth inside each box, and
overlapping detections are painted so that the higher score wins.

Box rule (open-vocabulary detectors give boxes, the map needs pixels): a box (x0, y0, x1, y1)
in pixels, clipped to the image, covers the pixel columns floor(x0) .. ceil(x1) - 1 and rows
floor(y0) .. ceil(y1) - 1. Its reference depth is the ``percentile``-th percentile of the valid
depths inside it (finite, > 0): a low percentile finds the near surface of the object the box
was drawn around even when the object fills less than half of its box (a chair in front of
a far wall). The box keeps the pixels whose depth lies within ``band_m`` of that reference;
the wall behind and the floor far in front of it stay unlabelled. A box with no valid depth,
or with no area after clipping, labels nothing.
"""

from __future__ import annotations

import numpy as np

__all__ = ["boxes_to_labels", "masks_to_labels"]


def masks_to_labels(masks: np.ndarray, scores: np.ndarray, labels: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """bool [K, H, W] masks, f32 [K] scores, i32 [K] category ids (0: dropped) -> i32 [H, W]:
    each pixel gets the label of the highest-scoring mask over it (0 where none)."""
    out = np.zeros(shape, np.int32)
    for k in np.argsort(np.asarray(scores), kind="stable"):  # ascending: the best is painted last
        if labels[k] > 0:
            out[np.asarray(masks[k], bool)] = int(labels[k])
    return out


def boxes_to_labels(
    boxes: np.ndarray,
    scores: np.ndarray,
    labels: np.ndarray,
    depth: np.ndarray,
    percentile: float = 25.0,
    band_m: float = 0.5,
) -> np.ndarray:
    """f32 [K, 4] boxes (x0, y0, x1, y1 pixels), f32 [K] scores, i32 [K] category ids (0:
    dropped), f32 [H, W] depth (m) -> i32 [H, W] labels by the box rule of the module docstring;
    where boxes overlap, the higher score wins."""
    h, w = depth.shape
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    masks = np.zeros((len(boxes), h, w), bool)
    valid = np.isfinite(depth) & (depth > 0)
    for k, (x0, y0, x1, y1) in enumerate(boxes):
        c0, r0 = max(int(np.floor(x0)), 0), max(int(np.floor(y0)), 0)
        c1, r1 = min(int(np.ceil(x1)), w), min(int(np.ceil(y1)), h)
        if c1 <= c0 or r1 <= r0 or labels[k] <= 0:
            continue
        d, ok = depth[r0:r1, c0:c1], valid[r0:r1, c0:c1]
        if not ok.any():
            continue
        ref = np.percentile(d[ok], percentile)
        masks[k, r0:r1, c0:c1] = ok & (np.abs(d - ref) <= band_m)
    return masks_to_labels(masks, np.asarray(scores), np.asarray(labels), (h, w))
