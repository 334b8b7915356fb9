"""Fixtures of the report tests: real records (tests/report/fixtures/episodes.jsonl, nine
episodes of a Table I run: successes and each failure reason) and synthetic runs made from them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from objnav_jax.report.synthetic import synthetic_records, write_synthetic_run

FIXTURE = Path(__file__).parent / "fixtures" / "episodes.jsonl"


@pytest.fixture(scope="session")
def templates() -> list[dict]:
    return [json.loads(line) for line in FIXTURE.read_text().splitlines()]


@pytest.fixture
def make_run(tmp_path: Path, templates):
    """make_run(name, n=60, seed=0) -> the folder of a synthetic run of n episodes."""

    def make(name: str = "run", n: int = 60, seed: int = 0) -> Path:
        return write_synthetic_run(tmp_path / name, synthetic_records(templates, n, seed=seed))

    return make
