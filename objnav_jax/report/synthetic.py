"""Synthetic runs for the report's benchmark and tests: records made from real ones.

Each synthetic record is a copy of a template record (a real line of ``episodes.jsonl``, so
it has every field and a real trajectory and trace) with a new episode id, scene and category,
its distances scaled and its SPL jittered; one in five carries a short ``vlm_log``.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np

from objnav_jax.categories import GOAL_CATEGORIES

__all__ = ["synthetic_records", "write_synthetic_run"]


def synthetic_records(templates: list[dict], n: int, per_scene: int = 10, seed: int = 0) -> list[dict]:
    """``n`` records over ceil(n / per_scene) scenes, drawn from ``templates``."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        r = copy.deepcopy(templates[int(rng.integers(len(templates)))])
        scale = float(rng.uniform(0.7, 1.3))
        r["episode_id"] = str(i)
        r["scene_id"] = f"synthetic/scene_{i // per_scene:04d}.npz"
        r["object_category"] = GOAL_CATEGORIES[int(rng.integers(len(GOAL_CATEGORIES)))]
        for key in ("geodesic_distance", "dataset_geodesic_distance", "distance_to_goal", "distance_to_object"):
            if r.get(key) is not None:
                r[key] = float(r[key]) * scale
        r["distance_to_goal_trace"] = [None if d is None else float(d) * scale for d in r["distance_to_goal_trace"]]
        if r["success"]:
            jitter = float(rng.uniform(0.8, 1.2))
            r["spl"] = min(float(r["spl"]) * jitter, 1.0)
            r["soft_spl"] = min(float(r["soft_spl"]) * jitter, 1.0)
        if rng.random() < 0.2:
            r["vlm_log"] = [{"step": int(s), "reply": f"Frontier {int(rng.integers(1, 6))}: the doorway may lead "
                             f"to a room with a {r['object_category']}.", "fallback": False}
                            for s in range(0, r["num_steps"], 40)]
            r["vlm_calls"] = len(r["vlm_log"])
        out.append(r)
    return out


def write_synthetic_run(out_dir: str | Path, records: list[dict], pictures: int = 2) -> Path:
    """A run folder like ``objnav-jax eval`` leaves: episodes.jsonl, summary.json and
    config.yaml of the default config, and a map-sized PNG for the first ``pictures`` records."""
    from PIL import Image

    from objnav_jax.config import dump_config, load_config
    from objnav_jax.eval.summary import summarize, write_summary

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = load_config(None)
    (out / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    write_summary(out, summarize(records, cfg))
    dump_config(cfg, out / "config.yaml")
    rng = np.random.default_rng(0)
    for index, r in enumerate(records[:pictures]):
        (out / "pictures").mkdir(exist_ok=True)
        pixels = rng.integers(0, 255, size=(240, 480, 3), dtype=np.uint8)
        Image.fromarray(pixels).save(out / "pictures" / f"{index:04d}_{r['episode_id']}.png")
    return out
