"""Why a failed episode failed, as the paper's section VI analyses it, and the start-distance
difficulty bands the report crosses the causes with; and :func:`pool_detection`, the run's
detection figures (summary.json's ``detection``). Pure Python: the summary and the report read it.

:func:`failure_cause` reads per-episode facts the record already holds (stop_called, the final
distance to the goal object's surface, the ``detection`` block of
:mod:`objnav_jax.agent.detection_quality`):

* ``wrong_detection``: it stopped, and not near a goal instance it had labelled: it stopped at
  a label that is no goal (a false positive or another object);
* ``detection_offset``: it stopped within ``paper_success_distance_m + OFFSET_MARGIN_M`` of a
  goal object's surface after labelling a goal instance, yet failed: the labels lay beside the
  object, so it stopped too far;
* ``missed_detection``: no STOP (max steps, or no path left: the give-up STOP), a goal instance came into view but
  was never labelled;
* ``never_seen``: no STOP, no goal instance ever came into view (exploration);
* ``not_reached``: no STOP, a goal instance was seen and labelled but not reached in time
  (planning or collisions; outside the paper's three detection causes);
* ``error``: the episode failed with an exception;
* ``unknown``: a failure without detection figures (a record written before they were measured).
"""

from __future__ import annotations

import math
from collections import Counter

__all__ = ["BANDS", "CAUSES", "OFFSET_MARGIN_M", "band_of", "cause_table", "failure_cause", "pool_detection"]

CAUSES = ("wrong_detection", "missed_detection", "detection_offset", "never_seen", "not_reached", "error",
          "unknown")
OFFSET_MARGIN_M = 1.0  # a STOP this much beyond the success distance still counts as "near"
BANDS = ("easy", "medium", "hard")  # start geodesic distance: <= 6 m, (6, 8] m, > 8 m


def band_of(geodesic_m: float | None) -> str:
    """Difficulty band of a start geodesic distance (metres): easy (1-6 m; shorter ones too),
    medium (6-8 m), hard (> 8 m); 'unknown' when missing or not finite."""
    if geodesic_m is None or not math.isfinite(float(geodesic_m)):
        return "unknown"
    g = float(geodesic_m)
    return "easy" if g <= 6.0 else "medium" if g <= 8.0 else "hard"


def failure_cause(success: bool, stop_called: bool, distance_to_object: float | None, detection: dict | None,
                  paper_success_distance_m: float, *, gave_up: bool = False, error: bool = False) -> str | None:
    """None for a success, else one of CAUSES (module docstring); distance_to_object in metres,
    ``detection``: the record's block (goal_instances_in_view / goal_instances_labelled),
    ``gave_up``: the agent stopped because nothing reachable was left (a STOP that is no claim
    to have found the goal: it counts as no STOP)."""
    if success:
        return None
    if error:
        return "error"
    if not detection:
        return "unknown"
    labelled = int(detection["goal_instances_labelled"]) > 0
    if stop_called and not gave_up:
        d = math.inf if distance_to_object is None else float(distance_to_object)
        near = d <= paper_success_distance_m + OFFSET_MARGIN_M
        return "detection_offset" if labelled and near else "wrong_detection"
    if int(detection["goal_instances_in_view"]) == 0:
        return "never_seen"
    return "not_reached" if labelled else "missed_detection"


def cause_table(records: list[dict]) -> dict:
    """{'counts': {cause: n}, 'by_band': {band: {cause: n}}, 'band_episodes': {band: n}} over
    the records (bands of their ``geodesic_distance``; failures only in the cause counts)."""
    counts: Counter = Counter()
    by_band: dict[str, Counter] = {}
    band_n: Counter = Counter()
    for r in records:
        band = band_of(r.get("geodesic_distance"))
        band_n[band] += 1
        cause = r.get("failure_cause")
        if cause is not None:
            counts[cause] += 1
            by_band.setdefault(band, Counter())[cause] += 1
    order = [b for b in (*BANDS, "unknown") if b in band_n]
    return {
        "counts": {c: counts[c] for c in CAUSES if counts[c]},
        "by_band": {b: {c: by_band.get(b, Counter())[c] for c in CAUSES if counts[c]} for b in order},
        "band_episodes": {b: band_n[b] for b in order},
    }


def pool_detection(blocks: list[dict]) -> dict:
    """summary.json's ``detection`` block from the records' blocks (those without one are
    skipped): instance_recall = sum labelled / sum in view (pooled over instances of all
    episodes), frame_false_positive_rate = sum false-positive frames / sum goal-label frames
    (pooled over frames); None when the denominator is 0."""
    blocks = [b for b in blocks if b]
    n_view = sum(int(b["goal_instances_in_view"]) for b in blocks)
    n_lab = sum(int(b["goal_instances_labelled"]) for b in blocks)
    n_frames = sum(int(b["goal_label_frames"]) for b in blocks)
    n_fp = sum(int(b["false_positive_frames"]) for b in blocks)
    return {
        "episodes": len(blocks),
        "goal_instances_in_view": n_view,
        "goal_instances_labelled": n_lab,
        "instance_recall": n_lab / n_view if n_view else None,
        "goal_label_frames": n_frames,
        "false_positive_frames": n_fp,
        "frame_false_positive_rate": n_fp / n_frames if n_frames else None,
    }
