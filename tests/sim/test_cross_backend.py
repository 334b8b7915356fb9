"""habitat-sim and the built-in simulator agree on the same exported homes: scripts/cross_backend.py
at small sizes, parts 1-3 (geodesic distances, observations, actions) within the issue's
thresholds, and the agent (``nearest``, 6 episodes) within one episode of the same SR."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("habitat_sim")

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "cross_backend.py"
SMALL = ["--scenes", "2", "--per-scene", "3", "--poses", "12", "--forward-steps", "40", "--replays", "6",
         "--selectors", "nearest"]


@pytest.mark.slow
def test_backends_agree_on_exported_homes(tmp_path: Path) -> None:
    out = tmp_path / "cross_backend.json"
    proc = subprocess.run([sys.executable, str(SCRIPT), *SMALL, "--json", str(out), "--work", str(tmp_path / "work")],
                          check=False, cwd=REPO, capture_output=True, text=True, timeout=600)
    tail = (proc.stdout + proc.stderr)[-4000:]
    assert out.is_file(), tail
    report = json.loads(out.read_text())
    failed = {part: report[part] for part in ("geodesic", "observations", "actions") if not report[part]["pass"]}
    summary = {part: {k: v for k, v in sec.items() if not isinstance(v, (list, dict)) or k == "thresholds"}
               for part, sec in failed.items()}
    assert not failed, f"parts failing their thresholds: {json.dumps(summary, indent=1)}\n{proc.stdout[-2000:]}"
    # 6 episodes: one episode is 16.7 points, so the 5-point bound of the full run cannot apply;
    # a systematic fault (as depth-0 cracks were: SR 65 % on habitat, 95 % built-in) fails this
    nearest = report["agent"]["selectors"]["nearest"]
    assert abs(nearest["sr_diff_points"]) <= 100 / 6 + 1e-6, nearest["success_differs"]
    assert nearest["habitat"]["sr"] >= 4 / 6 and abs(nearest["spl_diff"]) <= 0.15, nearest
    assert report["observations"]["poses"] >= 12
    assert report["actions"]["replays"]["sequences"] == 6
    assert report["actions"]["forward"]["steps"] >= 36  # a few poses may find no cell both sims hold
    assert proc.returncode == 0, tail
