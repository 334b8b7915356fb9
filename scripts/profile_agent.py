"""Where an env-step's time goes in the host loop: the simulator, the agent's compiled step, the
host's part, the runner; and the jitted rollout's stages on one slot.

    .venv/bin/python scripts/profile_agent.py --json results/profile_agent.json [--selector nearest]

Runs ``--steps`` env-steps of the built-in benchmark (batch ``--num-envs``, 160 x 120, GT) with
``agent.host_threads=1``, each compiled step call (agent/step.py, one per slot-step; two for a
host selector) and simulator step waited for and timed (so the total is a little above an
unprofiled run's), after a warm-up that compiles every shape. Prints, per part, the ms per
env-step and its share; "agent host glue" is the rest of ``BatchAgent.act`` (semantics,
slicing, the host selector, host copies). Then the jitted rollout's fixed stages on one slot
(render and step, perceive, act, as ms per env-step on one core), whose rest in a real rollout
is the rules, planning and frontier search (scripts/profile_rollout.py measures those).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections import defaultdict
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jax

from objnav_jax.agent import kernels, loop
from objnav_jax.config import load_config
from objnav_jax.eval.runner import BatchEvaluator
from objnav_jax.sim import load_episodes

CONFIGS = {"nearest": "configs/selectors/frontier_nearest.yaml", "random": "configs/selectors/random_walk.yaml",
           "lm": "configs/selectors/lm.yaml"}
TIMED_STEPS = ("_device_step", "_pre_select", "_post_select")  # BatchAgent calls them as loop.<name>


def jit_stage_costs(cfg, episode, steps: int = 600, rounds: int = 5) -> dict[str, float]:
    """ms per env-step of the jitted rollout's fixed stages on one slot (a fori_loop of ``steps``
    random actions): render; + perceive; + act, each the least of ``rounds`` interleaved runs.
    Planning and frontiers are the rest of a real rollout."""
    import jax.numpy as jnp
    import numpy as np
    from jax import lax

    from objnav_jax.agent.state import init_state
    from objnav_jax.eval.jit_runner import JitRunner
    from objnav_jax.sim.procedural import core

    runner = JitRunner(cfg, 2)
    sp, rs = runner.spec.step, runner.spec.sim
    tables, blocked, start, _ = runner.env.episode_arrays(episode)
    actions = jnp.asarray(np.random.default_rng(0).integers(1, 4, steps), jnp.int32)

    def program(stages: int):
        @jax.jit
        def run(tables, blocked, start):
            def body(t, c):
                sim, st, acc = c
                views, pose = core.observe(rs, sim)
                # the whole images, so that the render's pixel stage is charged to this stage
                acc = acc + views.depth.sum() + views.semantic.sum()
                if stages >= 2:
                    st, (_, _, here) = kernels.perceive(sp.spec, sp.nav, sp.planner, None, st, views.depth,
                                                        views.semantic, pose, jnp.bool_(False), jnp.float32(0.0),
                                                        jnp.float32(sp.decay))
                    acc = acc + here
                if stages >= 3:
                    action, here = kernels.act(sp.spec, sp.nav, st.field, st.field_origin, pose)
                    acc = acc + here + action
                sim, _ = core.step(rs, sim, actions[t])
                return sim, st, acc

            st = init_state(sp.spec, sp.nav, jnp.int32(5))
            _, st, acc = lax.fori_loop(0, steps, body, (core.start_state(tables, blocked, start), st, jnp.float32(0.0)))
            return acc + st.maps.grid[1].sum() + st.blocked.sum()  # keep the state alive

        return run

    names = ("render + step", "kernels.perceive", "kernels.act")
    runs = [program(stages) for stages in (1, 2, 3)]
    for run in runs:
        run(tables, blocked, start).block_until_ready()  # compile
    best = [math.inf] * len(runs)
    for _ in range(rounds):  # interleaved: a slow spell of the machine hits every program alike
        for k, run in enumerate(runs):
            best[k] = min(best[k], _timed(lambda r=run: r(tables, blocked, start).block_until_ready()))
    out, before = {}, 0.0
    for name, t in zip(names, best):
        out[name] = round(1000 * t / steps - before, 3)
        before += out[name]
    runner.close()
    return out


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", required=True)
    p.add_argument("--selector", default="nearest", choices=sorted(CONFIGS))
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=1500)
    p.add_argument("--seed", type=int, default=2)
    args = p.parse_args(argv)
    cfg = load_config(CONFIGS[args.selector], [f"sim.num_envs={args.num_envs}", f"dataset.seed={args.seed}",
                                               "dataset.num_scenes=8", "dataset.episodes_per_scene=12",
                                               "eval.progress=false", "agent.host_threads=1"])
    episodes = load_episodes(cfg)
    spent: dict[str, float] = defaultdict(float)
    calls: dict[str, int] = defaultdict(int)

    def timed(name, fn):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            out = jax.block_until_ready(fn(*a, **k))
            spent[name] += time.perf_counter() - t0
            calls[name] += 1
            return out
        return wrapper

    for name in TIMED_STEPS:
        setattr(loop, name, timed(name, getattr(loop, name)))
    evaluator = BatchEvaluator(cfg, args.num_envs)
    evaluator.agent.warm_up()
    for _ in evaluator.run(episodes[: args.num_envs]):  # warm-up: the simulator's shapes too
        if evaluator.env_steps >= 200:
            break
    evaluator.close()
    spent.clear(), calls.clear()
    evaluator = BatchEvaluator(cfg, args.num_envs)
    env, agent = evaluator.env, evaluator.agent
    env.step = timed("simulator step", env.step)
    agent.act = timed("agent act (total)", agent.act)
    t0 = time.perf_counter()
    for _ in evaluator.run(episodes[args.num_envs :]):
        if evaluator.env_steps >= args.steps:
            break
    wall = time.perf_counter() - t0
    n = evaluator.env_steps
    evaluator.close()
    steps_total = sum(spent[k] for k in TIMED_STEPS)
    parts = {"simulator step": spent["simulator step"]}
    parts.update({f"agent step: {k.strip('_')}": spent[k] for k in TIMED_STEPS if calls.get(k)})
    parts["agent host glue"] = spent["agent act (total)"] - steps_total
    parts["runner (records, metrics)"] = wall - spent["agent act (total)"] - spent["simulator step"]
    names = {f"agent step: {k.strip('_')}": k for k in TIMED_STEPS}
    rows = [{"part": k, "ms_per_env_step": round(1000 * v / n, 3), "share": round(v / wall, 3),
             "calls_per_env_step": round(calls.get(names.get(k, k), 0) / n, 3)} for k, v in parts.items()]
    jit = jit_stage_costs(cfg, episodes[0])
    print(json.dumps({"jit_rollout_ms_per_env_step_one_slot": jit}))
    result = {"selector": args.selector, "num_envs": args.num_envs, "env_steps": n, "wall_s": round(wall, 2),
              "env_steps_per_s": round(n / wall, 1), "load_average_1m": os.getloadavg()[0], "rows": rows,
              "jit_rollout_ms_per_env_step_one_slot": jit}
    for row in rows:
        print(json.dumps(row))
    print(json.dumps({k: v for k, v in result.items() if k != "rows"}))
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
