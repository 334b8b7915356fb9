"""Benchmark semantic map fusion: objnav-jax vs a per-env numpy reference vs a torch-batched
SemExp-style reference, on the same room-like 640x480 observations and 600x600x20 maps.

Implementations are interleaved within each repeat (the machine is shared and noisy); the
figures are medians of env-steps per second. Also measured, at the first batch size: our
update window vs the full map, the three scatter flavours, and vmap vs a Python loop over
single-env calls; and the value-map update, ``batched_update_value`` vs ``vmap``.

    .venv/bin/python scripts/bench_maps_fusion.py --json bench_fusion.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference_fusion import TorchSemExpFusion, fuse_numpy, synthetic_observation

from objnav_jax.maps import MapSpec, batched_fuse, batched_update_value, fuse, init_map

# internals this benchmark compares against the public ops (it is their only user)
from objnav_jax.maps._fusion import fuse_window, merge_window, window_update
from objnav_jax.maps._value import update_value_single

__all__ = ["bench_fusion", "bench_value"]

SPEC = MapSpec(rows=600, cols=600, num_channels=20, width=640, height=480)


def _inputs(spec: MapSpec, batch: int, seed: int):
    rng = np.random.default_rng(seed)
    obs = [synthetic_observation(spec, rng) for _ in range(batch)]
    depth, semantic, pose = (np.stack(x) for x in zip(*obs))
    return depth, semantic, pose


def _looped(spec: MapSpec, shape, splat):
    """batched_fuse's structure (one jit, fori_loop over envs) with another window / scatter."""

    def run(states, depth, semantic, pose):
        def body(i, grid):
            origin, new = window_update(spec, depth[i], semantic[i], pose[i], shape, splat)
            return merge_window(grid, (i,), origin, new)

        return states._replace(grid=jax.lax.fori_loop(0, depth.shape[0], body, states.grid))

    return jax.jit(run, donate_argnums=0)


def _vmapped(spec: MapSpec):
    """Plain ``jax.vmap`` of the single-env update (without fuse's custom batching rule)."""
    fn = partial(fuse_window, spec, shape=spec.window_shape, splat="set")
    return jax.jit(jax.vmap(fn), donate_argnums=0)


def _init_batch(spec: MapSpec, batch: int):
    return jax.vmap(lambda _: init_map(spec))(jnp.arange(batch))


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def _interleaved_rates(impls: dict, batch: int, repeats: int) -> dict:
    """Warm every implementation up, then time them in turn ``repeats`` times: env-steps/s medians."""
    for fn in impls.values():  # compile and warm up outside the timed region
        fn()
    times = {name: [] for name in impls}
    for _ in range(repeats):
        for name, fn in impls.items():
            times[name].append(_timed(fn))
    return {name: batch / float(np.median(t)) for name, t in times.items()}


def _fusion_batch(spec: MapSpec, batch: int, repeats: int, seed: int, variants: list, torch_fuse, single) -> dict:
    import torch

    depth, semantic, pose = _inputs(spec, batch, seed + batch)
    d, s, p = jnp.asarray(depth), jnp.asarray(semantic), jnp.asarray(pose)
    td, ts, tp = torch.from_numpy(depth), torch.from_numpy(semantic.astype(np.int64)), torch.from_numpy(pose)
    box = {"states": _init_batch(spec, batch), "loop": [init_map(spec) for _ in range(batch)]}
    np_grids = [np.zeros((spec.num_channels, spec.rows, spec.cols), np.uint8) for _ in range(batch)]
    torch_grid = torch.zeros(batch, spec.num_channels, spec.rows, spec.cols, dtype=torch.uint8)

    def ours():
        box["states"] = batched_fuse(spec, box["states"], d, s, p)
        box["states"].grid.block_until_ready()

    def ours_loop():
        box["loop"] = [single(spec, st, d[i], s[i], p[i]) for i, st in enumerate(box["loop"])]
        box["loop"][-1].grid.block_until_ready()

    def ref_numpy():
        for i in range(batch):
            np_grids[i] = fuse_numpy(spec, np_grids[i], depth[i], semantic[i], pose[i])

    def ref_torch():
        torch_fuse(torch_grid, td, ts, tp)

    def variant(fn, key):
        box[key] = _init_batch(spec, batch)

        def run():
            box[key] = fn(box[key], d, s, p)
            box[key].grid.block_until_ready()

        return run

    impls = {"ours": ours, "ours_python_loop": ours_loop, "numpy": ref_numpy, "torch": ref_torch}
    impls.update({name: variant(fn, name) for name, fn in variants})
    rates = _interleaved_rates(impls, batch, repeats)
    return {
        "env_steps_per_s": {k: round(v, 2) for k, v in rates.items()},
        "speedup_vs_numpy": round(rates["ours"] / rates["numpy"], 2),
        "speedup_vs_torch": round(rates["ours"] / rates["torch"], 2),
        "ours_over_vmap": round(rates["ours"] / rates["ours_vmap"], 2),
        "ours_over_python_loop": round(rates["ours"] / rates["ours_python_loop"], 2),
    }


def bench_fusion(batch_sizes=(1, 8, 32), repeats: int = 5, seed: int = 0, spec: MapSpec = SPEC) -> dict:
    """Env-steps/s per implementation and batch size (medians over ``repeats``), speedups of
    ours (``batched_fuse``) over the numpy and torch references, and the design variants (at
    the first batch size)."""
    import torch

    torch_fuse = TorchSemExpFusion(spec)
    single = jax.jit(fuse, static_argnums=0, donate_argnums=1)
    out: dict = {
        "spec": {"map": [spec.rows, spec.cols, spec.num_channels], "image": [spec.height, spec.width],
                 "window": list(spec.window_shape)},
        "device": jax.devices()[0].device_kind,
        "torch_threads": torch.get_num_threads(),
        "batches": {},
    }
    for bi, batch in enumerate(batch_sizes):
        variants = [("ours_vmap", _vmapped(spec))]
        if bi == 0:
            variants += [
                ("window_scatter_max", _looped(spec, spec.window_shape, "max")),
                ("window_scatter_add", _looped(spec, spec.window_shape, "add")),
                ("full_map_scatter_set", _looped(spec, (spec.rows, spec.cols), "set")),
            ]
        out["batches"][str(batch)] = _fusion_batch(spec, batch, repeats, seed, variants, torch_fuse, single)
    return out


def _value_batch(spec: MapSpec, batch: int, repeats: int, seed: int, vmapped) -> dict:
    depth, _, pose = _inputs(spec, batch, seed + batch)
    d, p = jnp.asarray(depth), jnp.asarray(pose)
    score = jnp.linspace(0.1, 0.9, batch, dtype=jnp.float32)
    decay = jnp.full((batch,), 0.1, jnp.float32)
    box = {"ours": _init_batch(spec, batch), "vmap": _init_batch(spec, batch)}

    def ours():
        box["ours"] = batched_update_value(spec, box["ours"], score, d, p, decay)
        box["ours"].value.block_until_ready()

    def vmap():
        box["vmap"] = vmapped(box["vmap"], score, d, p, decay)
        box["vmap"].value.block_until_ready()

    rates = _interleaved_rates({"ours": ours, "vmap": vmap}, batch, repeats)
    return {
        "env_steps_per_s": {k: round(v, 2) for k, v in rates.items()},
        "ours_over_vmap": round(rates["ours"] / rates["vmap"], 2),
    }


def bench_value(batch_sizes=(1, 8, 32), repeats: int = 5, seed: int = 0, spec: MapSpec = SPEC) -> dict:
    """Env-steps/s of ``batched_update_value`` (decay mode) vs a plain ``jax.vmap`` of the
    single-env update (without update_value's custom batching rule)."""
    vmapped = jax.jit(jax.vmap(partial(update_value_single, spec, "decay")), donate_argnums=0)
    return {"batches": {str(b): _value_batch(spec, b, repeats, seed, vmapped) for b in batch_sizes}}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 8, 32])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=str, default="", help="write the result here")
    ap.add_argument("--no-value", action="store_true", help="skip the value-map update benchmark")
    args = ap.parse_args(argv)
    result = bench_fusion(tuple(args.batch_sizes), args.repeats, args.seed)
    if not args.no_value:
        result["value_update"] = bench_value(tuple(args.batch_sizes), args.repeats, args.seed)
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
