"""HTML reports of evaluation runs: ``objnav-jax report RUN_DIR`` (one run) and
``objnav-jax report RUN_A RUN_B ... --out FILE`` (runs of the same episodes side by side).

A report is one self-contained HTML file: styles, script, plots (matplotlib SVG) and the run's
pictures are inlined, nothing is fetched at view time. Bad input raises UserError before any
file is written; the file is replaced atomically.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

from objnav_jax.errors import UserError

__all__ = ["REPORT_FILE", "write_report", "write_report_or_warn"]

REPORT_FILE = "report.html"
log = logging.getLogger(__name__)


def write_report(run_dirs: list[str | Path], out: str | Path | None = None) -> Path:
    """Write the report of one run (default ``RUN_DIR/report.html``) or the comparison of
    several (``out`` required); returns the path written."""
    from objnav_jax.report.compare import compare_report
    from objnav_jax.report.load import load_run
    from objnav_jax.report.run_page import run_report

    if not run_dirs:
        raise UserError("report: name at least one run folder")
    if len(run_dirs) > 1 and out is None:
        raise UserError("report: comparing runs needs --out FILE")
    runs = [load_run(d) for d in run_dirs]
    if len({run.name for run in runs}) < len(runs):  # runs/a/lm and runs/b/lm: name them by path
        for run in runs:
            run.name = str(run.path)
    html = run_report(runs[0]) if len(runs) == 1 else compare_report(runs)
    out = Path(out) if out is not None else runs[0].path / REPORT_FILE
    if out.is_dir():
        raise UserError(f"--out {out}: a folder, expected a file path")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(html, encoding="utf-8")
    os.replace(tmp, out)
    return out


def write_report_or_warn(run_dir: str | Path) -> Path | None:
    """The end-of-eval hook: ``run_dir/report.html``, or a logged warning (never an exception:
    a report must not cost a run its results)."""
    try:
        return write_report([run_dir])
    except Exception as err:  # noqa: BLE001 - any failure here only loses the report
        log.warning("report of %s not written: %s: %s", run_dir, type(err).__name__, err)
        return None
