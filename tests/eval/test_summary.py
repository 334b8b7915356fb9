"""summarize / write_summary on hand-made records."""

from __future__ import annotations

import json
import math

from objnav_jax.config import load_config
from objnav_jax.eval.summary import failure_key, summarize, write_summary


def _rec(cat, success, spl, reason, steps, d=0.05):
    return {
        "episode_id": f"{cat}{steps}", "scene_id": "s", "object_category": cat, "success": success,
        "spl": spl, "soft_spl": spl / 2, "distance_to_goal": d, "num_steps": steps,
        "failure_reason": reason, "vlm_calls": 2, "vlm_fallbacks": 1, "wall_s": 1.0,
    }


def test_summary_numbers_and_files(tmp_path):
    cfg = load_config(None, ["agent.selector=nearest"])
    records = [
        _rec("bed", True, 0.5, None, 100),
        _rec("bed", False, 0.0, "max_steps", 500, d=3.0),
        _rec("chair", False, 0.0, "stopped_too_far", 40, d=1.0),
        _rec("chair", False, 0.0, "error: RuntimeError: boom", 10, d=math.inf),
    ]
    s = summarize(records, cfg, wall_s=13.0, model_stats={"embed": {"calls": 3}})
    assert s["episodes"] == 4
    assert s["success_rate"] == 0.25
    assert s["spl"] == 0.125
    assert s["soft_spl"] == 0.0625
    assert abs(s["distance_to_goal"] - (0.05 + 3.0 + 1.0) / 3) < 1e-9  # inf is left out
    assert s["per_category"]["bed"]["success_rate"] == 0.5
    assert s["per_category"]["chair"]["episodes"] == 2
    assert s["failure_reasons"] == {"error": 1, "max_steps": 1, "stopped_too_far": 1, "success": 1}
    assert s["env_steps"] == 650 and s["env_steps_per_s"] == 50.0
    assert s["vlm_calls"] == 8 and s["vlm_fallbacks"] == 4
    assert s["config"]["agent"]["selector"] == "nearest"
    assert s["model_stats"] == {"embed": {"calls": 3}}
    write_summary(tmp_path, s)
    back = json.loads((tmp_path / "summary.json").read_text())
    assert back["success_rate"] == 0.25
    md = (tmp_path / "summary.md").read_text()
    assert "| 4 | 25.0 | 0.125 |" in md and "| chair | 2 | 0.0 |" in md


def test_failure_key():
    assert failure_key(None) == "success"
    assert failure_key("error: KeyError: 'x'") == "error"
    assert failure_key("no_path") == "no_path"


def test_multi_floor_episodes_are_reported_apart():
    cfg = load_config(None)
    records = [
        _rec("bed", True, 0.5, None, 100),
        _rec("bed", False, 0.0, "max_steps", 500) | {"multi_floor": True},
        _rec("chair", True, 1.0, None, 40) | {"multi_floor": False},
    ]
    s = summarize(records, cfg, wall_s=1.0)
    assert s["multi_floor_episodes"] == 1
    assert s["single_floor"]["episodes"] == 2 and s["single_floor"]["success_rate"] == 1.0
    assert s["multi_floor"]["episodes"] == 1 and s["multi_floor"]["success_rate"] == 0.0
    assert "single_floor" not in summarize(records[:1], cfg, wall_s=1.0)
