"""End-to-end speed of the evaluator (simulator + agent + offline models) for the non-VLM
selectors: env-steps/s at a batch size, after a warm-up that compiles every shape.

    .venv/bin/python scripts/bench_e2e.py --json results/bench_e2e.json [--num-envs 16] [--rounds 3]

Each row names its ``rollout``: ``host`` (the per-step loop, every selector) or ``jit`` (the
whole-episode jitted rollout, ``--jit-selectors``), and the agent's ms per env-step beyond the
simulator's own (the simulator alone, random actions at the same batch, is timed first).

Every row runs the same ``--episodes`` episodes (after ``--warmup`` warm-up episodes of
``--warmup-steps`` steps, the same shapes) to their ends, so host and jit rows do the same work.
The rows alternate for ``--rounds`` rounds (the machine is noisy: interleaved, each row's median
over the rounds is reported, with every round's figure). Reported: env-steps/s (wall), env-steps
per CPU-second of this process (less sensitive to other jobs on a shared machine), and the load
average.

A process keeps its speed for its life, and on a shared 2-core VM another process of the same
code can run up to 1.65x faster or slower (docs/agent-eval.md). ``--processes N`` runs the whole
measurement in N fresh processes, one after another, and reports each row's median over them
with every process's figure and the spread (max / min); a row whose env-steps differ between
processes (a decision that changed) exits 1.

    .venv/bin/python scripts/bench_e2e.py --selectors --jit-selectors nearest --episodes 16 --warmup 4 \
        --processes 6 --json results/bench_e2e_processes.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from objnav_jax.config import load_config
from objnav_jax.eval.jit_runner import JitRunner
from objnav_jax.eval.runner import BatchEvaluator
from objnav_jax.sim import load_episodes
from objnav_jax.sim.procedural.env import ProceduralEnv

CONFIGS = {
    "random": "configs/selectors/random_walk.yaml",
    "nearest": "configs/selectors/frontier_nearest.yaml",
    "value": "configs/selectors/value.yaml",
    "lm": "configs/selectors/lm.yaml",
    "oracle": "configs/selectors/oracle.yaml",
}


def common_overrides(num_envs: int, seed: int, overrides=()) -> list[str]:
    return [f"sim.num_envs={num_envs}", f"dataset.seed={seed}", "dataset.num_scenes=8",
            "dataset.episodes_per_scene=12", "eval.progress=false", *overrides]


def bench_sim(num_envs: int, seed: int, steps: int) -> float:
    """env-steps/s of the procedural simulator alone (random actions, no agent) at this batch."""
    cfg = load_config(CONFIGS["random"], common_overrides(num_envs, seed))
    env = ProceduralEnv(cfg, num_envs)
    env.reset_slots(list(range(num_envs)), load_episodes(cfg)[:num_envs])
    rng = np.random.default_rng(0)
    for _ in range(5):  # compile
        env.step(rng.integers(1, 4, num_envs))
    n = max(20, steps // num_envs)
    t0 = time.perf_counter()
    for _ in range(n):
        env.step(rng.integers(1, 4, num_envs))
    rate = n * num_envs / (time.perf_counter() - t0)
    env.close()
    return rate


def bench(selector: str, num_envs: int, episodes_n: int, warmup: int, warmup_steps: int, seed: int, models=None,
          overrides: tuple[str, ...] = (), rollout: str = "host") -> tuple[dict, object]:
    common = common_overrides(num_envs, seed, (*overrides, f"agent.rollout={rollout}"))
    cfg = load_config(CONFIGS[selector], common)
    episodes = load_episodes(cfg)
    if models is None and selector in ("value", "lm"):
        from objnav_jax.models import build_models

        models = build_models(cfg)  # shared by the runs below (an evaluator closes only models it built)
    warm = BatchEvaluator(load_config(CONFIGS[selector], common + [f"sim.max_steps={warmup_steps}"]),
                          num_envs, models=models)
    if rollout == "host":
        for _ in warm.run(episodes[:warmup]):
            pass
    timed = BatchEvaluator(cfg, num_envs, models=models)
    if rollout == "host":
        timed.agent.warm_up()  # the step compiled before the clock starts
    else:
        JitRunner(cfg, num_envs).warm_up(episodes[0])  # the same compiled rollout (jax's cache)
    t0, c0 = time.perf_counter(), time.process_time()
    done = sum(1 for _ in timed.run(episodes[warmup : warmup + episodes_n]))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    warm.close()
    timed.close()
    return {
        "selector": selector,
        "rollout": rollout,
        "num_envs": num_envs,
        "env_steps": timed.env_steps,
        "episodes_finished": done,
        "wall_s": round(wall, 2),
        "env_steps_per_s": round(timed.env_steps / wall, 1),
        "env_steps_per_cpu_s": round(timed.env_steps / cpu, 1),
        "load_average_1m": os.getloadavg()[0],
        "overrides": list(overrides),
    }, models


def _ratios(rows: list[dict]) -> dict:
    """{"<sel>_host_over_<jsel>_jit": env-steps/s ratio} of every host row over every jit row."""
    rate = {(r["selector"], r["rollout"]): r["env_steps_per_s"] for r in rows}
    return {f"{sel}_host_over_{jsel}_jit": round(rate[sel, "host"] / rate[jsel, "jit"], 3)
            for sel, host in rate if host == "host" for jsel, jit in rate if jit == "jit"}


def _without(argv: list[str], options: tuple[str, ...]) -> list[str]:
    """``argv`` less each of ``options`` and its value (``--opt value`` or ``--opt=value``)."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a in options:
            skip = True
        elif not a.startswith(tuple(f"{o}=" for o in options)):
            out.append(a)
    return out


def across_processes(argv: list[str], processes: int) -> tuple[dict, bool]:
    """This script's measurement (its arguments ``argv``, without ``--processes`` and ``--json``)
    in ``processes`` fresh processes, one after another: (result, whether every row took the same
    env-steps in every process)."""
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(processes):
            out = Path(tmp) / f"process_{k}.json"
            subprocess.run([sys.executable, __file__, *argv, "--processes", "1", "--json", str(out)], check=True)
            runs.append(json.loads(out.read_text()))
    sims = [run["simulator_env_steps_per_s"] for run in runs]
    rows, same = [], True
    for i, row in enumerate(runs[0]["rows"]):
        got = [run["rows"][i] for run in runs]
        rates = [r["env_steps_per_s"] for r in got]
        same &= len({r["env_steps"] for r in got}) == 1
        rows.append({**row, "env_steps_per_s": float(np.median(rates)), "processes_env_steps_per_s": rates,
                     "spread_max_over_min": round(max(rates) / min(rates), 3),
                     "env_steps_per_cpu_s": float(np.median([r["env_steps_per_cpu_s"] for r in got])),
                     "agent_ms_per_env_step": round(1000 * (1 / np.median(rates) - 1 / np.median(sims)), 3),
                     "env_steps_per_process": [r["env_steps"] for r in got]})
    result = {**runs[0], "processes": processes, "simulator_env_steps_per_s": float(np.median(sims)),
              "processes_simulator_env_steps_per_s": sims, "rows": rows, "ratios": _ratios(rows),
              "same_env_steps": same, "per_process": runs}
    return result, same


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", required=True)
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--episodes", type=int, default=32, help="timed episodes per row (the same for every row)")
    p.add_argument("--rounds", type=int, default=1, help="rounds of all rows, alternating; medians reported")
    p.add_argument("--warmup", type=int, default=16, help="warm-up episodes")
    p.add_argument("--warmup-steps", type=int, default=60, help="sim.max_steps of the warm-up episodes")
    p.add_argument("--seed", type=int, default=2)
    p.add_argument("--selectors", nargs="*", default=["nearest", "value", "lm"], help="selectors timed in the host loop")
    p.add_argument("--jit-selectors", nargs="*", default=["nearest", "random"],
                   help="selectors also timed as jitted rollouts (agent.rollout=jit)")
    p.add_argument("--set", dest="overrides", action="append", default=[], help="extra section.key=value")
    p.add_argument("--processes", type=int, default=1, help="fresh processes, one after another; medians reported")
    args = p.parse_args(argv)
    if args.processes < 1:
        p.error(f"--processes must be at least 1, got {args.processes}")
    if args.processes > 1:
        result, same = across_processes(_without(argv, ("--processes", "--json")), args.processes)
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
        print(json.dumps({"rows": [{k: r[k] for k in ("selector", "rollout", "env_steps_per_s", "spread_max_over_min")}
                                   for r in result["rows"]], "same_env_steps": same}), flush=True)
        return 0 if same else 1
    sim_rate = bench_sim(args.num_envs, args.seed, 1500)
    print(json.dumps({"simulator_env_steps_per_s": round(sim_rate, 1)}), flush=True)
    models = None
    runs = [(s, "host") for s in args.selectors] + [(s, "jit") for s in args.jit_selectors]
    rounds: dict[tuple[str, str], list[dict]] = {run: [] for run in runs}
    for k in range(args.rounds):
        for sel, rollout in runs:
            row, m = bench(sel, args.num_envs, args.episodes, args.warmup, args.warmup_steps, args.seed, models,
                           tuple(args.overrides), rollout)
            models = models or m
            row["round"] = k
            rounds[sel, rollout].append(row)
            print(json.dumps(row), flush=True)
    rows = []
    for (sel, rollout), got in rounds.items():
        rates = [r["env_steps_per_s"] for r in got]
        row = {**got[0], "env_steps_per_s": float(np.median(rates)), "rounds_env_steps_per_s": rates,
               "env_steps_per_cpu_s": float(np.median([r["env_steps_per_cpu_s"] for r in got])),
               "load_average_1m": [r["load_average_1m"] for r in got]}
        row.pop("round", None)
        # the agent's share of an env-step: its time per env-step less the simulator's alone
        row["agent_ms_per_env_step"] = round(1000 * (1 / row["env_steps_per_s"] - 1 / sim_rate), 3)
        rows.append(row)
    ratios = _ratios(rows)
    print(json.dumps({"ratios": ratios}), flush=True)
    result = {"cpu_count": os.cpu_count(), "simulator_env_steps_per_s": round(sim_rate, 1), "rounds": args.rounds,
              "episodes": args.episodes, "rows": rows, "ratios": ratios}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
