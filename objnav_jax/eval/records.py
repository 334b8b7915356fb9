"""The one builder of ``episodes.jsonl`` records, for the local runner and the Ray driver alike
(docs/episodes-metrics.md lists the fields), and the one format of an error's text."""

from __future__ import annotations

import math

import numpy as np

from objnav_jax.config import Config
from objnav_jax.eval.failure_causes import failure_cause
from objnav_jax.eval.metrics import EpisodeMetrics
from objnav_jax.sim.episodes import is_multi_floor
from objnav_jax.sim.types import Episode

__all__ = ["episode_record", "error_record", "error_text", "failure_reason"]


def error_text(err: BaseException) -> str:
    """One line: ``Type: first line of the message``."""
    lines = str(err).strip().splitlines()
    return f"{type(err).__name__}: {lines[0]}" if lines else type(err).__name__


def failure_reason(success: bool, stop_called: bool, gave_up: bool) -> str | None:
    """None on success; ``no_path`` when the agent gave up (nothing reachable left to explore),
    ``stopped_too_far`` for a STOP away from the goal, else ``max_steps``."""
    if success:
        return None
    if gave_up:
        return "no_path"
    return "stopped_too_far" if stop_called else "max_steps"


def episode_record(cfg: Config, ep: Episode, metrics: EpisodeMetrics, *, log: dict, tries: int, wall_s: float,
                   trajectory: list, collisions: int, error: str | None = None) -> dict:
    """The record of one episode try: its measures (habitat-lab's metrics), the agent's ``log``
    (model calls, give-up) and, for an episode that failed with an exception, ``error``
    (``Type: message``; success and SPL are then 0). ``log["detection"]``: the detection
    figures (agent/detection_quality.py), from which, with the measures, ``failure_cause``."""
    e = cfg.eval
    r = metrics.result(e.success_rule, e.success_distance_m, e.paper_success_distance_m)
    success = bool(r["success"]) and error is None
    reason = f"error: {error}"[:500] if error else failure_reason(success, bool(r["stop_called"]), bool(log.get("gave_up")))
    detection = log.get("detection")
    cause = failure_cause(success, bool(r["stop_called"]), r["distance_to_object"], detection,
                          e.paper_success_distance_m, gave_up=bool(log.get("gave_up")), error=error is not None)
    return {
        "episode_id": ep.episode_id,
        "scene_id": ep.scene_id,
        "object_category": ep.object_category,
        "multi_floor": is_multi_floor(ep, cfg.dataset.floor_height_m),
        "success": success,
        "spl": r["spl"] if error is None else 0.0,
        "soft_spl": r["soft_spl"] if error is None else 0.0,
        "distance_to_goal": r["distance_to_goal"],
        "distance_to_object": r["distance_to_object"],
        "geodesic_distance": r["start_distance_to_goal"],
        "dataset_geodesic_distance": ep.geodesic_distance,
        "num_steps": r["num_steps"],
        "path_length": r["path_length"],
        "stop_called": bool(r["stop_called"]),
        "collisions": collisions,
        "failure_reason": reason,
        "failure_cause": cause,  # eval/failure_causes.py (not in scripts/compare_records.py's digest)
        "detection": detection,  # agent/detection_quality.py (nor this)
        "vlm_calls": int(log.get("vlm_calls", 0)),
        "vlm_fallbacks": int(log.get("vlm_fallbacks", 0)),
        "vlm_fallback_reasons": log.get("vlm_fallback_reasons", {}),
        "vlm_log": log.get("vlm_log", []),
        "tries": tries,
        "wall_s": round(wall_s, 3),
        "trajectory": trajectory,
        "distance_to_goal_trace": r["distance_trace"],
    }


def error_record(cfg: Config, ep: Episode, message: str, tries: int) -> dict:
    """The record of an episode whose ``tries`` tries all failed before it could be measured
    (``message``: ``Type: text``): a failure with SPL 0 at its start, distances unknown."""
    metrics = EpisodeMetrics(cfg.sim.max_steps)
    start = np.asarray(ep.start_position, np.float64)
    metrics.reset(start, math.inf, math.inf)
    return episode_record(cfg, ep, metrics, log={}, tries=tries, wall_s=0.0, trajectory=[start.tolist()],
                          collisions=0, error=message)
