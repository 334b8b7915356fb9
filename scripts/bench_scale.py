"""A simulated multi-GPU node: episodes per hour against model replicas and environments per replica.

Every row is a fresh ``python -m objnav_jax eval --ray`` on an in-process loopback Ray cluster
that declares one logical GPU per replica (nothing runs on a GPU: this is a CPU machine). On
each GPU sit one model replica (``vlm.num_gpus=0.75``) and one environment worker
(``ray.gpus_per_worker=0.25``) with ``envs_per_replica`` environments. The model is the
``sleep`` backend (objnav_jax/models/sleep_vlm.py: LLaVA-1.5-7B prefill + decode cost model,
**estimates**), the renderer sleeps ``RENDER_MS_PER_STEP`` per environment-step (an
**estimate** for habitat-sim on HM3D at 640x480 RGB-D-semantic on a GPU), both multiplied by
``--time-scale``: real seconds = simulated seconds x time scale, so a simulated hour is
``time_scale`` real hours. The agent (``vlm`` selector: captions every ``agent.caption_frames``
steps, a frontier choice at each reselection) runs for real on this CPU.

Reported per row (simulated time unless named ``real_``):

* ``episodes_per_hour`` and ``env_steps_per_hour`` by Little's law: environments x 3600 / the
  mean simulated duration of an episode (``wall_s`` of its record / time scale), over the
  episodes after the first wave (one per environment; the first wave also waits for startup:
  the first embedding loads torch, the first steps load compiled programs). Every environment
  stays busy (the driver tops up each worker's inbox beyond its environments), so this is the
  steady rate; the first-to-last-record window is not used (short episodes end in waves);
* ``replica_busy``: the replicas' batch time over the window (1.0: the simulated GPUs never idle);
* ``queue_wait_s``: mean wait of a request in a replica's queue (captions, frontier choices);
* ``driver_busy``: the driver loop's time outside ``ray.wait`` over the run;
* ``routing_imbalance``: most / fewest requests served by one replica;
* ``real_cpu_fraction``: CPU seconds of every process of the run while the episodes after the
  first wave finished, over (that time x this machine's cores): near 0 the sleeps (the modelled system) set the pace, near 1
  this machine does, and the row describes it, not the system;
* ``stops_at``: what limits the row (``model queue``, ``driver``, ``routing``, ``this CPU``,
  or ``environments``: the replicas wait for requests, more environments per replica help).

Top level: ``predicted_wall_h_1000_episodes_8_gpus`` = 1000 x ``HM3D_STEPS_PER_EPISODE`` /
the best 8-replica row's env-steps per simulated hour (HM3D episode length: an estimate).

The programs compiled for each ``envs_per_replica`` come from a persistent compile cache
(``data/cache/jax-bench``) that an untimed warm-up run per value fills (``--no-warmup`` skips it
when the cache is warm): a compile inside a timed row would be counted as episode time.

Usage: ``python scripts/bench_scale.py --json results/bench_scale.json [--replicas 1 2 4 8]
[--envs-per-replica 4] [--extra 8:2] [--time-scale 1.0]`` (rows: the grid, then ``--extra``).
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
from objnav_jax.models import sleep_vlm

REPO = Path(__file__).resolve().parents[1]
RENDER_MS_PER_STEP = 4.0  # estimate: one habitat-sim RGB-D-semantic 640x480 frame + step on a GPU
HM3D_STEPS_PER_EPISODE = 325  # estimate: half the episodes succeed after ~150 steps, half run to 500
TICK = os.sysconf("SC_CLK_TCK")


def _tree(root: int) -> list[int]:
    """``root`` and every process below it (from /proc)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    found, todo = [root], [root]
    while todo:
        kids = children.get(todo.pop(), [])
        found += kids
        todo += kids
    return found


def _cpu_s(pids: list[int], seen: dict[int, float]) -> float:
    """Update ``seen`` (pid -> CPU seconds, user + system) and return its sum."""
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        seen[pid] = (int(fields[11]) + int(fields[12])) / TICK
    return sum(seen.values())


def _overrides(args: argparse.Namespace, replicas: int, envs: int) -> list[str]:
    return [
        "agent.selector=vlm",
        "vlm.backend=sleep",
        f"vlm.sleep_time_scale={args.time_scale}",
        f"vlm.replicas={replicas}",
        "vlm.num_gpus=0.75",
        f"vlm.max_batch_size={args.max_batch}",
        "vlm.max_wait_ms=5",
        f"sim.render_sleep_ms={RENDER_MS_PER_STEP * args.time_scale}",
        f"ray.num_workers={replicas}",
        f"ray.envs_per_worker={envs}",
        "ray.gpus_per_worker=0.25",
        "ray.cpus_per_worker=0.1",
        "ray.model_actor_cpus=0.1",
        "sim.width=64",
        "sim.height=48",
        "sim.threads=1",
        "agent.host_threads=1",
        f"map.size_cells={args.map_cells}",
        f"sim.max_steps={args.max_steps}",
        f"agent.reselect_every_steps={args.reselect}",
        "dataset.num_scenes=4",
        f"dataset.episodes_per_scene={max(1, -(-args.episodes_per_env * replicas * envs // 4))}",
        f"dataset.seed={args.seed}",
        "eval.num_pictures=0",
        "eval.progress=false",
    ]


def _run(args: argparse.Namespace, out: Path, replicas: int, envs: int) -> dict:
    """One timed run: record arrivals (polling episodes.jsonl) and the CPU of its processes."""
    cmd = [sys.executable, "-m", "objnav_jax", "eval", "--config", args.config, "--out", str(out), "--ray"]
    cmd += [a for o in _overrides(args, replicas, envs) for a in ("--set", o)]
    env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": str(REPO / "data" / "cache" / "jax-bench"),
           "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0", "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "-1"}
    env.pop("RAY_ADDRESS", None)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    arrivals: list[tuple[float, float]] = []  # (time, CPU seconds of the run's processes then)
    seen: dict[int, float] = {}
    path = out / "episodes.jsonl"
    try:
        while proc.poll() is None:
            n = len(read_records(path)) if path.exists() else 0
            if n > len(arrivals):
                cpu = _cpu_s(_tree(proc.pid), seen)
                arrivals += [(time.perf_counter() - t0, cpu)] * (n - len(arrivals))
            else:
                _cpu_s(_tree(proc.pid), seen)
            time.sleep(0.25)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 9)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr.read()[-3000:]}")
    records = read_records(path)
    arrivals += [arrivals[-1] if arrivals else (wall, 0.0)] * (len(records) - len(arrivals))
    summary = json.loads((out / "summary.json").read_text())
    scale = args.time_scale
    n_envs = replicas * envs
    late = records[n_envs:] if len(records) > n_envs else records[1:]  # after the first wave
    first = arrivals[len(records) - len(late) - 1] if late else arrivals[0]
    window = arrivals[-1][0] - first[0]
    cpu_window = arrivals[-1][1] - first[1]
    late_steps = sum(int(r["num_steps"]) for r in late)
    mean_wall = sum(float(r["wall_s"]) for r in late) / max(1, len(late))  # real seconds per episode
    mean_steps = late_steps / max(1, len(late))
    stats = summary.get("model_stats") or {}
    kinds = [k for k in ("caption", "select_frontier", "describe_target") if isinstance(stats.get(k), dict)]
    model_s = sum(stats[k]["model_time_s"] for k in kinds)
    served = sum(stats[k]["requests"] - stats[k]["timeouts"] for k in kinds)
    waits = sum(stats[k]["queue_wait_ms"]["mean"] * stats[k]["requests"] for k in kinds)
    replica_rows = summary.get("model_server", {}).get("replicas", [])
    requests = [r["requests"] or 0 for r in replica_rows]
    run_wall = float(summary.get("wall_s") or wall)
    row = {
        "replicas": replicas,
        "envs_per_replica": envs,
        "envs": replicas * envs,
        "episodes": len(records),
        "real_wall_s": round(wall, 1),
        "real_window_s": round(window, 1),
        "episodes_measured": len(late),
        "episode_s": round(mean_wall / scale, 2),  # simulated seconds per episode
        "episodes_per_hour": round(3600.0 * n_envs / (mean_wall / scale), 1) if mean_wall > 0 else None,
        "env_steps_per_hour": round(3600.0 * n_envs * mean_steps / (mean_wall / scale)) if mean_wall > 0 else None,
        "mean_steps_per_episode": round(mean_steps, 1),
        # the replicas' batches over the whole run (startup included: a lower bound in the window)
        "replica_busy": round(model_s / (replicas * run_wall), 3) if run_wall > 0 else None,
        "queue_wait_s": round(waits / max(1, served) / 1000.0 / scale, 3),
        "mean_batch_size": {k: round(stats[k]["mean_batch_size"], 2) for k in kinds},
        "timeouts": sum(stats[k]["timeouts"] for k in kinds),
        "driver_busy": summary.get("ray", {}).get("driver_busy_fraction"),
        "routing_imbalance": round(max(requests) / max(1, min(requests)), 2) if requests else None,
        "router_retries": summary.get("model_server", {}).get("retries"),
        "real_cpu_fraction": round(cpu_window / (window * (os.cpu_count() or 1)), 3) if window > 0 else None,
        "real_cpu_ms_per_env_step": round(1000.0 * cpu_window / max(1, late_steps), 2),
        # what one environment-step takes in real time (sleeps included), for that CPU time to be set against
        "real_wall_ms_per_env_step": round(1000.0 * mean_wall / max(1.0, mean_steps), 1),
        "placement": {"replica_gpus": [r["gpu_ids"] for r in replica_rows],
                      "worker_gpus": [w["gpu_ids"] for w in summary.get("workers", [])]},
    }
    return row


def stops_at(row: dict) -> str:
    """What limits a row, from its measurements, first match: ``this CPU`` (real CPU >= 60 % of
    the cores), ``driver`` (busy >= 50 %), ``model queue`` (replicas busy >= 80 %), ``routing``
    (one replica served >= 1.5x another and the row scales below 80 % of linear), else
    ``environments`` (the replicas wait for requests: more environments per replica help)."""
    if row["real_cpu_fraction"] is not None and row["real_cpu_fraction"] >= 0.6:
        return "this CPU"
    if row["driver_busy"] is not None and row["driver_busy"] >= 0.5:
        return "driver"
    if row["replica_busy"] is not None and row["replica_busy"] >= 0.8:
        return "model queue"
    efficiency = row.get("scaling_efficiency")
    if (row["routing_imbalance"] or 0) >= 1.5 and efficiency is not None and efficiency < 0.8:
        return "routing"
    return "environments"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", type=Path, required=True)
    parser.add_argument("--config", default="configs/procedural.yaml")
    parser.add_argument("--replicas", type=int, nargs="+", default=[1, 2, 4, 8])
    parser.add_argument("--envs-per-replica", type=int, nargs="+", default=[4])
    parser.add_argument("--extra", nargs="*", default=["8:2"], help="more rows, REPLICAS:ENVS_PER_REPLICA")
    parser.add_argument("--no-warmup", action="store_true", help="the compile cache is warm for these shapes")
    parser.add_argument("--time-scale", type=float, default=1.0, help="real seconds per simulated second")
    parser.add_argument("--max-steps", type=int, default=30)
    parser.add_argument("--reselect", type=int, default=10, help="agent.reselect_every_steps")
    parser.add_argument("--episodes-per-env", type=int, default=2)
    parser.add_argument("--max-batch", type=int, default=8, help="vlm.max_batch_size")
    parser.add_argument("--map-cells", type=int, default=96)
    parser.add_argument("--seed", type=int, default=5)
    args = parser.parse_args()

    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_scale_") as tmp:
        grid = [(r, e) for r in args.replicas for e in args.envs_per_replica]
        grid += [tuple(int(x) for x in item.split(":")) for item in args.extra]
        for envs in [] if args.no_warmup else sorted({e for _, e in grid}):
            print(f"warm-up run, {envs} environments (fills the compile cache; not timed)", file=sys.stderr)
            _run(args, Path(tmp) / f"warm-{envs}", 1, envs)
        for replicas, envs in grid:
            row = _run(args, Path(tmp) / f"r{replicas}-e{envs}", replicas, envs)
            rows.append(row)
            print(json.dumps({k: row[k] for k in ("replicas", "envs_per_replica", "episodes_per_hour",
                                                   "replica_busy", "real_cpu_fraction", "routing_imbalance")}),
                  file=sys.stderr)
    base = {}
    for r in rows:  # the fewest replicas of each envs_per_replica is the base of its curve
        if r["envs_per_replica"] not in base or r["replicas"] < base[r["envs_per_replica"]]["replicas"]:
            base[r["envs_per_replica"]] = r
    for r in rows:
        b = base.get(r["envs_per_replica"])
        r["scaling_efficiency"] = (round(r["env_steps_per_hour"] / (b["env_steps_per_hour"] * r["replicas"]
                                                                      / b["replicas"]), 3)
                                   if b and b["env_steps_per_hour"] and r["env_steps_per_hour"] else None)
        r["stops_at"] = stops_at(r)
    eight = [r for r in rows if r["replicas"] == 8 and r["env_steps_per_hour"]]
    best = max(eight, key=lambda r: r["env_steps_per_hour"]) if eight else None
    report = {
        "what": "simulated 8-GPU node: sleep VLM (LLaVA-1.5-7B cost model, estimates) + sleeping renderer, "
                "logical GPUs on a loopback Ray cluster; simulated time unless a key says real_",
        "time_scale": args.time_scale,
        "cost_model": {
            "vlm_batch_s": "PREFILL_FIXED_S + PREFILL_S_PER_1K_TOKENS * tokens / 1000 + max_new_tokens * "
                           "DECODE_S_PER_TOKEN * (1 + DECODE_GROWTH_PER_REQUEST * (batch - 1))",
            "PREFILL_FIXED_S": sleep_vlm.PREFILL_FIXED_S,
            "PREFILL_S_PER_1K_TOKENS": sleep_vlm.PREFILL_S_PER_1K_TOKENS,
            "DECODE_S_PER_TOKEN": sleep_vlm.DECODE_S_PER_TOKEN,
            "DECODE_GROWTH_PER_REQUEST": sleep_vlm.DECODE_GROWTH_PER_REQUEST,
            "IMAGE_TOKENS": sleep_vlm.IMAGE_TOKENS,
            "max_new_tokens": 64,
            "render_ms_per_env_step": RENDER_MS_PER_STEP,
            "estimates": True,
        },
        "settings": {k: v for k, v in vars(args).items() if k != "json"} | {"json": str(args.json)},
        "hm3d_steps_per_episode_estimate": HM3D_STEPS_PER_EPISODE,
        "rows": rows,
        "best_8_replica_row": {"envs_per_replica": best["envs_per_replica"],
                               "env_steps_per_hour": best["env_steps_per_hour"]} if best else None,
        "predicted_wall_h_1000_episodes_8_gpus": (round(1000 * HM3D_STEPS_PER_EPISODE / best["env_steps_per_hour"], 2)
                                                  if best else None),
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                    "load_average_at_end": os.getloadavg()},
        "measured_on_gpu": False,
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps({k: report[k] for k in ("predicted_wall_h_1000_episodes_8_gpus", "best_8_replica_row")}))


if __name__ == "__main__":
    main()
