"""Evaluation test hooks: the run identity's code version is pinned (``OBJNAV_CODE_VERSION``),
so that a commit landing in a shared checkout between a run and its ``--resume`` in one test
doesn't make them two runs."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _pinned_code_version(monkeypatch):
    monkeypatch.setenv("OBJNAV_CODE_VERSION", "tests")
