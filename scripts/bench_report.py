"""Speed and size of the HTML report of a large run (issue 17: under 5 s and 20 MB at 2,000 episodes).

    .venv/bin/python scripts/bench_report.py --json results/bench_report.json [--episodes 2000]

Writes a synthetic run of ``--episodes`` records made from real ones (``--template``: a run's
episodes.jsonl, by default the nine Table I records of tests/report/fixtures/) into a temporary
folder, then times ``objnav_jax.report.write_report`` on it (loading, statistics, plots, HTML,
the file written; the best and the median of ``--repeats``), then the whole ``objnav-jax report``
command in a fresh interpreter (imports included), and reports the file's size. When
chromium is installed it also opens the page headless and times the load, a category filter
and a sort of the episode table. The load average is reported: the machine may be shared.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from objnav_jax.report import write_report
from objnav_jax.report.synthetic import synthetic_records, write_synthetic_run

TEMPLATE = Path(__file__).resolve().parents[1] / "tests" / "report" / "fixtures" / "episodes.jsonl"
LIMIT_S, LIMIT_MB = 5.0, 20.0

_TIMED = """(async () => {
  const t0 = performance.now();
  const sel = document.querySelector("select[data-filter=cat]");
  sel.value = sel.options[1].value; sel.dispatchEvent(new Event("change"));
  const t1 = performance.now();
  document.querySelector("#episode-table th[data-key=spl]").click();
  const t2 = performance.now();
  await new Promise((ok) => requestAnimationFrame(() => setTimeout(ok)));
  return {filter_ms: t1 - t0, sort_ms: t2 - t1,
          load_ms: performance.getEntriesByType("navigation")[0].loadEventEnd,
          rows: document.querySelectorAll("#episode-table tbody tr").length};
})()"""


def browser_timings(html: Path) -> dict | None:
    """Load / filter / sort times in headless chromium, or None without chromium or aiohttp."""
    try:
        from tests.report.browser import chromium, open_page
    except ImportError:  # aiohttp comes with the ray extra
        return None

    if chromium() is None:
        return None
    out: dict = {}

    async def work(page) -> None:
        out.update(await page.evaluate(_TIMED))
        out["console_errors"] = len(page.errors)

    asyncio.run(asyncio.wait_for(open_page(html.as_uri(), work), 300))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", default=None, help="also write the JSON here")
    p.add_argument("--episodes", type=int, default=2000)
    p.add_argument("--template", default=str(TEMPLATE), help="episodes.jsonl whose records are copied")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--no-browser", action="store_true")
    args = p.parse_args(argv)
    templates = [json.loads(x) for x in Path(args.template).read_text().splitlines() if x.strip()]
    with tempfile.TemporaryDirectory() as tmp:
        run = write_synthetic_run(Path(tmp) / "run", synthetic_records(templates, args.episodes, seed=0))
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            html = write_report([run])
            times.append(time.perf_counter() - t0)
        size_mb = html.stat().st_size / 1e6
        t0 = time.perf_counter()  # the whole command: interpreter, imports, report
        subprocess.run([sys.executable, "-m", "objnav_jax", "report", str(run), "--out", str(html)],
                       check=True, capture_output=True)
        cli_s = time.perf_counter() - t0
        result = {
            "episodes": args.episodes,
            "template": os.path.relpath(args.template),
            "episodes_jsonl_mb": round((run / "episodes.jsonl").stat().st_size / 1e6, 2),
            "render_s_best": round(min(times), 3),
            "render_s_median": round(statistics.median(times), 3),
            "cli_s": round(cli_s, 3),
            "report_mb": round(size_mb, 2),
            "limits": {"render_s": LIMIT_S, "report_mb": LIMIT_MB},
            "ok": max(*times, cli_s) < LIMIT_S and size_mb < LIMIT_MB,
            "browser": None if args.no_browser else browser_timings(html),
            "load_avg_1min": round(os.getloadavg()[0], 2),
            "cpus": os.cpu_count(),
        }
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(text + "\n")
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
