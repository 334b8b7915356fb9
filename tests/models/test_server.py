"""The batching ModelServer (in-process) and the Ray model actor around it."""

import json
import threading

import numpy as np
import pytest

from objnav_jax.categories import CATEGORY_TO_ID
from objnav_jax.config import load_config
from objnav_jax.errors import UserError
from objnav_jax.models import (
    FrameSet,
    GroundTruthCaptioner,
    ModelServer,
    VlmRequest,
    describe_labels,
    format_points,
    load_prompts,
    load_target_descriptions,
)

PROMPTS = load_prompts()
TARGETS = load_target_descriptions()


def _server(embedder=None, vlm=None, tmp_path="unused", **kw):
    return ModelServer(
        embedder=lambda: embedder,
        captioner=GroundTruthCaptioner(),
        vlm=vlm,
        offline_targets=TARGETS,
        cache_dir=str(tmp_path),
        **kw,
    )


def _frame_set(category, seed=0):
    rng = np.random.default_rng(seed)
    sem = np.zeros((5, 12, 16), np.int32)
    sem[:, : rng.integers(2, 10)] = CATEGORY_TO_ID[category]
    return FrameSet(rng.integers(0, 256, (5, 12, 16, 3), dtype=np.uint8), sem)


def test_offline_calls_give_the_component_results(embedder):
    sets = [_frame_set("bed", 0), _frame_set("toilet", 1), _frame_set("sofa", 2)]
    with _server(embedder, max_wait_ms=1) as models:
        caps = models.caption(sets, PROMPTS.caption)
        assert caps == [describe_labels(s.semantic) for s in sets]
        assert models.describe_target(["sofa", "bed"], PROMPTS.describe_target) == [
            TARGETS["sofa"],
            TARGETS["bed"],
        ]
        np.testing.assert_allclose(models.embed(caps), embedder.embed(caps), atol=1e-6)
        with pytest.raises(UserError, match="needs a VLM"):
            models.select_frontier(
                [np.zeros((4, 4, 3), np.uint8)],
                [np.zeros((4, 4, 3), np.uint8)],
                [[(1, 1)]],
                [""],
                PROMPTS.select_frontier,
            )
        with pytest.raises(UserError, match="unknown categories"):
            models.describe_target(["unicorn"], PROMPTS.describe_target)
        with pytest.raises(UserError, match="placeholder"):
            models.caption(sets, "describe {scene}")
        stats = models.stats()
    json.dumps(stats)
    assert stats["queue"] == 0
    assert stats["caption"]["calls"] == 1 and stats["caption"]["requests"] == 3
    assert stats["embed"]["requests"] == 3 and stats["describe_target"]["calls"] == 2
    with pytest.raises(RuntimeError, match="closed"):
        models.caption(sets, PROMPTS.caption)


def test_embeddings_are_cached_by_text_across_calls(embedder):
    with _server(embedder, max_wait_ms=1, embed_cache_size=2) as models:
        first = models.embed(["a bed", "a sofa", "a bed"])
        assert models.stats()["embed"]["requests"] == 2  # one request per distinct text
        again = models.embed(["a sofa", "a bed"])  # all cached: no request, the same rows
        assert models.stats()["embed"]["requests"] == 2
        np.testing.assert_array_equal(again, first[[1, 0]])
        models.embed(["a chair"])  # evicts the least recently used ("a sofa")
        models.embed(["a bed", "a sofa"])
        assert models.stats()["embed"]["requests"] == 4
        np.testing.assert_allclose(models.embed(["a toilet"]), embedder.embed(["a toilet"]), atol=1e-6)


def test_batches_respect_max_size_and_max_wait():
    sets = [_frame_set("chair", i) for i in range(10)]
    with _server(max_batch_size=4, max_wait_ms=150) as models:
        assert len(models.caption(sets, PROMPTS.caption)) == 10
        models.caption(sets[:1], PROMPTS.caption)  # alone: waits max_wait_ms for company
        st = models.stats()["caption"]
    assert st["batch_size_hist"] == {"1": 1, "2": 1, "4": 2}
    assert st["batches"] == 4 and st["mean_batch_size"] == pytest.approx(11 / 4)
    assert st["queue_wait_ms"]["max"] >= 140.0


def test_backend_errors_reach_the_caller():
    with _server(max_wait_ms=1) as models:
        with pytest.raises(ValueError, match="semantic"):
            models.caption([FrameSet(np.zeros((1, 4, 4, 3), np.uint8))], PROMPTS.caption)
        assert models.stats()["caption"]["errors"] == 1
        assert models.caption([_frame_set("bed")], PROMPTS.caption)[0].startswith("A robot")  # still serving


def _in_threads(call, n: int) -> None:
    """call(0) .. call(n - 1), each on a thread of its own, all at once; returns when all end."""
    threads = [threading.Thread(target=call, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def _select_args(i, map_images):
    sem, val, points = map_images
    sem = np.roll(sem, 7 * i, axis=1)  # a different map per caller
    return sem, val, points[: 1 + i % 3], f"caller {i}"


def _expected(vlm, args, target):
    sem, val, points, info = args
    text = PROMPTS.select_frontier.format(points=format_points(points), semantic_info=info, target=target)
    return vlm.generate([VlmRequest(text, (sem, val))])[0]


def test_concurrent_callers_share_batches_and_get_their_own_replies(tiny_vlm, map_images):
    n = 8
    args = [_select_args(i, map_images) for i in range(n)]
    replies = [None] * n
    with _server(vlm=tiny_vlm, max_batch_size=4, max_wait_ms=300) as models:

        def call(i):
            sem, val, points, info = args[i]
            replies[i] = models.select_frontier(
                [sem], [val], [points], [info], PROMPTS.select_frontier, ["bed"]
            )[0]

        _in_threads(call, n)
        st = models.stats()["select_frontier"]
    assert st["calls"] == n and st["requests"] == n
    assert st["batches"] < n and max(int(k) for k in st["batch_size_hist"]) <= 4
    assert replies == [_expected(tiny_vlm, a, "bed") for a in args]


@pytest.mark.ray
def test_ray_model_actor_serves_the_same_calls(tmp_path, tiny_detector_dirs):
    ray = pytest.importorskip("ray")
    from objnav_jax.models.detectors import make_detector
    from objnav_jax_workers.model_actor import RayModelClient, create_model_actor

    # the offline models and the tiny OWLv2 (one cluster start for both kinds of call)
    # a batch starts when the 4 callers are in (or after 1 s): detect's default wait is 0
    cfg = load_config(None, ["vlm.max_batch_size=4", "vlm.max_wait_ms=1000", f"vlm.cache_dir={tmp_path}",
                             "detection.mode=model", "detection.backend=owlv2", "detection.threshold=0",
                             "detection.max_batch_size=4", "detection.max_wait_ms=1000",
                             f"detection.model={tiny_detector_dirs['owlv2']}"])
    rng = np.random.default_rng(3)
    frames = [(rng.integers(0, 256, (48, 64, 3), dtype=np.uint8), np.full((48, 64), 3.0, np.float32))
              for _ in range(4)]
    direct = make_detector(cfg.detection).detect(frames)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        client = RayModelClient(create_model_actor(cfg))
        sets = [_frame_set(c, i) for i, c in enumerate(["bed", "toilet", "sofa", "desk"])]
        captions = [None] * len(sets)
        labels = [None] * len(frames)

        def call(i):
            captions[i] = client.caption([sets[i]], PROMPTS.caption)[0]
            labels[i] = client.detect([frames[i][0]], [frames[i][1]])[0]

        _in_threads(call, len(sets))
        assert captions == [describe_labels(s.semantic) for s in sets]
        assert client.describe_target(["bed"], PROMPTS.describe_target) == [TARGETS["bed"]]
        st = client.stats()["caption"]
        assert st["requests"] == 4 and st["batches"] < 4  # the callers shared batches in the actor
        for got, want in zip(labels, direct):  # detect: i32 [H, W] per frame, batched in the actor
            assert got.dtype == np.int32 and got.shape == want.shape and np.mean(got == want) > 0.99
        st = client.stats()["detect"]
        assert st["requests"] == st["frames"] == 4 and st["batches"] < 4
        with pytest.raises(UserError, match="needs a VLM"):
            image = np.zeros((8, 8, 3), np.uint8)
            client.select_frontier([image], [image], [[(1.0, 2.0)]], [""], PROMPTS.select_frontier, ["bed"])
        client.close()
    finally:
        ray.shutdown()


@pytest.mark.ray
def test_replicas_share_the_calls_and_any_method_is_routed_by_name(tmp_path):
    ray = pytest.importorskip("ray")
    from objnav_jax_workers.model_actor import create_model_actors
    from objnav_jax_workers.model_router import RayModelClient

    cfg = load_config(None, ["vlm.replicas=2", "vlm.max_wait_ms=1", f"vlm.cache_dir={tmp_path}"])
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        handles = create_model_actors(cfg, "test-replicas")
        client = RayModelClient(handles)
        sets = [_frame_set(c, i) for i, c in enumerate(["bed", "toilet", "sofa", "desk"])]
        captions = [None] * len(sets)
        gate = threading.Barrier(len(sets))

        def call(i):
            gate.wait()
            captions[i] = client.caption([sets[i]], PROMPTS.caption)[0]

        _in_threads(call, len(sets))
        assert captions == [describe_labels(s.semantic) for s in sets]
        assert sorted(client.router.sent()) == [2, 2]  # 4 calls, least-loaded: 2 on each
        served = [ray.get(h.info.remote())["calls"] for h in handles]
        assert served == [2, 2] and client.stats()["caption"]["requests"] == 4
        assert client.describe_target(["bed"], PROMPTS.describe_target) == [TARGETS["bed"]]
        assert client.queue_length() == 0  # a method not written out is routed by name
        with pytest.raises(UserError, match="no detector is served"):  # detect reaches a replica's server
            client.detect([np.zeros((8, 8, 3), np.uint8)])
        client.close()
    finally:
        ray.shutdown()
