"""Aggregate episode records into ``summary.json`` and ``summary.md``.

A record is one line of ``episodes.jsonl`` (see :mod:`objnav_jax.eval.runner`). Rates are
fractions in [0, 1]; distances are metres; ``env_steps`` counts actions taken by all episodes.
"""

from __future__ import annotations

import json
import math
from collections import Counter, defaultdict
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from objnav_jax.config import Config, config_to_dict
from objnav_jax.eval.failure_causes import cause_table, pool_detection
from objnav_jax.eval.results import finite_or_null

__all__ = ["SUMMARY_JSON", "SUMMARY_MD", "failure_key", "finish_run", "summarize", "summary_markdown", "write_summary"]

SUMMARY_JSON = "summary.json"
SUMMARY_MD = "summary.md"


def failure_key(reason: str | None) -> str:
    """The failure_reasons bucket of a record: 'success', 'max_steps', ..., or 'error'."""
    if reason is None:
        return "success"
    return "error" if reason.startswith("error") else reason


def _mean(values: Iterable[float | None]) -> float | None:
    vals = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return sum(vals) / len(vals) if vals else None


def _rates(records: list[dict]) -> dict[str, Any]:
    n = len(records)
    return {
        "episodes": n,
        "success_rate": sum(bool(r["success"]) for r in records) / n if n else None,
        "spl": sum(float(r["spl"] or 0.0) for r in records) / n if n else None,
        "soft_spl": sum(float(r["soft_spl"] or 0.0) for r in records) / n if n else None,
        "distance_to_goal": _mean(r.get("distance_to_goal") for r in records),
    }


def summarize(
    records: list[dict],
    cfg: Config,
    *,
    wall_s: float | None = None,
    model_stats: dict | None = None,
) -> dict:
    """Summary of finished episodes.

    SR, SPL and SoftSPL average over every episode (an errored one counts as a failure with
    SPL 0, as habitat-lab counts it); distance_to_goal averages the finite values. ``wall_s``
    is the run's wall time (default: the sum of the records' wall_s).
    """
    summary = _rates(records)
    per_cat: dict[str, list[dict]] = defaultdict(list)
    for r in records:
        per_cat[r["object_category"]].append(r)
    summary["per_category"] = {c: _rates(rs) for c, rs in sorted(per_cat.items())}
    summary["failure_reasons"] = dict(sorted(Counter(failure_key(r["failure_reason"]) for r in records).items()))
    # detection against the ground truth (pooled: instances over all episodes, frames over all
    # episodes) and the failed episodes' causes by start-distance band (eval/failure_causes.py)
    summary["detection"] = pool_detection([r.get("detection") for r in records])
    summary["failure_causes"] = cause_table(records)
    # the paper's method is single-floor: report its setting apart from episodes across floors
    multi = [r for r in records if r.get("multi_floor")]
    summary["multi_floor_episodes"] = len(multi)
    if multi:
        summary["single_floor"] = _rates([r for r in records if not r.get("multi_floor")])
        summary["multi_floor"] = _rates(multi)
    env_steps = int(sum(int(r["num_steps"]) for r in records))
    if wall_s is None:
        wall_s = float(sum(float(r.get("wall_s") or 0.0) for r in records))
    summary["env_steps"] = env_steps
    summary["wall_s"] = round(float(wall_s), 3)
    summary["env_steps_per_s"] = env_steps / wall_s if wall_s > 0 else None
    summary["vlm_calls"] = int(sum(int(r.get("vlm_calls") or 0) for r in records))
    summary["vlm_fallbacks"] = int(sum(int(r.get("vlm_fallbacks") or 0) for r in records))
    if model_stats:
        summary["model_stats"] = model_stats
    summary["config"] = config_to_dict(cfg)
    return summary


def _fmt(value: Any, pct: bool = False) -> str:
    if value is None:
        return "-"
    if pct:
        return f"{100.0 * value:.1f}"
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)


def summary_markdown(summary: dict) -> str:
    """The summary as markdown tables (overall, per category, failure reasons)."""
    cfg = summary.get("config", {})
    agent, det = cfg.get("agent", {}), cfg.get("detection", {})
    selector = (summary.get("selector") or {}).get("label") or agent.get("selector", "?")
    lines = [
        f"# Evaluation: selector `{selector}`, detection `{det.get('mode', '?')}`",
        "",
        "| episodes | SR (%) | SPL | SoftSPL | distance to goal (m) | env steps | wall (s) | env steps/s |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        "| {} | {} | {} | {} | {} | {} | {} | {} |".format(
            summary["episodes"],
            _fmt(summary["success_rate"], pct=True),
            _fmt(summary["spl"]),
            _fmt(summary["soft_spl"]),
            _fmt(summary["distance_to_goal"]),
            summary["env_steps"],
            _fmt(summary["wall_s"]),
            _fmt(summary["env_steps_per_s"]),
        ),
        "",
        "| category | episodes | SR (%) | SPL | SoftSPL |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for cat, s in summary["per_category"].items():
        lines.append(
            f"| {cat} | {s['episodes']} | {_fmt(s['success_rate'], pct=True)} | {_fmt(s['spl'])} | {_fmt(s['soft_spl'])} |"
        )
    lines += ["", "| outcome | episodes |", "| --- | ---: |"]
    lines += [f"| {k} | {v} |" for k, v in summary["failure_reasons"].items()]
    lines += _detection_lines(summary)
    if summary.get("vlm_calls"):
        lines += ["", f"VLM calls: {summary['vlm_calls']}, fallbacks: {summary['vlm_fallbacks']}"]
    return "\n".join(lines) + "\n"


def _detection_lines(summary: dict) -> list[str]:
    """Markdown of the detection block and of the failure causes x start-distance bands."""
    det, causes = summary.get("detection") or {}, summary.get("failure_causes") or {}
    lines = []
    if det.get("episodes"):
        lines += ["", "| detection vs ground truth | value |", "| --- | ---: |",
                  f"| goal instances in view | {det['goal_instances_in_view']} |",
                  f"| instance recall | {_fmt(det['instance_recall'])} |",
                  f"| goal-label frames | {det['goal_label_frames']} |",
                  f"| frame false-positive rate | {_fmt(det['frame_false_positive_rate'])} |"]
    if causes.get("counts"):
        bands = list(causes["by_band"])
        lines += ["", "| failure cause | " + " | ".join(f"{b} ({causes['band_episodes'][b]} ep.)" for b in bands)
                  + " | all |", "| --- |" + " ---: |" * (len(bands) + 1)]
        for cause, n in causes["counts"].items():
            lines.append(f"| {cause} | " + " | ".join(str(causes["by_band"][b][cause]) for b in bands) + f" | {n} |")
    return lines


def write_summary(out_dir: str | Path, summary: dict) -> None:
    """Write ``out_dir/summary.json`` (strict JSON, non-finite floats as null) and ``summary.md``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / SUMMARY_JSON).write_text(json.dumps(finite_or_null(summary), indent=2) + "\n")
    (out_dir / SUMMARY_MD).write_text(summary_markdown(summary))


def finish_run(out_dir: str | Path, records: list[dict], cfg: Config, *, wall_s: float, env_steps: int,
               model_stats: dict | None, identity: dict, terminated: bool, **extra: Any) -> dict:
    """The summary of a run (local or Ray: ``extra`` adds sections such as ``ray``), written
    to ``out_dir``; returns it."""
    summary = summarize(records, cfg, wall_s=wall_s, model_stats=model_stats)
    summary["run_env_steps"] = env_steps
    summary["run_env_steps_per_s"] = env_steps / wall_s if wall_s > 0 else None
    summary |= extra
    summary["selector"] = identity.get("selector")  # label, version, args
    summary["identity"] = identity
    summary["terminated"] = terminated
    write_summary(out_dir, summary)
    return summary

