"""The sleep VLM backend (its cost model and parser-valid replies), least-loaded choice, and the
replicas' stats added up."""

import threading

import numpy as np
import pytest

from objnav_jax.config import load_config
from objnav_jax.models import VlmRequest, build_models, load_prompts, parse_selected_point
from objnav_jax.models.balance import LeastLoaded
from objnav_jax.models.sleep_vlm import SleepVlm, batch_seconds
from objnav_jax_workers.model_router import merge_model_stats

PROMPTS = load_prompts()


def test_cost_model_follows_the_stated_estimates():
    frontier = VlmRequest("x" * 1200, (np.zeros((8, 8, 3), np.uint8),) * 2)  # 2 images, ~1.45 k tokens
    one = batch_seconds([frontier], 64)
    eight = batch_seconds([frontier] * 8, 64)
    assert one == pytest.approx(0.1 + 0.07 * 1.452 + 64 * 0.030, rel=1e-6)  # ~2.1 s at batch 1
    assert 3.0 < eight < 3.5 and eight / 8 < one / 4  # batching amortises the decode steps
    caption = VlmRequest("y" * 400, (np.zeros((8, 8, 3), np.uint8),) * 5)
    assert batch_seconds([caption], 64) > one  # more images: more prefill
    assert batch_seconds([], 64) == 0.0


def test_replies_pass_the_parser_and_the_sleep_is_scaled(map_images, tmp_path):
    sem, val, points = map_images
    cfg = load_config(None, ["vlm.backend=sleep", "vlm.sleep_time_scale=0.001", f"vlm.cache_dir={tmp_path}",
                             "vlm.max_wait_ms=1"])
    with build_models(cfg) as models:
        replies = models.select_frontier([sem, sem], [val, val], [points, points[1:]], ["red: bed"] * 2,
                                         PROMPTS.select_frontier, ["bed", "sofa"])
        stats = models.stats()
    assert [parse_selected_point(r, p, 1.0).index for r, p in zip(replies, [points, points[1:]])] == [0, 0]
    assert stats["select_frontier"]["model_time_s"] < 0.5  # 2-3 s of estimate x 0.001
    vlm = SleepVlm(max_new_tokens=64, time_scale=0.002)
    assert vlm.generate([VlmRequest("describe a bed")]) == ["a room with a floor and a wall"]
    assert vlm.slept_s == pytest.approx(0.002 * batch_seconds([VlmRequest("describe a bed")], 64))


def test_least_loaded_picks_the_backend_with_fewest_calls_in_flight():
    lb = LeastLoaded(3)
    assert [lb.acquire() for _ in range(4)] == [0, 1, 2, 0]
    lb.release(1)
    assert lb.acquire() == 1  # one in flight there, two on 0
    assert lb.acquire(avoid=[1, 2]) == 0  # avoided unless nothing else is left
    assert lb.acquire(avoid=[0, 1, 2]) in (0, 1, 2)
    with pytest.raises(ValueError):
        LeastLoaded(0)


def test_least_loaded_counts_hold_under_threads():
    lb = LeastLoaded(4)

    def work():
        for _ in range(500):
            lb.release(lb.acquire())

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert lb.in_flight == [0, 0, 0, 0] and sum(lb.calls) == 2000


def test_merge_model_stats_adds_up_the_replicas():
    def part(requests, hist, mean, p95):
        row = {"calls": 1, "requests": requests, "batches": sum(hist.values()), "model_time_s": 1.0,
               "timeouts": 0, "no_replies": 0, "errors": 0, "batch_size_hist": hist,
               "queue_wait_ms": {"mean": mean, "p50": mean, "p95": p95, "max": p95}}
        return {"queue": 1, "embed": row}

    merged = merge_model_stats([part(4, {"2": 2}, 10.0, 20.0), part(2, {"1": 2}, 40.0, 50.0)])
    assert merged["queue"] == 2 and merged["embed"]["requests"] == 6 and merged["embed"]["batches"] == 4
    assert merged["embed"]["batch_size_hist"] == {"1": 2, "2": 2}
    assert merged["embed"]["mean_batch_size"] == pytest.approx(1.5)
    assert merged["embed"]["queue_wait_ms"]["mean"] == pytest.approx((10 * 4 + 40 * 2) / 6)
    assert merged["embed"]["queue_wait_ms"]["p95"] == 50.0
    single = part(1, {"1": 1}, 1.0, 1.0)
    assert merge_model_stats([single]) == single


def test_a_home_spreads_callers_that_each_make_one_call_at_a_time():
    # four processes' routers over two replicas, each with one call in flight at a time
    alike = [LeastLoaded(2) for _ in range(4)]
    homed = [LeastLoaded(2, home=w) for w in range(4)]
    for routers in (alike, homed):
        picks = []
        for lb in routers:
            i = lb.acquire()
            picks.append(i)
            lb.release(i)
        routers.append(picks)
    assert alike[-1] == [0, 0, 0, 0]  # same empty counts, same choice: replica 1 idles
    assert homed[-1] == [0, 1, 0, 1]
    lb = LeastLoaded(2, home=1)
    assert [lb.acquire(), lb.acquire()] == [1, 0]  # home busy: the other one
