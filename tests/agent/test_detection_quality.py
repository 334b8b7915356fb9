"""Detection quality against the ground truth (agent/detection_quality.py): hand-made frames,
and the ``noisy`` mode's figures against its settings on many instances."""

from __future__ import annotations

import math

import numpy as np

from objnav_jax.agent.detection import NoiseParams, noisy_labels
from objnav_jax.agent.detection_quality import (
    MIN_VIEW_PIXELS,
    DetectionTally,
    frame_stats,
    quality_block,
    quality_start,
    quality_update,
)
from objnav_jax.categories import category_id
from objnav_jax.eval.failure_causes import pool_detection

BED, CHAIR = category_id("bed"), category_id("chair")


def _tally(goal, sem, inst, labels):
    """One DetectionTally per slot after one frame per slot."""
    fs = frame_stats(np.asarray(goal, np.int32), sem, inst, labels)
    tallies = []
    for i in range(len(goal)):
        t = DetectionTally()
        t.add(*(np.asarray(a)[i] for a in fs))
        tallies.append(t.result())
    return tallies


def test_hand_made_frame_counts_in_view_labelled_and_false_positive_frames():
    sem = np.zeros((3, 20, 30), np.int32)
    inst = np.zeros_like(sem)
    sem[:, 0:5, 0:5], inst[:, 0:5, 0:5] = BED, 3  # 25 px: in view
    sem[:, 10:14, 0:4], inst[:, 10:14, 0:4] = BED, 7  # 16 px: under MIN_VIEW_PIXELS, not counted
    sem[:, 10:15, 20:25], inst[:, 10:15, 20:25] = BED, 9  # 25 px: in view
    labels = sem.copy()
    labels[0, 10:15, 20:25] = 0  # slot 0: instance 9 missed
    labels[1, 0:5, 0:5] = 0
    labels[1, 4, 4] = BED  # slot 1: one pixel of instance 3 is enough
    goal = [BED, BED, CHAIR]  # slot 2 looks for a chair; its labels hold none
    labels[2, 18:20, 0:2] = CHAIR  # ... but a chair blob where there is none: a false-positive frame
    assert 16 < MIN_VIEW_PIXELS <= 25
    a, b, c = _tally(goal, sem, inst, labels)
    assert (a["goal_instances_in_view"], a["goal_instances_labelled"]) == (2, 1)
    assert (b["goal_instances_in_view"], b["goal_instances_labelled"]) == (2, 2)
    assert (a["goal_label_frames"], a["false_positive_frames"]) == (1, 0)
    assert (c["goal_instances_in_view"], c["goal_label_frames"], c["false_positive_frames"]) == (0, 1, 1)
    assert c["frame_false_positive_rate"] == 1.0 and a["frame_false_positive_rate"] == 0.0


def test_an_instance_counts_once_per_episode_and_only_where_in_view():
    sem = np.zeros((1, 10, 10), np.int32)
    inst = np.zeros_like(sem)
    sem[0, :5, :5], inst[0, :5, :5] = BED, 4
    t = DetectionTally()
    for labels in (np.zeros_like(sem), sem, sem):  # missed once, then labelled twice
        t.add(*(np.asarray(x)[0] for x in frame_stats(np.array([BED], np.int32), sem, inst, labels)))
    r = t.result()
    assert (r["goal_instances_in_view"], r["goal_instances_labelled"], r["frames"]) == (1, 1, 3)
    small = np.zeros_like(sem)
    small[0, 0, 0] = BED
    t2 = DetectionTally()  # one pixel of the instance in view: not "in view", labelled or not
    t2.add(*(np.asarray(x)[0] for x in frame_stats(np.array([BED], np.int32), small, small * 0 + (small > 0) * 4, small)))
    assert t2.result()["goal_instances_in_view"] == 0


def _many_instances(episodes: int, per_frame: int = 12):
    """``episodes`` frames of ``per_frame`` bed instances (6x6 px each) on a 48x96 image."""
    sem = np.zeros((episodes, 48, 96), np.int32)
    inst = np.zeros_like(sem)
    for k in range(per_frame):
        r, c = divmod(k, 6)
        sem[:, 8 + 20 * r : 14 + 20 * r, 4 + 16 * c : 10 + 16 * c] = BED
        inst[:, 8 + 20 * r : 14 + 20 * r, 4 + 16 * c : 10 + 16 * c] = k + 1
    return sem, inst, np.full(sem.shape, 2.0, np.float32)


def _noisy_figures(miss_rate: float, episodes: int = 100):
    sem, inst, depth = _many_instances(episodes)
    salts = np.arange(1, episodes + 1, dtype=np.uint32) * np.uint32(2654435761)
    tallies = [DetectionTally() for _ in range(episodes)]
    for step in range(3):  # a miss is drawn per instance and episode: the same at every step
        labels = noisy_labels(NoiseParams(miss_rate, 0.0, 0.0, 50.0), np.uint32(0), np.full(episodes, step, np.int32),
                              sem, inst, depth, salts)
        fs = frame_stats(np.full(episodes, BED, np.int32), sem, inst, labels)
        for i, t in enumerate(tallies):
            t.add(*(np.asarray(a)[i] for a in fs))
    blocks = [t.result() for t in tallies]
    return pool_detection(blocks)


def test_ground_truth_labels_have_recall_one_and_no_false_positives():
    sem, inst, _ = _many_instances(4)
    fs = frame_stats(np.full(4, BED, np.int32), sem, inst, sem)
    tallies = [DetectionTally() for _ in range(4)]
    for i, t in enumerate(tallies):
        t.add(*(np.asarray(a)[i] for a in fs))
    det = pool_detection([t.result() for t in tallies])
    assert det["goal_instances_in_view"] == 48
    assert det["instance_recall"] == 1.0 and det["frame_false_positive_rate"] == 0.0


def test_noisy_miss_rate_sets_the_instance_recall():
    # 100 episodes x 12 instances = 1200 Bernoulli(0.7) draws (per instance and episode, hashed):
    # sd = sqrt(0.7 * 0.3 / 1200) = 0.0132; 4 sd = 0.053 (a fair draw fails 6e-5 of the time;
    # the seeds are fixed, so the test is deterministic)
    det = _noisy_figures(0.3)
    assert det["goal_instances_in_view"] == 1200
    sd = math.sqrt(0.7 * 0.3 / 1200)
    assert abs(det["instance_recall"] - 0.7) < 4 * sd, det
    assert det["frame_false_positive_rate"] == 0.0
    assert _noisy_figures(0.0)["instance_recall"] == 1.0
    assert _noisy_figures(1.0)["instance_recall"] == 0.0


def test_noisy_false_positives_show_in_frames_without_the_goal():
    sem = np.zeros((50, 48, 64), np.int32)
    inst = np.zeros_like(sem)
    salts = np.arange(50, dtype=np.uint32)
    labels = noisy_labels(NoiseParams(0.0, 1.0, 0.0, 50.0), np.uint32(0), np.zeros(50, np.int32), sem, inst,
                          np.full(sem.shape, 2.0, np.float32), salts)
    blob = np.asarray(labels).reshape(50, -1).max(axis=1)  # the blob's category per frame
    fs = frame_stats(blob.astype(np.int32), sem, inst, labels)  # goal: the blob's category
    assert np.asarray(fs.label_frame).all() and not np.asarray(fs.truth_frame).any()


def test_the_rollouts_device_tally_counts_as_the_host_tally():
    """quality_update (the jitted rollout's) against DetectionTally (the host loop's) on random
    frames of a few instances (and of more than K per frame), with random misses and spurious
    labels."""
    import jax

    rng = np.random.default_rng(3)
    update = jax.jit(quality_update)
    # (instances, frame shape); the last: 30 goal instances of ~80 px in a frame, more than K
    for trial, (n_instances, shape) in enumerate(((30, (24, 32)), (30, (24, 32)), (90, (96, 128)))):
        host, device = DetectionTally(), quality_start()
        for _ in range(12):
            inst = rng.integers(0, n_instances, shape).astype(np.int32) * (rng.random(shape) < 0.6)
            sem = np.where(inst > 0, np.where(inst % 3 == 0, BED, CHAIR), 0).astype(np.int32)
            labels = np.where(rng.random(sem.shape) < 0.7, sem, 0)
            labels = np.where(rng.random(sem.shape) < 0.002, BED, labels).astype(np.int32)
            host.add(*(np.asarray(a)[0] for a in frame_stats(np.array([BED], np.int32), sem[None], inst[None],
                                                               labels[None])))
            device = update(device, np.int32(BED), sem, inst, labels)
        got = quality_block(*jax.device_get(device))
        assert got == host.result(), trial
        assert got["goal_instances_in_view"] > 0


def test_frame_rows_are_the_k_largest_goal_instances_counted_by_numpy():
    """frame_stats' rows (which quality_update adds too) against the rule written in numpy: the
    K largest goal-category instance ids in the frame, their pixels and goal-labelled pixels,
    zero rows after them; frames of none, a few and more than K instances."""
    from objnav_jax.agent.detection_quality import MAX_VIEW_INSTANCES as K

    rng = np.random.default_rng(11)
    for n_instances in (1, 4, 40):
        inst = (rng.integers(1, n_instances + 1, (6, 24, 32)) * (rng.random((6, 24, 32)) < 0.5)).astype(np.int32)
        inst[0] = 0  # a frame without the goal
        sem = np.where(inst % 4 == 0, CHAIR, np.where(inst > 0, BED, 0)).astype(np.int32)
        labels = np.where(rng.random(sem.shape) < 0.8, sem, 0).astype(np.int32)
        fs = frame_stats(np.full(6, BED, np.int32), sem, inst, labels)
        for b in range(6):
            goal_px = (sem[b] == BED) & (inst[b] > 0)
            ids = np.unique(inst[b][goal_px])[::-1][:K]
            want = np.zeros((3, K), np.int32)
            for j, i in enumerate(ids):
                mine = goal_px & (inst[b] == i)
                want[:, j] = i, mine.sum(), (mine & (labels[b] == BED)).sum()
            got = np.stack([np.asarray(fs.ids)[b], np.asarray(fs.pixels)[b], np.asarray(fs.labelled)[b]])
            np.testing.assert_array_equal(got, want, err_msg=f"{n_instances} instances, frame {b}")
            assert bool(np.asarray(fs.truth_frame)[b]) == goal_px.any()
            assert bool(np.asarray(fs.label_frame)[b]) == (labels[b] == BED).any()
