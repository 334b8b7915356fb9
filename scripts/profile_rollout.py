"""What the jitted rollout's parts cost, without changing what it decides: each variant runs
the same episodes as one rollout call on one thread, and its ms per env-step is compared with
the plain rollout's.

    taskset -c 1 .venv/bin/python scripts/profile_rollout.py --json results/profile_rollout.json

Variants, each compiled from its own trace, then timed in interleaved rounds (the least of
``--rounds`` calls each: a slow spell of the machine hits every variant alike):

* ``plain``: the rollout as it is;
* ``plan x2`` / ``frontier_info x2``: that kernel computed twice, the copy's inputs through
  ``lax.optimization_barrier`` (so XLA cannot merge the two) and its result joined by a scalar
  test that never holds; the time added is the kernel's cost;
* ``no detection tally``: the tally (``quality_update``) left out; the time saved is its cost.

The decisions are those of the plain rollout in every variant: each row reports its env-steps,
which must equal the plain row's (exit 1 otherwise). The fixed stages (render, perceive, act)
are in scripts/profile_agent.py.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

VARIANTS = ("plain", "plan x2", "frontier_info x2", "no detection tally")


@contextlib.contextmanager
def _patched(variant: str):
    """The variant's kernel swapped in while the rollout is traced."""
    import jax.numpy as jnp
    from jax import lax

    from objnav_jax.agent import kernels
    from objnav_jax.eval import rollout as rollout_module

    plan, frontier_info, tally = kernels.plan, kernels.frontier_info, rollout_module.quality_update

    def plan_twice(spec, nav, size, st, origin, kind, goal, pose):
        st1, here = plan(spec, nav, size, st, origin, kind, goal, pose)
        st2, _ = plan(spec, nav, size, *lax.optimization_barrier((st, origin, kind, goal, pose)))
        return st1._replace(field=jnp.where(st2.field[0, 0] < -1, st2.field, st1.field)), here

    def frontier_info_twice(spec, nav, fp, size, st, origin, pose):
        c1 = frontier_info(spec, nav, fp, size, st, origin, pose)
        c2 = frontier_info(spec, nav, fp, size, *lax.optimization_barrier((st, origin, pose)))
        return c1._replace(dist_m=jnp.where(c2.dist_m[0] < -1, c2.dist_m, c1.dist_m))

    if variant == "plan x2":
        kernels.plan = plan_twice
    elif variant == "frontier_info x2":
        kernels.frontier_info = frontier_info_twice
    elif variant == "no detection tally":
        rollout_module.quality_update = lambda q, *frame: q
    try:
        yield
    finally:
        kernels.plan, kernels.frontier_info, rollout_module.quality_update = plan, frontier_info, tally


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", help="write the rows here")
    p.add_argument("--episodes", type=int, default=16)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--seed", type=int, default=2)
    args = p.parse_args(argv)

    import jax
    import numpy as np

    from objnav_jax.config import load_config
    from objnav_jax.eval.jit_runner import JitRunner
    from objnav_jax.eval.rollout import rollout
    from objnav_jax.sim import load_episodes

    cfg = load_config(str(REPO / "configs/selectors/frontier_nearest.yaml"),
                      [f"sim.num_envs={args.episodes}", f"dataset.seed={args.seed}", "dataset.num_scenes=8",
                       "dataset.episodes_per_scene=12", "eval.progress=false", "agent.rollout=jit",
                       "agent.host_threads=1"])
    runner = JitRunner(cfg, args.episodes)
    episodes = load_episodes(cfg)[4 : 4 + args.episodes]  # bench_e2e.py's timed episodes (after 4 warm-up ones)
    inputs = runner._inputs([((ep, i, 1), *runner.env.episode_arrays(ep)) for i, ep in enumerate(episodes)])
    compiled, steps = {}, {}
    for variant in VARIANTS:
        t0 = time.perf_counter()

        def fresh(spec, batch):  # a new function: jax keeps one trace per function, not per jit
            return rollout.__wrapped__(spec, batch)

        with _patched(variant):  # traced now, with the patch
            compiled[variant] = jax.jit(fresh, static_argnums=0).lower(runner.spec, inputs).compile()
        steps[variant] = int(np.asarray(compiled[variant](inputs).steps).sum())
        print(json.dumps({"variant": variant, "compile_s": round(time.perf_counter() - t0, 1),
                          "env_steps": steps[variant]}), flush=True)
    best = dict.fromkeys(VARIANTS, math.inf)
    for _ in range(args.rounds):
        for variant in VARIANTS:
            t0 = time.perf_counter()
            compiled[variant](inputs).steps.block_until_ready()
            best[variant] = min(best[variant], time.perf_counter() - t0)
    runner.close()
    plain = 1000 * best["plain"] / steps["plain"]
    rows = []
    for variant in VARIANTS:
        ms = 1000 * best[variant] / steps[variant]
        rows.append({"variant": variant, "env_steps": steps[variant], "same_env_steps": steps[variant] == steps["plain"],
                     "ms_per_env_step": round(ms, 3), "vs_plain_ms": round(ms - plain, 3)})
    result = {"episodes": args.episodes, "rounds": args.rounds, "load_average_1m": os.getloadavg()[0], "rows": rows}
    print(json.dumps(result, indent=1))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0 if all(r["same_env_steps"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
