"""Paired differences of SR and SPL between runs of the same episodes, with bootstrap intervals.

    .venv/bin/python scripts/paired_spl.py --baseline runs/table1_v4/frontier_nearest-gt \
        runs/table1_v4/lm-gt runs/table1_v4/value-gt runs/table1_v4/oracle-gt --json results/paired_gt.json

Each run directory holds an ``episodes.jsonl`` (``objnav-jax eval`` or ``scripts/table1.py``).
Prints JSON (and writes it to ``--json``): per run, the mean of (run - baseline) over the
shared episodes and its 95 % bootstrap interval, for ``success`` and ``spl``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from objnav_jax.errors import UserError
from objnav_jax.eval.compare import paired_difference
from objnav_jax.eval.results import read_records

LEVEL = 0.95


def _records(run_dir: str) -> list[dict]:
    path = Path(run_dir) / "episodes.jsonl"
    if not path.is_file():
        raise UserError(f"{path}: no such file (a run directory of objnav-jax eval?)")
    return read_records(path)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--baseline", required=True, help="run directory of the baseline")
    p.add_argument("runs", nargs="+", help="run directories compared with the baseline")
    p.add_argument("--json", default=None, help="also write the JSON here")
    p.add_argument("--resamples", type=int, default=10_000)
    args = p.parse_args(argv)
    try:
        base = _records(args.baseline)
        out = {"baseline": args.baseline, "level": LEVEL, "resamples": args.resamples, "runs": {}}
        for run in args.runs:
            records = _records(run)
            out["runs"][run] = {
                metric: paired_difference(records, base, metric, args.resamples, LEVEL)._asdict()
                for metric in ("success", "spl")
            }
    except UserError as err:
        print(f"paired_spl: {err}", file=sys.stderr)
        return 2
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
