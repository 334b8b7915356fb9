"""SIGTERM to a single-process evaluation: no new episode starts, the running ones finish within
``eval.term_grace_s``, the summary covers every record, the lock is released, exit 143; the
records are each once and ``--resume`` completes the run."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from objnav_jax.cli import main
from objnav_jax.eval.results import episode_key, read_records
from objnav_jax.eval.run_lock import RunLock
from tests.eval.test_run_lock import _args


def _sigterm_after(out: Path, n: int, seen: list) -> threading.Thread:
    """A thread that sends this process SIGTERM once ``out`` holds ``n`` records."""

    def watch():
        deadline = time.monotonic() + 300
        while len(read_records(out / "episodes.jsonl")) < n and time.monotonic() < deadline:
            time.sleep(0.05)
        seen.append((len(read_records(out / "episodes.jsonl")), time.monotonic()))
        os.kill(os.getpid(), signal.SIGTERM)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


@pytest.mark.parametrize(
    "grace, overrides",
    [(60.0, ()), (0.0, ("sim.max_steps=400",))],  # the running episodes finish / are cut at once
    ids=["episodes-finish", "grace-over"],
)
def test_sigterm_writes_the_summary_releases_the_lock_and_resume_completes(tmp_path, capsys, grace, overrides):
    """In this process (the handler runs in the main thread, as in the CLI's)."""
    out = tmp_path / "run"
    args = _args(out, overrides=(*overrides, f"eval.term_grace_s={grace}"))
    seen: list = []
    thread = _sigterm_after(out, 1, seen)
    assert main(args) == 143
    took = time.monotonic() - seen[0][1]
    thread.join(5)
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and "terminated (SIGTERM" in err.splitlines()[-1]
    records = read_records(out / "episodes.jsonl")
    keys = [episode_key(r) for r in records]
    assert len(keys) == len(set(keys)) and seen[0][0] <= len(keys) < 6
    summary = json.loads((out / "summary.json").read_text())
    assert summary["terminated"] is True and summary["episodes"] == len(records)
    if grace == 0.0:
        assert took < 30
    else:  # the 2 slots running at SIGTERM finished, nothing started after it
        assert len(records) <= seen[0][0] + 2
    RunLock(out).acquire().release()  # released
    assert main([*args, "--resume"]) == 0
    keys = [episode_key(r) for r in read_records(out / "episodes.jsonl")]
    assert len(keys) == 6 and len(set(keys)) == 6
    assert json.loads((out / "summary.json").read_text())["terminated"] is False
