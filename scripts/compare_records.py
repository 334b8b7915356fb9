"""Records of every selector on the behaviour floor's 12 episodes, to hold a restructure to "the
records did not change".

    python scripts/compare_records.py --save results/records_floor.json      # before the change
    python scripts/compare_records.py --check results/records_floor.json     # after: exit 1 on a difference

Each variant (selector x driver x detection) runs the 12 episodes of tests/agent/test_behaviour_floor.py
(full-size map, 500 steps, habitat's success rule). A record is kept as the SHA-256 of its JSON
without ``wall_s`` (the only field that may differ between runs) and the measurements added
since the digests were pinned (``NOT_DIGESTED``: failure_cause, detection), trajectories and distance
traces included, beside a few fields to read a difference by. ``--full FILE`` also writes the
whole records (several MB; not for committing). ``vlm`` runs the tiny random-weight LLaVA of
scripts/make_tiny_vlm.py, whose nonsense replies exercise the fallbacks.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EPISODES = ["dataset.num_scenes=6", "dataset.episodes_per_scene=2", "dataset.seed=3", "eval.progress=false",
            "eval.num_pictures=0", "sim.num_envs=12"]
NOISY = ["detection.mode=noisy", "detection.miss_rate=0.3", "detection.false_positive_rate=0.02",
         "detection.offset_m=0.3"]
VARIANTS = {  # name -> overrides
    "random-host": ["agent.selector=random"],
    "nearest-host": ["agent.selector=nearest"],
    "value-host": ["agent.selector=value"],
    "lm-host": ["agent.selector=lm"],
    "oracle-host": ["agent.selector=oracle"],
    "vlm-host": ["agent.selector=vlm", "vlm.backend=transformers", "vlm.max_new_tokens=12"],
    "nearest-host-noisy": ["agent.selector=nearest", *NOISY],
    "lm-host-noisy": ["agent.selector=lm", *NOISY],
    "random-jit": ["agent.selector=random", "agent.rollout=jit"],
    "nearest-jit": ["agent.selector=nearest", "agent.rollout=jit"],
    "oracle-jit": ["agent.selector=oracle", "agent.rollout=jit"],
}
# fields added after results/records_floor.json was written (issue 25): measured beside the
# behaviour, not part of it, so the digest leaves them out and the pinned digests still hold
NOT_DIGESTED = ("wall_s", "failure_cause", "detection")
SHOWN = ("success", "spl", "num_steps", "collisions", "failure_reason", "vlm_calls")


def _tiny_vlm(folder: Path) -> str:
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_tiny_vlm", REPO / "scripts" / "make_tiny_vlm.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return str(module.build_tiny_vlm(folder))


def run_variant(name: str, overrides: list[str], vlm_dir: str) -> list[dict]:
    from objnav_jax.config import load_config
    from objnav_jax.eval.runner import BatchEvaluator
    from objnav_jax.sim import load_episodes

    extra = [f"vlm.model={vlm_dir}"] if "agent.selector=vlm" in overrides else []
    cfg = load_config(REPO / "configs" / "procedural.yaml", EPISODES + overrides + extra)
    episodes = load_episodes(cfg)
    evaluator = BatchEvaluator(cfg, num_envs=cfg.sim.num_envs)
    try:
        records = list(evaluator.run(episodes))
    finally:
        evaluator.close()
    return sorted(records, key=lambda r: (r["scene_id"], r["episode_id"]))


def digest(record: dict) -> dict:
    kept = {k: v for k, v in record.items() if k not in NOT_DIGESTED}
    text = json.dumps(kept, sort_keys=True, default=float)
    return {"sha256": hashlib.sha256(text.encode()).hexdigest(), **{k: record.get(k) for k in SHOWN}}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = p.add_mutually_exclusive_group(required=True)
    mode.add_argument("--save", type=Path, help="write the digests here")
    mode.add_argument("--check", type=Path, help="compare with digests written by --save")
    p.add_argument("--full", type=Path, help="also write the whole records (JSON)")
    p.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=list(VARIANTS))
    args = p.parse_args()
    want = json.loads(args.check.read_text())["variants"] if args.check else None
    got, full = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        vlm_dir = _tiny_vlm(Path(tmp) / "tiny_vlm") if any(v.startswith("vlm") for v in args.variants) else ""
        for name in args.variants:
            t0 = time.perf_counter()
            records = run_variant(name, VARIANTS[name], vlm_dir)
            full[name] = records
            got[name] = {f"{r['scene_id']}::{r['episode_id']}": digest(r) for r in records}
            print(f"{name}: {len(records)} records in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    if args.full:
        args.full.write_text(json.dumps(full))
    if args.save:
        args.save.parent.mkdir(parents=True, exist_ok=True)
        args.save.write_text(json.dumps({"episodes": EPISODES, "variants": got}, indent=1, sort_keys=True) + "\n")
        print(f"wrote {args.save}")
        return 0
    differ = 0
    for name in args.variants:
        if name not in want:
            print(f"{name}: not in {args.check}")
            differ += 1
            continue
        for key, d in got[name].items():
            w = want[name].get(key)
            if w is None or w["sha256"] != d["sha256"]:
                differ += 1
                fields = {k: (w.get(k) if w else None, d[k]) for k in SHOWN if not w or w.get(k) != d[k]}
                print(f"{name} {key}: differs {fields or '(in the trajectory or another field)'}")
    same = sum(len(v) for v in got.values()) - differ
    print(f"{same} records identical, {differ} differ ({len(args.variants)} variants)")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
