"""Box -> mask through the depth inside the box, and score order where detections overlap
(models/box_masks.py), on hand-made depth images."""

from __future__ import annotations

import numpy as np

from objnav_jax.models.box_masks import boxes_to_labels, masks_to_labels

H, W = 20, 30
CHAIR, SOFA = 1, 6


def _room():
    """A far wall at 4 m, a near object (1.0-1.2 m deep) at rows 8..15, cols 10..17."""
    depth = np.full((H, W), 4.0, np.float32)
    depth[8:16, 10:18] = 1.0 + 0.2 * np.linspace(0, 1, 8)[None, :]
    return depth


def test_a_box_on_a_near_object_labels_the_object_not_the_wall_behind():
    depth = _room()
    # a loose box: the object fills only 64 / 192 of it, the rest is the wall at 4 m
    out = boxes_to_labels(np.array([[6.0, 4.0, 22.0, 16.0]]), np.array([0.9]), np.array([CHAIR]), depth)
    expected = np.zeros((H, W), np.int32)
    expected[8:16, 10:18] = CHAIR
    np.testing.assert_array_equal(out, expected)
    # the median rule would have taken the wall: the percentile sets the reference surface
    wall = boxes_to_labels(np.array([[6.0, 4.0, 22.0, 16.0]]), np.array([0.9]), np.array([CHAIR]), depth, percentile=50)
    assert (wall[8:16, 10:18] == 0).all() and (wall == CHAIR).sum() == 192 - 64


def test_the_band_keeps_the_object_depth_and_drops_the_rest():
    depth = _room()
    depth[12:16, 10:18] = 1.9  # the lower half of the object is 0.9 m farther: outside a 0.5 m band
    out = boxes_to_labels(np.array([[10.0, 8.0, 18.0, 16.0]]), np.array([0.5]), np.array([SOFA]), depth, band_m=0.5)
    assert (out[8:12, 10:18] == SOFA).all() and (out[12:16] == 0).all()
    wide = boxes_to_labels(np.array([[10.0, 8.0, 18.0, 16.0]]), np.array([0.5]), np.array([SOFA]), depth, band_m=1.0)
    assert (wide[8:16, 10:18] == SOFA).all()


def test_empty_boxes_label_nothing():
    depth = _room()
    none = boxes_to_labels(np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int32), depth)
    assert none.shape == (H, W) and none.dtype == np.int32 and not none.any()
    flat = boxes_to_labels(np.array([[5.0, 5.0, 5.0, 9.0]]), np.array([0.9]), np.array([CHAIR]), depth)  # no width
    outside = boxes_to_labels(np.array([[40.0, 5.0, 50.0, 9.0]]), np.array([0.9]), np.array([CHAIR]), depth)
    no_depth = boxes_to_labels(np.array([[0.0, 0.0, 5.0, 5.0]]), np.array([0.9]), np.array([CHAIR]),
                               np.where(np.arange(W)[None, :] < 5, 0.0, depth).astype(np.float32))
    dropped = boxes_to_labels(np.array([[10.0, 8.0, 18.0, 16.0]]), np.array([0.9]), np.array([0]), depth)  # unknown
    assert not flat.any() and not outside.any() and not no_depth.any() and not dropped.any()


def test_a_box_over_the_image_edge_is_clipped():
    depth = np.full((H, W), 2.0, np.float32)
    out = boxes_to_labels(np.array([[-10.5, -3.0, 4.2, 30.0]]), np.array([0.9]), np.array([CHAIR]), depth)
    assert (out[:, :5] == CHAIR).all() and not out[:, 5:].any()  # columns 0..4 (ceil 4.2 = 5)


def test_overlapping_detections_the_higher_score_wins():
    depth = np.full((H, W), 2.0, np.float32)
    boxes = np.array([[0.0, 0.0, 20.0, 20.0], [10.0, 0.0, 30.0, 20.0]])
    for scores, middle in (([0.9, 0.4], CHAIR), ([0.3, 0.8], SOFA)):
        out = boxes_to_labels(boxes, np.array(scores), np.array([CHAIR, SOFA]), depth)
        assert (out[:, :10] == CHAIR).all() and (out[:, 20:] == SOFA).all() and (out[:, 10:20] == middle).all()
    masks = np.zeros((2, 4, 4), bool)
    masks[0, :, :3], masks[1, :, 1:] = True, True
    got = masks_to_labels(masks, np.array([0.2, 0.7]), np.array([CHAIR, SOFA]), (4, 4))
    assert got[:, 0].tolist() == [CHAIR] * 4 and (got[:, 1:] == SOFA).all()
