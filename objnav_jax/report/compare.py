"""The comparison page of runs over the same episodes: the first run is the baseline; paired
differences (run - baseline) of SR and SPL with bootstrap intervals (objnav_jax.eval.compare,
as scripts/paired_spl.py computes them), per category, and the episodes where runs disagree most."""

from __future__ import annotations

from html import escape

import numpy as np

from objnav_jax.eval.compare import PairedDifference, paired_difference
from objnav_jax.eval.results import episode_key
from objnav_jax.eval.summary import failure_key
from objnav_jax.report import plots
from objnav_jax.report.html import fmt, fmt_interval, media_uri, page, table
from objnav_jax.report.load import Run, check_same_episodes
from objnav_jax.report.stats import Interval, bootstrap_interval, failure_groups, rates, values

__all__ = ["DISAGREEMENTS", "compare_report", "disagreements", "paired_rows"]

DISAGREEMENTS = 25  # episodes shown side by side
RESAMPLES = 10_000  # as scripts/paired_spl.py


def _iv(d: PairedDifference) -> Interval:
    return Interval(d.mean, d.low, d.high)


def paired_rows(runs: list[Run], resamples: int = RESAMPLES) -> list[dict]:
    """Rows {group, episodes, diffs: {run name: {"success", "spl": PairedDifference}}}: all
    episodes first, then each category of the baseline."""
    base = runs[0].records
    groups = [("all episodes", None)] + [(c, c) for c in sorted({r["object_category"] for r in base})]
    rows = []
    for name, cat in groups:
        keys = {episode_key(r) for r in base if cat is None or r["object_category"] == cat}
        subset = [[r for r in run.records if episode_key(r) in keys] for run in runs]
        rows.append({
            "group": name, "episodes": len(keys),
            "diffs": {run.name: {m: paired_difference(sub, subset[0], m, resamples) for m in ("success", "spl")}
                      for run, sub in zip(runs[1:], subset[1:])},
        })
    return rows


def disagreements(runs: list[Run], top: int = DISAGREEMENTS) -> list[str]:
    """Episode keys by how far the runs' outcomes lie apart (range of SPL plus range of
    success), the widest first; ties by key."""
    by_key = [{episode_key(r): r for r in run.records} for run in runs]

    def spread(key: str) -> float:
        spl = [float(b[key]["spl"] or 0.0) for b in by_key]
        ok = [float(b[key]["success"]) for b in by_key]
        return max(spl) - min(spl) + max(ok) - min(ok)

    keys = sorted(by_key[0], key=lambda k: (-spread(k), k))
    return [k for k in keys if spread(k) > 0][:top]


def _runs_table(runs: list[Run]) -> str:
    rows = []
    for run in runs:
        r = rates(run.records)
        fails = ", ".join(f"{k} {len(v)}" for k, v in failure_groups(run.records).items()) or "-"
        rows.append([escape(run.label), r["episodes"], fmt_interval(bootstrap_interval(values(run.records, "success"))),
                     fmt_interval(bootstrap_interval(values(run.records, "spl"))), fmt(r["soft_spl"]), escape(fails)])
    return table(["run", "episodes", "SR (%) [95 %]", "SPL (%) [95 %]", "SoftSPL", "failures"], rows)


def _paired_table(rows: list[dict], others: list[Run]) -> str:
    heads = ["group", "episodes"]
    for run in others:
        heads += [f"ΔSR {run.name} (points)", f"ΔSPL {run.name} (points)"]
    cells = []
    for row in rows:
        c = [escape(row["group"]), row["episodes"]]
        for run in others:
            d = row["diffs"][run.name]
            c += [fmt_interval(_iv(d["success"]), signed=True), fmt_interval(_iv(d["spl"]), signed=True)]
        cells.append(c)
    return table(heads, cells)


def _outcome(r: dict, media: dict) -> str:
    mark = "<span class=ok>✓</span>" if r["success"] else f"<span class=bad>✗ {escape(failure_key(r['failure_reason']))}</span>"
    html = f"{mark} SPL {fmt(r['spl'])}, {r['num_steps']} steps"
    if "png" in media:
        html += f"<br><img class=thumb width=220 alt='map' src='{media_uri(media['png'])}'>"
    return html


def _side_by_side(runs: list[Run], keys: list[str]) -> str:
    by_key = [{episode_key(r): r for r in run.records} for run in runs]
    rows = []
    for key in keys:
        first = by_key[0][key]
        rows.append([escape(key), escape(first["object_category"]), fmt(first["geodesic_distance"], 2)]
                    + [_outcome(b[key], run.media.get(key, {})) for run, b in zip(runs, by_key)])
    return table(["episode", "category", "shortest (m)"] + [run.name for run in runs], rows, numeric_from=2)


def compare_report(runs: list[Run], resamples: int = RESAMPLES) -> str:
    """The HTML page comparing ``runs`` (two or more) over the same episodes."""
    check_same_episodes(runs)
    base, others = runs[0], runs[1:]
    rows = paired_rows(runs, resamples)
    keys = disagreements(runs)
    spl = {run.name: np.array([float(r["spl"] or 0.0) for r in sorted(run.records, key=episode_key)]) for run in runs}
    chart = plots.paired_category_chart(rows, [run.name for run in others])
    scatter = plots.spl_scatter(spl[base.name], {run.name: spl[run.name] for run in others}, base.name)
    body = [
        f"<h1>objnav-jax comparison: {' vs '.join(escape(r.name) for r in runs)}</h1>",
        (f"<p class=note>{len(base.records)} episodes in every run; baseline {escape(base.label)}. Paired"
         f" differences are run minus baseline over the same episodes, with bootstrap 95 % intervals ({resamples}"
         " resamples of the episodes, the pairing kept).</p>"),
        "<h2>Runs</h2>", _runs_table(runs),
        "<h2>Paired differences</h2>", _paired_table(rows, others),
        "<div class=row>",
        f"<img class=plot src='{plots.data_uri(plots.svg_text(chart))}' alt='paired differences per category'>",
        f"<img class=plot src='{plots.data_uri(plots.svg_text(scatter))}' alt='SPL per episode'>", "</div>",
        (f"<h2>Where the runs disagree most</h2><p class=note>The {len(keys)} episodes whose SPL and success"
         " lie furthest apart across the runs.</p>"), _side_by_side(runs, keys),
    ]
    return page("objnav-jax comparison", "".join(body))
