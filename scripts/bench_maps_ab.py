"""Paired A/B timing of the map ops of two objnav-jax source trees (e.g. before and after a
change of objnav_jax.maps): each pair runs ``--pairs`` times, A and B alternating in fresh
processes (who goes first alternates too), and the JSON holds every time, the medians and the
median of the per-pair time ratios B / A. Each probe also hashes its outputs: ``same_outputs``
says whether both trees computed the same bits.

    .venv/bin/python scripts/bench_maps_ab.py --a /tmp/maps_before --b . --json results/bench_maps_ab.json

Ops at ``--batches`` (default 1, 8, 32), jitted, after two warm-up calls, median of
``--repeats`` calls: ``fuse`` (batched_fuse of 640 x 480 random depth into 600 x 600 maps),
``fuse160`` (the same at 160 x 120, the built-in benchmark's frames), ``frontiers`` (vmapped, on
random 600 x 600 masks: thousands of frontier cells in the first rows, the list always full),
``frontiers_apartment`` / ``frontiers_maze`` / ``frontiers_open`` (the same op on bench_maps.py's
layout families explored from random views, from each tree's tests/maps/synthetic_maps.py: the
same inputs where that file is the same, which ``same_outputs`` shows), ``geodesic``
(batched_geodesic_distance on random 600 x 600 grids with a point goal). Both trees must have
the public objnav_jax.maps surface of these names. Pin the probes to one core with ``--cpu 1`` (``taskset``) for figures less disturbed by other jobs.
``--channels`` sets the maps' C for the fuse ops (default 20, HM3D's: 4 + 16 categories; MP3D's
21 goal categories need 30), with semantic ids drawn from 0..C-4; ``--channels-b`` gives B
another C (``--a . --b . --channels 20 --channels-b 30``: what 30 channels cost in one tree).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

PROBE = r'''
import hashlib, json, sys, time
sys.path.insert(0, sys.argv[1])
import jax, jax.numpy as jnp, numpy as np
import objnav_jax.maps as maps
assert maps.__file__.startswith(sys.argv[1]), maps.__file__
batches = [int(b) for b in sys.argv[2].split(",")]
ops = sys.argv[3].split(",")
repeats = int(sys.argv[4])
channels = int(sys.argv[5])
out, digest = {}, {}

def timed(name, f):
    jax.block_until_ready(f()); jax.block_until_ready(f())
    times = []
    for _ in range(repeats):
        t = time.perf_counter(); jax.block_until_ready(f()); times.append(time.perf_counter() - t)
    out[name] = float(np.median(times))
    digest[name] = hashlib.sha1(b"".join(np.asarray(x).tobytes() for x in jax.tree.leaves(f()))).hexdigest()[:16]

if any(op.startswith("frontiers_") for op in ops):
    sys.path.insert(0, sys.argv[1] + "/tests/maps")
    import synthetic_maps as sm

for b in batches:
    rng = np.random.default_rng(b)
    for op, (w, h) in (("fuse", (640, 480)), ("fuse160", (160, 120))):
        if op not in ops:
            continue
        spec = maps.MapSpec(width=w, height=h, num_channels=channels)
        depth = jnp.asarray(rng.uniform(0.5, 5.0, (b, h, w)).astype(np.float32))
        sem = jnp.asarray(rng.integers(0, channels - 3, (b, h, w)).astype(np.int32))
        pose = jnp.asarray(np.c_[rng.uniform(-2, 2, (b, 2)), rng.uniform(-3, 3, b)].astype(np.float32))
        state = [jax.vmap(lambda _: maps.init_map(spec))(jnp.arange(b))]
        def fuse(spec=spec, depth=depth, sem=sem, pose=pose, state=state):
            state[0] = maps.batched_fuse(spec, state[0], depth, sem, pose)
            return state[0].grid
        timed(f"{op}_b{b}", fuse)
    front = jax.jit(jax.vmap(lambda f, e: maps.frontiers(f, e, max_frontiers=32, min_size=5)))
    if "frontiers" in ops:
        explored = jnp.asarray(rng.random((b, 600, 600)) < 0.6)
        free = explored & jnp.asarray(rng.random((b, 600, 600)) < 0.9)
        timed(f"frontiers_b{b}", lambda: front(free, explored))
    for family in ("apartment", "maze", "open"):
        if f"frontiers_{family}" not in ops:
            continue
        # bench_maps.py's _frontier_inputs, written out: older trees lack any shared helper
        lay = np.random.default_rng(b)
        make = {"apartment": sm.apartment, "maze": sm.maze, "open": sm.open_map}[family]
        trav = [make(lay, 600, 600) for _ in range(b)]
        seen = [sm.explored_from_views(lay, t, views=int(lay.integers(4, 12)), radius=60) for t in trav]
        free_l, explored_l = jnp.asarray(np.stack(trav) & np.stack(seen)), jnp.asarray(np.stack(seen))
        timed(f"frontiers_{family}_b{b}", lambda: front(free_l, explored_l))
    if "geodesic" in ops:
        trav = jnp.asarray(rng.random((b, 600, 600)) < 0.97)
        goal = jnp.zeros((b, 600, 600), bool).at[:, 300, 300].set(True)
        geo = jax.jit(maps.batched_geodesic_distance)
        timed(f"geodesic_b{b}", lambda: geo(trav, goal))
print(json.dumps({"seconds": out, "digest": digest}))
'''


def _probe(tree: Path, args, channels: int) -> dict:
    cmd = [sys.executable, "-c", PROBE, str(tree.resolve()), ",".join(map(str, args.batches)), ",".join(args.ops),
           str(args.repeats), str(channels)]
    if args.cpu is not None:
        cmd = ["taskset", "-c", str(args.cpu), *cmd]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd="/", env=env).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--a", required=True, type=Path, help="source tree A (the baseline)")
    p.add_argument("--b", required=True, type=Path, help="source tree B")
    p.add_argument("--pairs", type=int, default=5)
    p.add_argument("--batches", type=int, nargs="+", default=[1, 8, 32])
    p.add_argument("--ops", nargs="+", default=["fuse", "fuse160", "frontiers", "geodesic"])
    p.add_argument("--repeats", type=int, default=5, help="timed calls per op and probe (median)")
    p.add_argument("--cpu", type=int, help="pin the probes to this core (taskset)")
    p.add_argument("--channels", type=int, default=20, help="map channels C of the fuse ops (4 + categories)")
    p.add_argument("--channels-b", type=int, help="B's map channels (default: --channels)")
    p.add_argument("--json", required=True)
    args = p.parse_args(argv)
    channels_b = args.channels if args.channels_b is None else args.channels_b
    pairs, digests = [], {}
    for k in range(args.pairs):
        runs = ((args.a, args.channels), (args.b, channels_b))
        first, second = runs if k % 2 == 0 else runs[::-1]  # alternate who goes first
        r1, r2 = _probe(first[0], args, first[1]), _probe(second[0], args, second[1])
        a, b = (r1, r2) if k % 2 == 0 else (r2, r1)
        pairs.append({"a": a["seconds"], "b": b["seconds"], "load_average_1m": os.getloadavg()[0]})
        digests = {"a": a["digest"], "b": b["digest"]}
        print(json.dumps(pairs[-1]), flush=True)
    ops = list(pairs[0]["a"])
    result = {
        "a": str(args.a), "b": str(args.b), "cpu": args.cpu, "repeats": args.repeats, "channels": args.channels,
        "channels_b": channels_b, "pairs": pairs,
        "median_s": {op: {"a": float(np.median([q["a"][op] for q in pairs])),
                          "b": float(np.median([q["b"][op] for q in pairs]))} for op in ops},
        "median_ratio_b_over_a": {op: float(np.median([q["b"][op] / q["a"][op] for q in pairs])) for op in ops},
        "same_outputs": {op: digests["a"][op] == digests["b"][op] for op in ops},
    }
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({"median_ratio_b_over_a": result["median_ratio_b_over_a"], "same_outputs": result["same_outputs"]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
