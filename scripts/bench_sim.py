"""Benchmark the built-in simulator: env-steps/s of ProceduralEnv.step (dynamics + RGB, depth,
semantic and instance images for the whole batch, host arrays out), after warm-up.

    python scripts/bench_sim.py --json results/bench_sim.json

Writes {"env_steps_per_s": {"<W>x<H>": {"<batch>": median}}, "env_steps_per_cpu_s": {...},
"config": {...}, "load_average": ...}. Runs of different sizes are interleaved (round-robin
over repeats) and the median is reported. ``env_steps_per_cpu_s`` divides by this process's
CPU time, a figure that other processes on shared cores disturb less than the wall clock.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", required=True, help="output JSON path")
    p.add_argument("--sizes", default="160x120,640x480", help="comma-separated WxH (the default size is added)")
    p.add_argument("--batches", default="1,8,32")
    p.add_argument("--steps", type=int, default=20, help="timed steps per run")
    p.add_argument("--repeats", type=int, default=3, help="interleaved runs per setting")
    p.add_argument("--scenes-dir", default=None, help="scene folder (default: a temporary one)")
    args = p.parse_args()

    import jax

    from objnav_jax.config import SimConfig, load_config
    from objnav_jax.sim.episodes import read_episodes
    from objnav_jax.sim.procedural.dataset import generate_dataset
    from objnav_jax.sim.procedural.env import ProceduralEnv

    default = f"{SimConfig().width}x{SimConfig().height}"
    sizes = list(dict.fromkeys(args.sizes.split(",") + [default]))
    batches = [int(b) for b in args.batches.split(",")]
    scenes_dir = args.scenes_dir or tempfile.mkdtemp(prefix="bench_sim_")
    base = load_config("configs/procedural.yaml", [f"sim.scenes_dir={scenes_dir}"])
    ep_path = generate_dataset(base, 4, 8, 0, Path(scenes_dir) / "episodes.json.gz")
    episodes = read_episodes(ep_path)

    envs = {}
    for size in sizes:
        w, h = (int(v) for v in size.split("x"))
        cfg = load_config("configs/procedural.yaml", [f"sim.scenes_dir={scenes_dir}", f"sim.width={w}", f"sim.height={h}"])
        for b in batches:
            env = ProceduralEnv(cfg, b)
            env.reset_slots(list(range(b)), [episodes[i % len(episodes)] for i in range(b)])
            envs[(size, b)] = env
    rng = np.random.default_rng(0)
    actions = {b: rng.integers(1, 4, size=(args.steps, b)).astype(np.int32) for b in batches}
    for (size, b), env in envs.items():  # warm-up: compile
        env.step(actions[b][0])
    rates: dict[tuple[str, int], list[float]] = {k: [] for k in envs}
    cpu_rates: dict[tuple[str, int], list[float]] = {k: [] for k in envs}
    load_before = os.getloadavg()
    for _ in range(args.repeats):
        for (size, b), env in envs.items():
            c0, t0 = time.process_time(), time.perf_counter()
            for a in actions[b]:
                env.step(a)
            rates[(size, b)].append(args.steps * b / (time.perf_counter() - t0))
            cpu_rates[(size, b)].append(args.steps * b / max(time.process_time() - c0, 1e-9))
    out = {
        "env_steps_per_s": {s: {str(b): round(float(np.median(rates[(s, b)])), 1) for b in batches} for s in sizes},
        # env-steps per second of this process's CPU time (all threads): less sensitive to
        # other processes sharing the cores than the wall-clock figure above
        "env_steps_per_cpu_s": {s: {str(b): round(float(np.median(cpu_rates[(s, b)])), 1) for b in batches}
                                for s in sizes},
        "all_runs": {f"{s}/{b}": [round(r, 1) for r in rates[(s, b)]] for s, b in rates},
        "load_average": {"before": [round(v, 2) for v in load_before], "after": [round(v, 2) for v in os.getloadavg()]},
        "config": {
            "sim": {k: getattr(base.sim, k) for k in ("hfov_deg", "camera_height_m", "min_depth_m", "max_depth_m",
                                                      "agent_radius_m", "forward_step_m", "turn_angle_deg")},
            "default_size": default,
            "steps": args.steps,
            "repeats": args.repeats,
            "step": "ProceduralEnv.step: actions + rgb/depth/semantic/instance for the batch, host numpy out",
        },
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "jax": jax.__version__,
                    "backend": jax.default_backend()},
    }
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=2))
    print(json.dumps(out["env_steps_per_s"]))


if __name__ == "__main__":
    main()
