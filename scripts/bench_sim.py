"""Benchmark the simulators: env-steps/s of ``BatchedEnv.step`` (actions, then RGB, depth,
semantic and instance images for the whole batch, host arrays out), after warm-up.

    python scripts/bench_sim.py --json results/bench_sim.json [--backends procedural,habitat]

The built-in simulator (``ProceduralEnv``, batches ``--batches``) and, where habitat-sim is
installed, the habitat backend (``HabitatEnv``: one ``habitat_sim.Simulator`` per slot, batches
``--habitat-batches``) on the same homes (``export-habitat``), at every size. Runs are
interleaved (round-robin over repeats) and the median is reported.

Writes {"env_steps_per_s": {"<W>x<H>": {"<batch>": median}} (built-in), "env_steps_per_cpu_s",
"habitat": {"env_steps_per_s", "env_steps_per_cpu_s", "renderer", "simulator_start_s",
"rss_mb_per_simulator"}, "config", "load_average", "machine"}. ``env_steps_per_cpu_s`` divides
by this process's CPU time, a figure that other processes on shared cores disturb less than the
wall clock (habitat-sim's llvmpipe renders on its own threads, which count too).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import re
import tempfile
import time
from pathlib import Path

import numpy as np


def _rss_mb() -> float:
    """This process's resident memory (MiB), from /proc."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


class _CaptureFd:
    """Capture what C++ code writes to a file descriptor (habitat-sim logs the GL renderer)."""

    def __init__(self, fd: int) -> None:
        self.fd, self.text = fd, ""

    def __enter__(self) -> "_CaptureFd":
        self.tmp = tempfile.TemporaryFile(mode="w+b")
        self.saved = os.dup(self.fd)
        os.dup2(self.tmp.fileno(), self.fd)
        return self

    def __exit__(self, *exc) -> None:
        os.dup2(self.saved, self.fd)
        os.close(self.saved)
        self.tmp.seek(0)
        self.text = self.tmp.read().decode(errors="replace")
        self.tmp.close()


def _habitat_envs(sizes, batches, episode_file: Path) -> tuple[dict, dict]:
    """HabitatEnv per (size, batch), reset; and facts: renderer, start time, memory per simulator."""
    from objnav_jax.config import load_config
    from objnav_jax.sim.episodes import read_episodes
    from objnav_jax.sim.habitat.env import HabitatEnv

    episodes = read_episodes(episode_file)
    envs, starts, rss = {}, [], []
    renderer = "unknown"
    for size in sizes:
        w, h = (int(v) for v in size.split("x"))
        cfg = load_config("configs/habitat_procedural.yaml", [f"dataset.path={episode_file}", f"sim.width={w}",
                                                              f"sim.height={h}"])
        for b in batches:
            env = HabitatEnv(cfg, b)
            for i in range(b):  # one simulator at a time: its start time and memory
                before, t0 = _rss_mb(), time.perf_counter()
                with _CaptureFd(1) as out, _CaptureFd(2) as err:
                    env.reset_slots([i], [episodes[i % len(episodes)]])
                starts.append(time.perf_counter() - t0)
                rss.append(_rss_mb() - before)
                found = re.search(r"Renderer: (.+)", out.text + err.text)
                renderer = found.group(1).strip() if found else renderer
            envs[("habitat", size, b)] = env
    facts = {"renderer": renderer, "simulator_start_s": round(float(np.median(starts)), 2),
             "rss_mb_per_simulator": {"median": round(float(np.median(rss)), 1), "max": round(float(np.max(rss)), 1)},
             "simulators": len(starts)}
    return envs, facts


def _time(envs: dict, actions: dict, repeats: int) -> tuple[dict, dict]:
    """Interleaved timing: env-steps per wall second and per CPU second, all runs."""
    for key, env in envs.items():  # warm-up: compile
        env.step(actions[key[2]][0])
    rates: dict = {k: [] for k in envs}
    cpu_rates: dict = {k: [] for k in envs}
    for _ in range(repeats):
        for key, env in envs.items():
            steps = actions[key[2]]
            c0, t0 = time.process_time(), time.perf_counter()
            for a in steps:
                env.step(a)
            n = steps.shape[0] * steps.shape[1]
            rates[key].append(n / (time.perf_counter() - t0))
            cpu_rates[key].append(n / max(time.process_time() - c0, 1e-9))
    return rates, cpu_rates


def _table(rates: dict, backend: str, sizes, batches) -> dict:
    return {s: {str(b): round(float(np.median(rates[(backend, s, b)])), 1) for b in batches} for s in sizes}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", required=True, help="output JSON path")
    p.add_argument("--backends", default="procedural,habitat", help="comma-separated; habitat is skipped "
                   "(and said so) where habitat-sim is not installed")
    p.add_argument("--sizes", default="160x120,640x480", help="comma-separated WxH (the default size is added)")
    p.add_argument("--batches", default="1,8,32", help="built-in simulator batch sizes")
    p.add_argument("--habitat-batches", default="1,4,8", help="habitat backend batch sizes (one simulator each)")
    p.add_argument("--steps", type=int, default=20, help="timed steps per run")
    p.add_argument("--repeats", type=int, default=3, help="interleaved runs per setting")
    p.add_argument("--scenes-dir", default=None, help="scene folder (default: a temporary one)")
    args = p.parse_args()

    import jax

    from objnav_jax.config import SimConfig, load_config
    from objnav_jax.sim.episodes import read_episodes
    from objnav_jax.sim.habitat.export import export_habitat_dataset
    from objnav_jax.sim.procedural.env import ProceduralEnv

    default = f"{SimConfig().width}x{SimConfig().height}"
    sizes = list(dict.fromkeys(args.sizes.split(",") + [default]))
    backends = args.backends.split(",")
    batches = [int(b) for b in args.batches.split(",")]
    habitat_batches = [int(b) for b in args.habitat_batches.split(",")]
    with_habitat = "habitat" in backends and importlib.util.find_spec("habitat_sim") is not None
    if "habitat" in backends and not with_habitat:
        print("bench_sim: habitat-sim is not installed: built-in simulator only")
    work = Path(args.scenes_dir or tempfile.mkdtemp(prefix="bench_sim_"))
    base = load_config("configs/procedural.yaml")
    ep_path = export_habitat_dataset(base, 4, 8, 0, work / "homes", progress=False)  # the same homes for both
    episodes = read_episodes(ep_path)

    envs = {}
    if "procedural" in backends:
        for size in sizes:
            w, h = (int(v) for v in size.split("x"))
            cfg = load_config("configs/procedural.yaml", [f"dataset.path={ep_path}", f"sim.width={w}", f"sim.height={h}"])
            for b in batches:
                env = ProceduralEnv(cfg, b)
                env.reset_slots(list(range(b)), [episodes[i % len(episodes)] for i in range(b)])
                envs[("procedural", size, b)] = env
    facts: dict = {}
    if with_habitat:
        habitat_envs, facts = _habitat_envs(sizes, habitat_batches, ep_path)
        envs.update(habitat_envs)
    rng = np.random.default_rng(0)
    actions = {b: rng.integers(1, 4, size=(args.steps, b)).astype(np.int32) for b in set(batches) | set(habitat_batches)}
    load_before = os.getloadavg()
    rates, cpu_rates = _time(envs, actions, args.repeats)
    out: dict = {}
    if "procedural" in backends:
        out["env_steps_per_s"] = _table(rates, "procedural", sizes, batches)
        out["env_steps_per_cpu_s"] = _table(cpu_rates, "procedural", sizes, batches)
    if with_habitat:
        out["habitat"] = {"env_steps_per_s": _table(rates, "habitat", sizes, habitat_batches),
                          "env_steps_per_cpu_s": _table(cpu_rates, "habitat", sizes, habitat_batches), **facts}
    out["all_runs"] = {"/".join(map(str, k)): [round(r, 1) for r in v] for k, v in rates.items()}
    out["load_average"] = {"before": [round(v, 2) for v in load_before], "after": [round(v, 2) for v in os.getloadavg()]}
    out["config"] = {
        "sim": {k: getattr(base.sim, k) for k in ("hfov_deg", "camera_height_m", "min_depth_m", "max_depth_m",
                                                  "agent_radius_m", "forward_step_m", "turn_angle_deg")},
        "default_size": default,
        "steps": args.steps,
        "repeats": args.repeats,
        "homes": "export-habitat --scenes 4 --per-scene 8 --seed 0 (generator of configs/procedural.yaml)",
        "step": "BatchedEnv.step: actions + rgb/depth/semantic/instance for the batch, host numpy out",
    }
    out["machine"] = {"platform": platform.platform(), "cpus": os.cpu_count(), "jax": jax.__version__,
                      "backend": jax.default_backend()}
    for env in reversed(list(envs.values())):  # habitat-sim: the newest simulator first
        env.close()
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=2))
    print(json.dumps({k: out[k]["env_steps_per_s"] if k == "habitat" else out[k] for k in ("env_steps_per_s", "habitat")
                      if k in out}))


if __name__ == "__main__":
    main()
