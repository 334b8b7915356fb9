"""One record builder for every path: a measured episode, a local error and a Ray error record
have the same fields (multi_floor included)."""

from __future__ import annotations

import math

import numpy as np

from objnav_jax.config import Config
from objnav_jax.eval.metrics import EpisodeMetrics
from objnav_jax.eval.records import episode_record, error_record, error_text
from objnav_jax.sim.types import Episode, ObjectGoal
from objnav_jax_workers.driver import EpisodeLedger


def _episode(i: int = 0, start_y: float = 0.0) -> Episode:
    goal = ObjectGoal(object_id="1", object_category="chair", position=(1.0, 0.0, 1.0), view_points=((1.0, 0.0, 0.5),))
    return Episode(episode_id=str(i), scene_id="s.glb", start_position=(0.0, start_y, 0.0),
                   start_rotation=(0.0, 0.0, 0.0, 1.0), object_category="chair", goals=(goal,), geodesic_distance=2.0)


def test_error_records_of_the_runner_and_the_ray_ledger_have_the_measured_records_fields():
    cfg = Config()
    m = EpisodeMetrics(cfg.sim.max_steps)
    m.reset(np.zeros(3), 2.0, 2.5)
    measured = episode_record(cfg, _episode(), m, log={"gave_up": True}, tries=1, wall_s=1.0,
                              trajectory=[[0.0, 0.0, 0.0]], collisions=0)
    assert measured["failure_reason"] == "no_path" and measured["multi_floor"] is False
    local = error_record(cfg, _episode(), error_text(RuntimeError("boom\nmore")), 1)
    ledger = EpisodeLedger([_episode()], max_tries=1, cfg=cfg)
    ledger.take(0, 1)
    (remote,) = ledger.fail(0, "RuntimeError: boom")
    assert list(local) == list(measured) == list(remote)
    assert local == remote and local["failure_reason"] == "error: RuntimeError: boom"
    assert local["spl"] == 0.0 and not local["success"] and math.isinf(local["distance_to_goal"])


def test_multi_floor_follows_the_config_in_every_path():
    cfg = Config()
    high = _episode(start_y=5.0)  # the goal 5 m below the start
    ledger = EpisodeLedger([high], max_tries=1, cfg=cfg)
    ledger.take(0, 1)
    assert ledger.fail(0, "X: y")[0]["multi_floor"] == error_record(cfg, high, "X: y", 1)["multi_floor"] is True
