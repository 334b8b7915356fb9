"""The report's plots, drawn with matplotlib (no pyplot state) and returned as SVG text.

Most plots become ``<img>`` data URIs; the failure chart (bars linking to their episodes) and
the distance-to-goal traces (one ``<g id="trace-<row>">`` per episode, the chosen one
highlighted by the page) are inlined as SVG elements.
"""

from __future__ import annotations

import base64
import io

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from objnav_jax.report.stats import values

__all__ = [
    "category_intervals",
    "data_uri",
    "failure_chart",
    "paired_category_chart",
    "spl_scatter",
    "spl_vs_path_length",
    "success_vs_steps",
    "svg_text",
    "traces",
]

SUCCESS, FAILURE = "#2a9d58", "#d1495b"
TRACE_POINTS = 40  # a trace is resampled to at most this many points
_RC = {"svg.hashsalt": "objnav-jax-report", "svg.fonttype": "none", "font.size": 9}


def svg_text(fig: Figure) -> str:
    """The figure as an ``<svg>`` element (no XML prologue), deterministic ids."""
    buf = io.StringIO()
    with matplotlib.rc_context(_RC):
        fig.savefig(buf, format="svg")
    text = buf.getvalue()
    return text[text.index("<svg"):]


def data_uri(svg: str) -> str:
    return "data:image/svg+xml;base64," + base64.b64encode(svg.encode()).decode()


def _figure(w: float, h: float) -> Figure:
    return Figure(figsize=(w, h), layout="constrained")


def spl_vs_path_length(records: list[dict]) -> Figure:
    """SPL of each episode against its shortest-path length, by outcome, with the binned mean."""
    fig = _figure(5.2, 3.4)
    ax = fig.add_subplot()
    geo = values(records, "geodesic_distance")
    spl = values(records, "spl")
    ok = values(records, "success") > 0
    ax.scatter(geo[ok], spl[ok], s=8, c=SUCCESS, alpha=0.6, label="success", linewidths=0)
    ax.scatter(geo[~ok], spl[~ok], s=8, c=FAILURE, alpha=0.6, label="failure", linewidths=0)
    edges = np.linspace(geo.min(), geo.max(), 9) if len(geo) else np.array([0.0, 1.0])
    which = np.clip(np.digitize(geo, edges) - 1, 0, len(edges) - 2)
    mids = [(edges[i] + edges[i + 1]) / 2 for i in range(len(edges) - 1) if (which == i).any()]
    means = [spl[which == i].mean() for i in range(len(edges) - 1) if (which == i).any()]
    ax.plot(mids, means, "k-o", ms=3, lw=1.2, label="mean SPL per bin")
    ax.set(xlabel="shortest path length (m)", ylabel="SPL", ylim=(-0.03, 1.03))
    ax.legend(loc="upper right", fontsize=8)
    return fig


def success_vs_steps(records: list[dict]) -> Figure:
    """Left: SR had the episodes been cut after t steps. Right: steps taken, by outcome."""
    fig = _figure(7.2, 3.0)
    left, right = fig.subplots(1, 2)
    steps = values(records, "num_steps")
    ok = values(records, "success") > 0
    budget = np.arange(0, int(steps.max(initial=1)) + 1)
    sr = np.searchsorted(np.sort(steps[ok]), budget, side="right") / max(len(steps), 1)
    left.plot(budget, 100 * sr, color=SUCCESS)
    left.set(xlabel="step budget t", ylabel="SR within t steps (%)", ylim=(0, 100))
    bins = np.linspace(0, budget[-1] + 1, 26)
    right.hist([steps[ok], steps[~ok]], bins=bins, stacked=True, color=[SUCCESS, FAILURE],
               label=["success", "failure"])
    right.set(xlabel="steps taken", ylabel="episodes")
    right.legend(fontsize=8)
    return fig


def category_intervals(rows: list[dict]) -> Figure:
    """SR and SPL per group with their bootstrap intervals."""
    fig = _figure(7.2, 0.6 + 0.28 * max(len(rows), 2))
    axes = fig.subplots(1, 2, sharey=True)
    y = np.arange(len(rows))
    for ax, metric, label in zip(axes, ("sr", "spl"), ("SR (%)", "SPL (%)")):
        mean = np.array([100 * r[metric].mean for r in rows])
        err = np.array([[100 * (r[metric].mean - r[metric].low) for r in rows],
                        [100 * (r[metric].high - r[metric].mean) for r in rows]])
        ax.errorbar(mean, y, xerr=err, fmt="o", ms=4, capsize=3, color="#30638e")
        ax.set(xlabel=f"{label}, 95 % interval", xlim=(-3, 103))
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, [r["group"] for r in rows])
    axes[0].invert_yaxis()
    return fig


def failure_chart(groups: dict[str, list[str]]) -> Figure:
    """Episodes per failure reason; each bar links to ``#failure=<reason>``."""
    fig = _figure(5.2, 0.6 + 0.3 * max(len(groups), 1))
    ax = fig.add_subplot()
    names = list(groups) or ["(no failures)"]
    counts = [len(v) for v in groups.values()] or [0]
    bars = ax.barh(names, counts, color=FAILURE)
    for bar, name in zip(bars, groups):
        bar.set_url(f"#failure={name}")
    ax.bar_label(bars, padding=2, fontsize=8)
    ax.invert_yaxis()
    ax.set(xlabel="failed episodes (click a bar for its episodes)")
    return fig


def _resample(trace: list, n: int = TRACE_POINTS) -> tuple[np.ndarray, np.ndarray]:
    d = np.array([np.nan if v is None else float(v) for v in trace], np.float64)
    steps = np.arange(len(d), dtype=np.float64)
    if len(d) > n:
        keep = np.unique(np.linspace(0, len(d) - 1, n).round().astype(int))
        steps, d = steps[keep], d[keep]
    return steps, d


def traces(records: list[dict]) -> Figure:
    """Distance to goal over the steps of every episode with a trace; each line's group id is
    ``trace-<index in records>`` so that the page can highlight the chosen episode."""
    fig = _figure(5.2, 3.2)
    ax = fig.add_subplot()
    top, right = 1.0, 1.0
    for i, r in enumerate(records):
        trace = r.get("distance_to_goal_trace") or []
        if trace:
            steps, d = _resample(trace)
            line = Line2D(steps, d, color="#7a8ca0", lw=0.8, alpha=0.25, gid=f"trace-{i}")
            line.set_in_layout(False)
            line.set_clip_on(False)  # the limits hold every line: no clip path per line
            ax.add_artist(line)  # not add_line: its per-line autoscaling dominates with thousands of lines
            top, right = max(top, float(np.nanmax(d, initial=0.0))), max(right, float(steps[-1]))
    ax.set(xlabel="step", ylabel="distance to goal (m)", xlim=(0, right), ylim=(0, 1.05 * top))
    return fig


def paired_category_chart(rows: list[dict], run_names: list[str]) -> Figure:
    """Paired differences (run - baseline) of SR and SPL per category, one marker per run.
    ``rows``: {group, diffs: {run name: {"success": PairedDifference, "spl": ...}}}."""
    fig = _figure(7.2, 0.8 + 0.3 * max(len(rows), 2))
    axes = fig.subplots(1, 2, sharey=True)
    y = np.arange(len(rows), dtype=np.float64)
    offsets = np.linspace(-0.2, 0.2, len(run_names)) if len(run_names) > 1 else [0.0]
    for ax, metric, label in zip(axes, ("success", "spl"), ("SR", "SPL")):
        for off, name in zip(offsets, run_names):
            d = [row["diffs"][name][metric] for row in rows]
            mean = np.array([100 * x.mean for x in d])
            err = np.array([[100 * (x.mean - x.low) for x in d], [100 * (x.high - x.mean) for x in d]])
            ax.errorbar(mean, y + off, xerr=err, fmt="o", ms=4, capsize=3, label=name)
        ax.axvline(0, color="k", lw=0.8)
        ax.set(xlabel=f"{label} difference (points), paired 95 % interval")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, [row["group"] for row in rows])
    axes[0].invert_yaxis()
    axes[1].legend(fontsize=8, loc="lower right")
    return fig


def spl_scatter(base: np.ndarray, others: dict[str, np.ndarray], base_name: str) -> Figure:
    """Per-episode SPL of each run against the baseline's."""
    fig = _figure(4.2, 4.0)
    ax = fig.add_subplot()
    for name, spl in others.items():
        ax.scatter(base, spl, s=9, alpha=0.6, linewidths=0, label=name)
    ax.plot([0, 1], [0, 1], "k--", lw=0.8)
    ax.set(xlabel=f"SPL, {base_name}", ylabel="SPL, other run", xlim=(-0.03, 1.03), ylim=(-0.03, 1.03))
    ax.set_aspect("equal")
    ax.legend(fontsize=8)
    return fig
