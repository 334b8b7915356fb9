"""Paired A/B timing of the map ops of two objnav-jax source trees (e.g. before and after a
change of objnav_jax.maps): each pair runs ``--pairs`` times, A and B alternating in fresh
processes, and the JSON holds every median and the median of the per-pair time ratios B / A.

    .venv/bin/python scripts/bench_maps_ab.py --a /tmp/old_tree --b . --json results/bench_maps_ab.json

Ops (jitted, after two warm-up calls, median of 7): batched_fuse of 640 x 480 depth into 32
maps of 600 x 600; vmapped frontiers on 32 random 600 x 600 maps; batched_geodesic_distance on
8 random 600 x 600 maps. Both trees must have the public objnav_jax.maps surface of these names.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

PROBE = r'''
import json, sys, time
sys.path.insert(0, sys.argv[1])
import jax, jax.numpy as jnp, numpy as np
import objnav_jax.maps as maps
assert maps.__file__.startswith(sys.argv[1]), maps.__file__
B = 32
spec = maps.MapSpec(width=640, height=480)
rng = np.random.default_rng(0)
depth = jnp.asarray(rng.uniform(0.5, 5.0, (B, 480, 640)).astype(np.float32))
sem = jnp.asarray(rng.integers(0, 17, (B, 480, 640)).astype(np.int32))
pose = jnp.asarray(np.c_[rng.uniform(-2, 2, (B, 2)), rng.uniform(-3, 3, B)].astype(np.float32))
state = [jax.vmap(lambda _: maps.init_map(spec))(jnp.arange(B))]
explored = jnp.asarray(rng.random((B, 600, 600)) < 0.6)
free = explored & jnp.asarray(rng.random((B, 600, 600)) < 0.9)
front = jax.jit(jax.vmap(lambda f, e: maps.frontiers(f, e, max_frontiers=32, min_size=5)))
trav = jnp.asarray(rng.random((8, 600, 600)) < 0.97)
goal = jnp.zeros((8, 600, 600), bool).at[:, 300, 300].set(True)
geo = jax.jit(maps.batched_geodesic_distance)
def fuse():
    state[0] = maps.batched_fuse(spec, state[0], depth, sem, pose)
    return state[0]
out = {}
for name, f in [("fuse_b32", fuse), ("frontiers_b32", lambda: front(free, explored)), ("geodesic_b8", lambda: geo(trav, goal))]:
    jax.block_until_ready(f()); jax.block_until_ready(f())
    times = []
    for _ in range(7):
        t = time.perf_counter(); jax.block_until_ready(f()); times.append(time.perf_counter() - t)
    out[name] = float(np.median(times))
print(json.dumps(out))
'''


def _probe(tree: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", PROBE, str(tree.resolve())], check=True, capture_output=True,
                         text=True, cwd="/").stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--a", required=True, type=Path, help="source tree A (the baseline)")
    p.add_argument("--b", required=True, type=Path, help="source tree B")
    p.add_argument("--pairs", type=int, default=7)
    p.add_argument("--json", required=True)
    args = p.parse_args(argv)
    pairs = []
    for k in range(args.pairs):
        first, second = (args.a, args.b) if k % 2 == 0 else (args.b, args.a)  # alternate who goes first
        r1, r2 = _probe(first), _probe(second)
        a, b = (r1, r2) if k % 2 == 0 else (r2, r1)
        pairs.append({"a": a, "b": b})
        print(json.dumps(pairs[-1]), flush=True)
    ops = list(pairs[0]["a"])
    result = {
        "a": str(args.a), "b": str(args.b), "pairs": pairs,
        "median_s": {op: {"a": float(np.median([q["a"][op] for q in pairs])),
                          "b": float(np.median([q["b"][op] for q in pairs]))} for op in ops},
        "median_ratio_b_over_a": {op: float(np.median([q["b"][op] / q["a"][op] for q in pairs])) for op in ops},
    }
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result["median_ratio_b_over_a"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
