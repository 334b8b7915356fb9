"""The agent's batching choice, measured: a loop of per-slot jitted calls (production, on
``agent.host_threads`` threads) against one vmapped call for all B slots, per kernel.

    .venv/bin/python scripts/bench_batching.py --json results/bench_batching.json [--sizes 1 8 16 32]

Kernels: ``perceive`` (map fusion, collision marks, the step's facts) on the simulator's real
160 x 120 frames of B built-in-benchmark episodes, and ``plan`` (one geodesic field on a 128^2
crop). Each variant is timed ``--repeats`` times, the variants alternating (the machine is
noisy); reported: median ms per call of the whole batch and per slot, and vmap / loop.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jax
import jax.numpy as jnp
import numpy as np

from objnav_jax.agent import kernels
from objnav_jax.agent.map_config import map_spec, planner_params
from objnav_jax.agent.navigation import GOAL_POINT, NavParams
from objnav_jax.agent.state import init_state
from objnav_jax.config import load_config
from objnav_jax.sim import load_episodes
from objnav_jax.sim.procedural.env import ProceduralEnv

PLAN_SIZE = 128  # coarse crop side of the plan kernel


def _frames(cfg, b: int):
    env = ProceduralEnv(cfg, b)
    env.reset_slots(list(range(b)), load_episodes(cfg)[:b])
    obs = env.observe()
    env.close()
    return np.asarray(obs.depth), np.asarray(obs.semantic, np.int32), np.asarray(obs.pose, np.float32)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", required=True)
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 8, 16, 32])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--threads", type=int, default=2, help="host threads of the loop (agent.host_threads)")
    args = p.parse_args(argv)
    cfg = load_config("configs/selectors/frontier_nearest.yaml",
                      ["dataset.seed=2", "dataset.num_scenes=8", "dataset.episodes_per_scene=12"])
    spec, nav, planner = map_spec(cfg), NavParams.from_config(cfg), planner_params(cfg)
    pool = ThreadPoolExecutor(args.threads)
    decay, score, hit = np.float32(0.1), np.float32(0.0), np.bool_(False)
    perceive_one = partial(kernels.perceive, spec, nav, planner, None)
    perceive_all = jax.jit(jax.vmap(perceive_one, in_axes=(0, 0, 0, 0, 0, 0, None)), donate_argnums=0)
    plan_all = jax.jit(jax.vmap(partial(kernels.plan, spec, nav, PLAN_SIZE)), donate_argnums=0)
    rows = []
    for b in args.sizes:
        depth, sem, pose = _frames(cfg, b)
        states = [init_state(spec, nav, jnp.int32(5)) for _ in range(b)]
        batch = jax.tree.map(lambda *x: jnp.stack(x), *states)
        origin = np.zeros((b, 2), np.int32) + (nav.coarse_shape[0] - PLAN_SIZE) // 2
        goal = pose.copy()[:, :2] * 0 + spec.rows / 2 + 20

        def loop_perceive():
            def chunk(ids):
                for i in ids:
                    states[i], _ = perceive_one(states[i], depth[i], sem[i], pose[i], hit, score, decay)
                jax.block_until_ready([states[i] for i in ids])
            list(pool.map(chunk, [range(k, b, args.threads) for k in range(args.threads)]))

        def vmap_perceive():
            nonlocal batch
            batch, _ = perceive_all(batch, depth, sem, pose, np.zeros(b, bool), np.zeros(b, np.float32), decay)
            jax.block_until_ready(batch)

        def loop_plan():
            def chunk(ids):
                out = [kernels.plan(spec, nav, PLAN_SIZE, states[i], origin[i], jnp.int32(GOAL_POINT), goal[i], pose[i])
                       for i in ids]
                for i, (st, _) in zip(ids, out):
                    states[i] = st
                jax.block_until_ready([states[i] for i in ids])
            list(pool.map(chunk, [range(k, b, args.threads) for k in range(args.threads)]))

        def vmap_plan():
            nonlocal batch
            batch, _ = plan_all(batch, origin, np.full(b, GOAL_POINT, np.int32), goal, pose)
            jax.block_until_ready(batch)

        variants = {"perceive": (loop_perceive, vmap_perceive), "plan": (loop_plan, vmap_plan)}
        for name, (loop_fn, vmap_fn) in variants.items():
            loop_fn(), vmap_fn(), loop_fn(), vmap_fn()  # compile, warm
            times = {"loop": [], "vmap": []}
            for _ in range(args.repeats):
                for label, fn in (("loop", loop_fn), ("vmap", vmap_fn)):
                    t0 = time.perf_counter()
                    fn()
                    times[label].append(time.perf_counter() - t0)
            loop_ms, vmap_ms = (1000 * statistics.median(times[k]) for k in ("loop", "vmap"))
            row = {"kernel": name, "batch": b, "loop_ms": round(loop_ms, 2), "vmap_ms": round(vmap_ms, 2),
                   "loop_ms_per_slot": round(loop_ms / b, 3), "vmap_ms_per_slot": round(vmap_ms / b, 3),
                   "vmap_over_loop": round(vmap_ms / loop_ms, 2)}
            rows.append(row)
            print(json.dumps(row), flush=True)
    result = {"cpu_count": os.cpu_count(), "loop_threads": args.threads, "repeats": args.repeats,
              "load_average_1m": os.getloadavg()[0], "rows": rows}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
