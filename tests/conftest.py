"""Test-suite hooks.

OBJNAV_REQUIRE_HABITAT=1 (set by .ci/run when it has installed a habitat-sim wheel): a test
skipped for a reason that concerns habitat-sim fails instead, so that CI with habitat-sim
cannot pass by silently skipping the habitat tests.

* "Concerns habitat-sim": the skip reason contains ``habitat-sim`` or ``habitat_sim``
  (case-insensitive; ``pytest.importorskip("habitat_sim")`` gives such a reason). A reason that
  only names other habitat things does not count, e.g. the HM3D data skip of
  tests/sim/test_env_contract.py ("HM3D ObjectNav data not found ... (docs/habitat.md)"): the
  data is not part of the wheel.
* Skips that are meant to happen *because* habitat-sim is installed keep skipping: their reason
  starts with one of ``INTENDED_HABITAT_SKIPS`` (today only "habitat-sim is installed", as in
  tests/sim/test_missing_habitat.py). A new intended skip uses such a reason or is added there.
* A skip in a test's body becomes a FAILED test, a ``skipif`` mark (setup phase) an ERROR, a
  module-level skip (e.g. ``importorskip`` at the top of a module) a collection error; the run
  fails in each case, with "OBJNAV_REQUIRE_HABITAT=1 but this habitat test skipped: <reason>".
  ``xfail`` is left alone.

Without the variable (or with any other value) nothing changes.
"""

from __future__ import annotations

import os
import re

import pytest

REQUIRE_ENV = "OBJNAV_REQUIRE_HABITAT"
INTENDED_HABITAT_SKIPS = ("habitat-sim is installed",)
_HABITAT_SIM = re.compile(r"habitat[-_]sim", re.IGNORECASE)


def _skip_reason(report: pytest.TestReport | pytest.CollectReport) -> str:
    longrepr = report.longrepr
    reason = longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else str(longrepr)
    return reason.removeprefix("Skipped: ")


def _require_habitat(report: pytest.TestReport | pytest.CollectReport) -> None:
    """Turn a skip concerning habitat-sim into a failure, in place, when REQUIRE_ENV is "1"."""
    if os.environ.get(REQUIRE_ENV) != "1" or not report.skipped or hasattr(report, "wasxfail"):
        return
    reason = _skip_reason(report)
    if _HABITAT_SIM.search(reason) and not reason.startswith(INTENDED_HABITAT_SKIPS):
        report.outcome = "failed"
        report.longrepr = f"{REQUIRE_ENV}=1 but this habitat test skipped: {reason}"


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> pytest.TestReport:
    report = yield
    _require_habitat(report)
    return report


@pytest.hookimpl(wrapper=True)
def pytest_make_collect_report(collector: pytest.Collector) -> pytest.CollectReport:
    report = yield
    _require_habitat(report)
    return report
