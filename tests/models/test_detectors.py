"""The detector backends on tiny random-weight models (scripts/make_tiny_detectors.py): the real
processor -> batched forward -> post-processing -> label table -> masks path, the model server's
``detect`` kind, and the labels entering map fusion through the agent."""

from __future__ import annotations

import numpy as np
import pytest

from objnav_jax.categories import NUM_CATEGORIES
from objnav_jax.config import load_config
from objnav_jax.errors import UserError
from objnav_jax.maps import CATEGORY_OFFSET
from objnav_jax.models import build_models
from objnav_jax.models.detectors import make_detector
from objnav_jax.sim.types import ACTION_TURN_LEFT
from tests.agent.small import SMALL

BACKENDS = ("mask2former", "owlv2")


def _cfg(dirs, backend, *extra):
    return load_config("configs/procedural.yaml", [*SMALL, "agent.selector=nearest", "detection.mode=model",
                                                   f"detection.backend={backend}",
                                                   f"detection.model={dirs[backend]}", *extra])


def _frames(n, seed=0, h=48, w=64):
    """n (rgb u8 [h, w, 3], depth f32 [h, w]) frames: noise in front of a wall at 3 m."""
    rng = np.random.default_rng(seed)
    return [(rng.integers(0, 256, (h, w, 3), dtype=np.uint8), np.full((h, w), 3.0, np.float32)) for _ in range(n)]


@pytest.mark.parametrize("backend", BACKENDS)
def test_thresholds_zero_gives_detections_one_gives_none(tiny_detector_dirs, backend):
    frames = _frames(3)
    low = make_detector(_cfg(tiny_detector_dirs, backend, "detection.threshold=0").detection)
    labels = low.detect(frames)
    assert len(labels) == 3 and all(x.shape == (48, 64) and x.dtype == np.int32 for x in labels)
    assert all(((x >= 0) & (x <= NUM_CATEGORIES)).all() for x in labels)
    assert sum(int((x > 0).sum()) for x in labels) > 0 and low.counts["detections"] > 0
    assert low.counts["frames"] == 3
    high = make_detector(_cfg(tiny_detector_dirs, backend, "detection.threshold=1").detection)
    assert not any(x.any() for x in high.detect(frames))  # empty detections: no labels at all
    assert high.counts["detections"] == 0 and high.counts["frames"] == 3


def test_closed_set_labels_outside_the_table_are_dropped_and_counted(tiny_detector_dirs):
    det = make_detector(_cfg(tiny_detector_dirs, "mask2former", "detection.threshold=0").detection)
    assert det.lookup.tolist()[7:] == [0, 0, 0]  # person, wall-other-merged, banner: not ours
    det.detect(_frames(4, seed=1))
    assert det.counts["unknown_labels"] > 0 and det.counts["detections"] > 0


def test_owlv2_masks_follow_the_depth_inside_its_boxes(tiny_detector_dirs):
    det = make_detector(_cfg(tiny_detector_dirs, "owlv2", "detection.threshold=0").detection)
    (rgb, _), = _frames(1, seed=2)
    flat = np.full(rgb.shape[:2], 3.0, np.float32)
    far = flat.copy()
    far[:, 32:] = 0.0  # no depth in the right half: boxes there label nothing
    with_depth, without = det.detect([(rgb, flat), (rgb, far)])
    assert with_depth.any() and not without[:, 32:].any()
    with pytest.raises(ValueError, match="needs the depth"):
        det.detect([(rgb, None)])


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_server_batches_detect_calls_from_several_callers(tiny_detector_dirs, backend):
    import threading

    cfg = _cfg(tiny_detector_dirs, backend, "detection.threshold=0", "detection.max_batch_size=8",
               "detection.max_wait_ms=1000")  # both callers are in before it starts
    with build_models(cfg) as models:
        direct = make_detector(cfg.detection).detect(_frames(6))
        out = {}

        def call(k):
            part = _frames(6)[3 * k: 3 * k + 3]
            out[k] = models.detect([f[0] for f in part], [f[1] for f in part])

        threads = [threading.Thread(target=call, args=(k,)) for k in (0, 1)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        got = out[0] + out[1]
        for a, b in zip(got, direct):  # one batch of 6 (in either order) gives what the backend gives
            assert a.shape == b.shape and np.mean(a == b) > 0.99
        st = models.stats()["detect"]
    assert st["calls"] == 2 and st["requests"] == 6 and st["batch_size_hist"] == {"6": 1}
    assert st["frames"] == 6 and st["detections"] > 0 and st["errors"] == 0


def test_a_missing_detector_folder_is_one_line(tmp_path):
    cfg = load_config(None, ["detection.mode=model", f"detection.model={tmp_path / 'nope'}"])
    with pytest.raises(UserError, match=r"^detection.model=.*nope: folder not found$"):
        make_detector(cfg.detection)


def test_a_folder_of_the_other_backend_is_one_line(tiny_detector_dirs):
    cfg = load_config(None, ["detection.mode=model", "detection.backend=mask2former",
                             f"detection.model={tiny_detector_dirs['owlv2']}"])
    with pytest.raises(UserError, match="cannot load it offline as detection.backend=mask2former") as err:
        make_detector(cfg.detection)
    assert "\n" not in str(err.value)


def test_detected_labels_enter_map_fusion_every_k_steps(tiny_detector_dirs):
    from objnav_jax.agent.loop import BatchAgent
    from objnav_jax.sim import load_episodes, make_env

    # test_detection_cli.py's settings: the compiled agent step is shared
    cfg = _cfg(tiny_detector_dirs, "owlv2", "detection.threshold=0", "detection.every_steps=2", "sim.max_steps=12",
               "eval.num_pictures=0")
    episodes = load_episodes(cfg)[:2]
    env = make_env(cfg, 2)
    with build_models(cfg) as models:
        agent = BatchAgent(cfg, 2, models)
        env.reset_slots([0, 1], episodes)
        agent.reset_slots([0, 1], episodes)
        obs = env.observe()
        first = models.detect(list(np.asarray(obs.rgb)), list(np.asarray(obs.depth)))  # what step 0 sees
        agent.act(obs, np.zeros(2, bool))
        for i in range(2):
            grid = np.asarray(agent.carries[i].agent.maps.grid)
            in_map = {k for k in range(1, NUM_CATEGORIES + 1) if grid[CATEGORY_OFFSET + k - 1].any()}
            assert in_map and in_map <= set(np.unique(first[i]).tolist())  # the detections, fused
        for _ in range(2):  # steps 1 (no detection) and 2 (detection)
            step = env.step(np.full(2, ACTION_TURN_LEFT, np.int32))
            agent.act(step.observation, np.zeros(2, bool))
        st = models.stats()["detect"]
    env.close()
    assert st["requests"] == 2 + 2 + 2 and st["calls"] == 3  # the probe, then steps 0 and 2: one call each
    assert all(s.tally.frames == 3 for s in agent.slots)

