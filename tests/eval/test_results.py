"""episodes.jsonl: each episode once, valid after a kill mid-write, resumable."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from objnav_jax.errors import UserError
from objnav_jax.eval.results import ResultsWriter, episode_key, read_records


def _rec(i: int, scene: str = "s.npz", **extra) -> dict:
    return {"episode_id": str(i), "scene_id": scene, "success": i % 2 == 0, **extra}


def test_each_episode_is_written_once(tmp_path: Path) -> None:
    with ResultsWriter(tmp_path) as w:
        assert w.write(_rec(0)) and w.write(_rec(1))
        assert not w.write(_rec(0))
        # the same episode id in another scene is another episode (habitat content/ files)
        assert w.write(_rec(0, scene="other.npz"))
    lines = (tmp_path / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 3
    assert [episode_key(json.loads(x)) for x in lines] == ["s.npz::0", "s.npz::1", "other.npz::0"]


def test_existing_results_are_never_overwritten_without_resume(tmp_path: Path) -> None:
    with ResultsWriter(tmp_path) as w:
        w.write(_rec(0))
    with pytest.raises(UserError, match="--resume"):
        ResultsWriter(tmp_path)
    assert len(read_records(tmp_path / "episodes.jsonl")) == 1


def test_truncated_last_line_is_dropped_and_resume_completes(tmp_path: Path) -> None:
    with ResultsWriter(tmp_path) as w:
        w.write(_rec(0))
        w.write(_rec(1))
    path = tmp_path / "episodes.jsonl"
    with path.open("ab") as f:  # a kill in the middle of a write
        f.write(b'{"episode_id": "2", "scene_id": "s.n')
    assert [r["episode_id"] for r in read_records(path)] == ["0", "1"]
    with ResultsWriter(tmp_path, resume=True) as w:
        assert w.done == {"s.npz::0", "s.npz::1"}
        assert not w.write(_rec(1))
        assert w.write(_rec(2))
    records = [json.loads(x) for x in path.read_text().splitlines()]
    assert [r["episode_id"] for r in records] == ["0", "1", "2"]


def test_non_finite_values_become_null(tmp_path: Path) -> None:
    with ResultsWriter(tmp_path) as w:
        w.write(_rec(0, distance_to_goal=math.inf, trace=[1.0, math.nan]))
    line = (tmp_path / "episodes.jsonl").read_text()
    assert "Infinity" not in line and "NaN" not in line
    rec = json.loads(line)
    assert rec["distance_to_goal"] is None and rec["trace"] == [1.0, None]
