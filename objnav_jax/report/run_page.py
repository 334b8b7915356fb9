"""The report of one run: summary, per category / scene intervals, failures, plots and the
episode table (rows and episode views filled by ``assets/report.js`` from embedded JSON)."""

from __future__ import annotations

import math
from html import escape

import numpy as np

from objnav_jax.eval.failure_causes import cause_table, pool_detection
from objnav_jax.eval.results import episode_key
from objnav_jax.eval.summary import failure_key
from objnav_jax.report import plots
from objnav_jax.report.html import details, fmt, fmt_interval, json_script, media_uri, page, table
from objnav_jax.report.load import Run
from objnav_jax.report.stats import bootstrap_interval, failure_groups, group_rows, rates, values

__all__ = ["episode_rows", "run_report"]

_STAT_COLUMNS = ("calls", "requests", "batches", "mean_batch_size", "queue_wait_ms", "model_time_s",
                 "timeouts", "no_replies", "errors")


def _trajectory(points: list) -> list[list[float]]:
    """Top-down (x, z) positions to the cm, consecutive repeats (turns) and non-finite ones dropped."""
    p = np.asarray(points or [], np.float64).reshape(-1, 3)[:, [0, 2]].round(2)
    p = p[np.isfinite(p).all(axis=1)]
    keep = np.ones(len(p), bool)
    keep[1:] = (p[1:] != p[:-1]).any(axis=1)
    return p[keep].tolist()


def _num(value: object) -> float | None:
    """A finite number, else None (the page's JSON holds no NaN)."""
    return float(value) if value is not None and math.isfinite(float(value)) else None


def episode_rows(run: Run) -> list[dict]:
    """The episode table's data, one compact dict per record, in record order."""
    rows = []
    for i, r in enumerate(run.records):
        key = episode_key(r)
        rows.append({
            "i": i, "key": key, "ep": str(r["episode_id"]), "scene": r["scene_id"], "cat": r["object_category"],
            "ok": bool(r["success"]), "spl": _num(r["spl"]), "soft": _num(r["soft_spl"]),
            "dtg": _num(r["distance_to_goal"]), "geo": _num(r["geodesic_distance"]), "steps": r["num_steps"],
            "path": _num(r["path_length"]),
            "coll": r.get("collisions"), "fail": "" if r["success"] else failure_key(r["failure_reason"]),
            "reason": r["failure_reason"] or "", "cause": r.get("failure_cause") or "",
            "trace": bool(r.get("distance_to_goal_trace")), "traj": _trajectory(r.get("trajectory")),
            "vlm": r.get("vlm_log") or [],
            "media": {ext: media_uri(path) for ext, path in run.media.get(key, {}).items()},
        })
    return rows


def _model_stats(stats: dict) -> str:
    rows, notes = [], []
    for name, s in stats.items():
        if not isinstance(s, dict):
            notes.append(f"{escape(name)}: {escape(fmt(s))}")
            continue
        cells = []
        for col in _STAT_COLUMNS:
            v = s.get(col)
            if isinstance(v, dict):  # queue wait: mean / p50 / p95 / max
                v = " / ".join(fmt(x, 1) for x in v.values())
            cells.append(escape(fmt(v)))
        rows.append([escape(name)] + cells)
    heads = ["endpoint", *(c.replace("_", " ") for c in _STAT_COLUMNS)]
    heads[5] = "queue wait ms (mean / p50 / p95 / max)"
    return (table(heads, rows) if rows else "") + (f"<p>{'; '.join(notes)}</p>" if notes else "")


def _summary(run: Run) -> str:
    r, s = rates(run.records), run.summary
    sr = bootstrap_interval(values(run.records, "success"))
    spl = bootstrap_interval(values(run.records, "spl"))
    speed = s.get("run_env_steps_per_s") or s.get("env_steps_per_s")
    cards = [("episodes", str(r["episodes"])), ("SR (%)", fmt_interval(sr)), ("SPL (%)", fmt_interval(spl)),
             ("SoftSPL", fmt(r["soft_spl"])), ("distance to goal (m)", fmt(r["distance_to_goal"])),
             ("env-steps/s", fmt(speed, 1)), ("wall (s)", fmt(s.get("wall_s"), 1))]
    html = "<div class=cards>" + "".join(f"<div class=card><b>{v}</b><span>{escape(k)}</span></div>"
                                          for k, v in cards) + "</div>"
    notes = ["Intervals: bootstrap 95 %, episodes resampled with replacement."]
    identity = s.get("identity") or {}
    if identity.get("code_version"):
        notes.append(f"Code version {escape(identity['code_version'])}, dataset sha256 "
                     f"{escape(str(identity.get('dataset_sha256', '?'))[:12])}.")
    if s.get("terminated"):
        notes.append("<b>The run was terminated early</b>: only the finished episodes are shown.")
    html += f"<p class=note>{' '.join(notes)}</p>"
    if run.config_text:
        html += details("resolved config (config.yaml)", f"<pre>{escape(run.config_text)}</pre>")
    if s.get("model_stats"):
        html += details("model server statistics", _model_stats(s["model_stats"]))
    if not s:
        html += "<p class=note>No summary.json in the run folder: speed and model statistics unknown.</p>"
    return html


def _group_table(rows: list[dict], name: str) -> str:
    return table([name, "episodes", "SR (%) [95 %]", "SPL (%) [95 %]"],
                 ([escape(g["group"]), g["episodes"], fmt_interval(g["sr"]), fmt_interval(g["spl"])] for g in rows))


def _failures(run: Run) -> str:
    groups = failure_groups(run.records)
    if not groups:
        return "<p>No failed episodes.</p>"
    links = " · ".join(f"<a href='#failure={escape(k)}'>{escape(k)} ({len(v)})</a>" for k, v in groups.items())
    return f"<div class=plot>{plots.svg_text(plots.failure_chart(groups))}</div><p>Episodes: {links}</p>"


def _causes(run: Run) -> str:
    """The failed episodes' causes x start-distance bands (eval/failure_causes.py) and the
    detection figures against the ground truth, from the records."""
    t = cause_table(run.records)
    det = pool_detection([r.get("detection") for r in run.records])
    html = ""
    if t["counts"]:
        bands = list(t["by_band"])
        heads = ["cause", *(f"{b} ({t['band_episodes'][b]} episodes)" for b in bands), "all"]
        rows = ([escape(c), *(t["by_band"][b][c] for b in bands), n] for c, n in t["counts"].items())
        html += table(heads, rows, cls="causes")
        html += ("<p class=note>Bands of the start geodesic distance: easy &le; 6 m, medium 6&ndash;8 m, "
                 "hard &gt; 8 m. Causes as in the paper's section VI (docs/agent-eval.md).</p>")
    else:
        html += "<p>No failure causes recorded.</p>"
    if det["episodes"]:
        html += (f"<p>Detection against the ground truth: instance recall {fmt(det['instance_recall'])} "
                 f"({det['goal_instances_labelled']} of {det['goal_instances_in_view']} goal instances in view "
                 f"labelled), frame false-positive rate {fmt(det['frame_false_positive_rate'])} "
                 f"({det['false_positive_frames']} of {det['goal_label_frames']} goal-label frames).</p>")
    return html


def _img(fig, alt: str) -> str:
    return f"<img class=plot src='{plots.data_uri(plots.svg_text(fig))}' alt='{escape(alt)}'>"


def _episodes(run: Run) -> str:
    rows = episode_rows(run)
    filters = "".join(
        f"<label>{label} <select data-filter={key}><option value=''>all</option></select></label>"
        for key, label in (("cat", "category"), ("scene", "scene"), ("outcome", "outcome"), ("fail", "failure"))
    )
    heads = [("i", "#"), ("scene", "scene"), ("ep", "episode"), ("cat", "category"), ("ok", "success"),
             ("spl", "SPL"), ("soft", "SoftSPL"), ("dtg", "DTG (m)"), ("geo", "shortest (m)"),
             ("steps", "steps"), ("path", "path (m)"), ("coll", "collisions"), ("fail", "failure")]
    head = "".join(f"<th data-key={k}>{escape(t)}</th>" for k, t in heads)
    trace = plots.svg_text(plots.traces(run.records))
    return (
        f"<div class=filters>{filters} <span id=shown></span></div>"
        "<div class=episodes><div class=scroll>"
        f"<table id=episode-table><thead><tr>{head}</tr></thead><tbody></tbody></table></div>"
        "<aside id=episode-view><div id=episode-body><p class=note>Click an episode to open it.</p></div>"
        "<h4>Distance to goal (the chosen episode highlighted)</h4>"
        f"<div class='plot traces'>{trace}</div></aside></div>"
        + json_script("episodes-data", rows)
    )


def run_report(run: Run) -> str:
    """The HTML page of ``run``."""
    recs = run.records
    cats = group_rows(recs, lambda r: r["object_category"])
    scenes = group_rows(recs, lambda r: r["scene_id"])
    body = [
        f"<h1>objnav-jax report: {escape(run.label)}</h1>",
        f"<p class=note>{escape(str(run.path))} · {len(recs)} episodes</p>",
        "<h2 id=summary>Summary</h2>", _summary(run),
        "<h2 id=categories>Per category</h2>", _img(plots.category_intervals(cats), "SR and SPL per category"),
        _group_table(cats, "category"),
        "<h2 id=scenes>Per scene</h2>", details(f"{len(scenes)} scenes", _group_table(scenes, "scene")),
        "<h2 id=failures>Failure reasons</h2>", _failures(run),
        "<h2 id=causes>Failure causes by difficulty</h2>", _causes(run),
        "<h2 id=plots>Plots</h2><div class=row>",
        _img(plots.spl_vs_path_length(recs), "SPL against shortest path length"),
        _img(plots.success_vs_steps(recs), "success against steps"), "</div>",
        "<h2 id=episodes>Episodes</h2>", _episodes(run),
    ]
    return page(f"objnav-jax report: {run.name}", "".join(body))
