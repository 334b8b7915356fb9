"""Where ``maps.frontiers`` spends its time, stage by stage, on bench_maps.py's layout families.

    taskset -c 1 .venv/bin/python scripts/profile_frontiers.py --json results/profile_frontiers.json

Each stage is timed as the pipeline cut after it: the dense bit stream of frontier cells
(``bits``, batched), then per map (``lax.map``) its running popcount and truncation, the
compaction to a list in raster order, the 4 links per cell, the FastSV labels, and the sizes,
centroids and top-K (``components``, the rest of the op). A cut writes its stage's result out,
and a stage's cost is the difference from the cut before it. Only the maps of the capacity tier
most maps of the batch take are profiled, at that tier (the op picks a tier per map), and the
whole op (``jax.vmap(frontiers)``) is timed on the same maps. The calls are timed in interleaved
rounds; medians, in ms per map. The cuts' sum comes out above the op's time (~1.3x here): what
a cut writes out, and XLA fuses differently across a cut, so read the stages as shares, not as
absolute costs. Also reported: FastSV's rounds per map (the last changes nothing: it is the
test that ends the loop).

A process's speed on this machine varies by up to 1.7x from one process to the next
(results/bench_maps_aa_issue28_r5.json): compare the stages of one run with each other, not
with another run's.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "scripts")]

STAGES = ("bits", "popcount", "compaction", "links", "labels", "components")


def _truncated(bits):
    """Per map, the op's first step on a bit stream u32 [W]: (the stream cut to its first
    DEFAULT_MAX_CELLS cells, its running popcount i32 [W], the cell count i32 [])."""
    from objnav_jax.maps import _frontiers as fr

    return fr._first_cells(bits, fr.DEFAULT_MAX_CELLS)[:3]


def _per_map(stage: str, cap: int, shape: tuple[int, int]):
    """The per-map stages after the truncation, up to ``stage``, on (bits, running, count) of
    :func:`_truncated` (the op hands its tier these, materialised, as the operands of a
    ``lax.switch``): the stage's result, which ``lax.map`` writes out (``rounds``: FastSV's
    rounds i32 [])."""
    import jax.numpy as jnp

    from objnav_jax.maps import _frontiers as fr

    def one(arg):
        bits, running, count = arg
        if stage == "components":
            return fr._grouped(bits, running, count, shape, cap, 32, 5)
        excl, lin, in_list = fr._listed(bits, running, count, jnp.arange(cap, dtype=jnp.int32))
        if stage == "compaction":
            return lin
        links = fr._links(bits, excl, lin, in_list, shape)
        if stage == "links":
            return links
        if stage == "rounds":
            return fr._labels(links, count_rounds=True)[1]
        return fr._labels(links)

    return one


def profile(family: str, batch: int, repeats: int, seed: int) -> dict:
    """Stage costs (ms per map) and FastSV rounds of one batch of one layout family."""
    import jax
    import numpy as np
    from bench_maps import _frontier_inputs
    from jax import lax

    from objnav_jax.maps import _frontiers as fr
    from objnav_jax.maps import frontiers

    free, explored = (jax.device_put(x) for x in _frontier_inputs(batch, seed, family))
    shape = tuple(free.shape[1:])
    bits_of = jax.jit(jax.vmap(fr._frontier_bits))
    bits = bits_of(free, explored)
    cells = np.asarray(jax.jit(jax.vmap(lambda b: fr._running_popcount(b)[-1]))(bits))
    caps = fr._tiers(32, fr.DEFAULT_MAX_CELLS)
    tier = np.searchsorted(np.asarray(caps[:-1]), np.minimum(cells, caps[-1]), side="left")
    common = np.bincount(tier).argmax()  # the op's tier of most maps: only they are profiled
    cap, keep = caps[common], np.flatnonzero(tier == common)
    free, explored, bits, cells = free[keep], explored[keep], bits[keep], cells[keep]
    batch = len(keep)
    truncate = jax.jit(lambda b: lax.map(_truncated, b))
    listed = truncate(bits)
    calls = {"bits": (bits_of, (free, explored)), "popcount": (truncate, (bits,)),
             "op": (jax.jit(jax.vmap(frontiers)), (free, explored))}
    for stage in STAGES[2:]:
        calls[stage] = (jax.jit(lambda x, s=stage: lax.map(_per_map(s, cap, shape), x)), (listed,))
    for fn, args in calls.values():
        jax.block_until_ready(fn(*args))
    times: dict = {name: [] for name in calls}
    for _ in range(repeats):
        for name, (fn, args) in calls.items():
            t0 = time.perf_counter()
            jax.block_until_ready(fn(*args))
            times[name].append(time.perf_counter() - t0)
    ms = {name: 1000 * statistics.median(ts) / batch for name, ts in times.items()}
    cut = [ms[s] for s in STAGES[2:]]
    stages = {"bits": ms["bits"], "popcount": ms["popcount"], "compaction": cut[0],
              **{s: b - a for s, a, b in zip(STAGES[3:], cut, cut[1:])}}
    rounds = np.asarray(jax.jit(lambda x: lax.map(_per_map("rounds", cap, shape), x))(listed))
    return {
        "family": family, "maps": batch, "capacity": cap,
        "frontier_cells": {"mean": float(cells.mean()), "max": int(cells.max())},
        "ms_per_map": {k: round(v, 4) for k, v in stages.items()},
        "stages_sum_ms": round(ms["bits"] + ms["popcount"] + cut[-1], 4), "op_ms_per_map": round(ms["op"], 4),
        "fastsv_rounds": {"mean": float(rounds.mean()), "min": int(rounds.min()), "max": int(rounds.max())},
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", help="write the result here")
    p.add_argument("--families", nargs="+", choices=["apartment", "maze", "open"], default=["apartment", "maze", "open"])
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--repeats", type=int, default=11)
    p.add_argument("--seed", type=int, help="input seed (default: bench_maps.py's for this batch)")
    args = p.parse_args(argv)
    import jax

    seed = args.batch if args.seed is None else args.seed  # bench_maps.py: seed 0 + batch
    rows = []
    for family in args.families:
        rows.append(profile(family, args.batch, args.repeats, seed))
        print(json.dumps(rows[-1]), flush=True)
    result = {"device": jax.default_backend(), "jax": jax.__version__, "repeats": args.repeats,
              "load_average_1m": os.getloadavg()[0], "rows": rows}
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
