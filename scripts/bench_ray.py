"""Throughput of ``objnav-jax eval --ray`` against the number of workers, beside the single-process run.

Each configuration runs as a fresh ``python -m objnav_jax eval`` process (its own in-process
Ray cluster for ``--ray``) on the same dataset, after one untimed warm-up run that fills the
persistent JAX compilation cache, so the figures show warm starts. Reported per run:

* ``wall_s``: process start to exit (imports, cluster start, workers, compile-cache loads, episodes);
* ``episodes_per_hour`` and ``env_steps_per_s`` over ``wall_s``;
* ``steady_*``: the same between the first and the last finished episode (startup left out;
  approximate, as episodes finishing in that window started a little before it).

Usage: ``python scripts/bench_ray.py --json results/bench_ray.json [--workers 1 2] [--envs 4] [--per-scene 8]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from objnav_jax.eval.results import read_records

REPO = Path(__file__).resolve().parents[1]


def _overrides(args: argparse.Namespace) -> list[str]:
    return [
        f"agent.selector={args.selector}",
        f"map.size_cells={args.map_cells}",
        f"sim.max_steps={args.max_steps}",
        f"dataset.num_scenes={args.scenes}",
        f"dataset.episodes_per_scene={args.per_scene}",
        f"dataset.seed={args.seed}",
        "eval.num_pictures=0",
        "eval.progress=false",
    ]


def _run(args: argparse.Namespace, out: Path, overrides: list[str], ray: bool) -> dict:
    """One timed evaluation process; arrival times of records from polling episodes.jsonl."""
    cmd = [sys.executable, "-m", "objnav_jax", "eval", "--config", args.config, "--out", str(out)]
    cmd += [a for o in overrides for a in ("--set", o)] + (["--ray"] if ray else [])
    env = {**os.environ, **_jax_cache_env()}
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    arrivals: list[float] = []
    path = out / "episodes.jsonl"
    while proc.poll() is None:
        n = len(read_records(path)) if path.exists() else 0
        arrivals += [time.perf_counter() - t0] * (n - len(arrivals))
        time.sleep(0.2)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr.read()[-3000:]}")
    records = read_records(path)
    arrivals += [wall] * (len(records) - len(arrivals))
    steps = sum(int(r["num_steps"]) for r in records)
    window = arrivals[-1] - arrivals[0] if len(arrivals) > 1 else 0.0
    summary = json.loads((out / "summary.json").read_text())
    late_steps = steps - int(records[0]["num_steps"]) if records else 0  # the file is in arrival order
    return {
        "episodes": len(records),
        "env_steps": steps,
        "successes": sum(bool(r["success"]) for r in records),
        "wall_s": round(wall, 2),
        "first_episode_s": round(arrivals[0], 2) if arrivals else None,
        "episodes_per_hour": round(3600.0 * len(records) / wall, 1),
        "env_steps_per_s": round(steps / wall, 2),
        "steady_episodes_per_hour": round(3600.0 * (len(records) - 1) / window, 1) if window > 0 else None,
        "steady_env_steps_per_s": round(late_steps / window, 2) if window > 0 else None,
        "workers": summary.get("ray", {}).get("workers"),
    }


def _jax_cache_env() -> dict[str, str]:
    return {
        "JAX_COMPILATION_CACHE_DIR": str(REPO / "data" / "cache" / "jax-bench"),
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
        "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "-1",
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", required=True, help="write the results here")
    ap.add_argument("--config", default="configs/procedural.yaml")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--envs", type=int, default=4, help="environments per worker (and of the single process)")
    ap.add_argument("--selector", default="nearest")
    ap.add_argument("--map-cells", type=int, default=240)
    ap.add_argument("--max-steps", type=int, default=100)
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--per-scene", type=int, default=8)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()

    base = _overrides(args)
    single = base + [f"sim.num_envs={args.envs}"]
    runs = [("single process", 0, single, False)] + [
        (
            f"ray, {w} worker{'s' if w > 1 else ''}",
            w,
            base + [f"ray.num_workers={w}", f"ray.envs_per_worker={args.envs}"],
            True,
        )
        for w in args.workers
    ]
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_ray") as tmp:
        _run(args, Path(tmp) / "warmup", single, ray=False)  # fills the compilation cache
        for i, (label, workers, overrides, ray) in enumerate(runs):
            print(f"running: {label}", file=sys.stderr, flush=True)
            res = _run(args, Path(tmp) / f"run{i}", overrides, ray)
            results.append(
                {"run": label, "workers": workers, "envs_total": args.envs * max(workers, 1), **res}
            )
    report = {
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "load_avg_1m": os.getloadavg()[0],
        },
        "overrides": base,
        "envs_per_process": args.envs,
        "runs": results,
    }
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    print(
        "| run | envs | episodes | wall (s) | episodes/h | env steps/s | first episode (s) "
        "| steady episodes/h | steady env steps/s |"
    )
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in results:
        print(
            f"| {r['run']} | {r['envs_total']} | {r['episodes']} | {r['wall_s']} | {r['episodes_per_hour']} | "
            f"{r['env_steps_per_s']} | {r['first_episode_s']} | {r['steady_episodes_per_hour']} | "
            f"{r['steady_env_steps_per_s']} |"
        )


if __name__ == "__main__":
    main()
