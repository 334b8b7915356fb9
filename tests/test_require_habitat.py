"""tests/conftest.py: with OBJNAV_REQUIRE_HABITAT=1 a habitat-sim skip fails, an intended one
("habitat-sim is installed ...") still skips, other skips are untouched; without it all skip.
Runs the real conftest in an inner pytest session (pytester)."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest_plugins = ["pytester"]

CONFTEST = Path(__file__).with_name("conftest.py")
MESSAGE = "OBJNAV_REQUIRE_HABITAT=1 but this habitat test skipped: habitat-sim is not importable"

INNER_TESTS = """
import pytest

def test_body_skip():
    pytest.skip("habitat-sim is not importable")

@pytest.mark.skipif(True, reason="habitat-sim is not importable")
def test_mark_skip():
    pass

@pytest.mark.skipif(True, reason="habitat-sim is installed here")
def test_intended_skip():
    pass

def test_data_skip():
    pytest.skip("HM3D ObjectNav data not found at data/x (docs/habitat.md)")

@pytest.mark.xfail(reason="habitat-sim bug")
def test_xfail():
    assert False

def test_passes():
    pass
"""


@pytest.fixture
def inner(pytester: pytest.Pytester) -> pytest.Pytester:
    pytester.makeconftest(CONFTEST.read_text())
    pytester.makepyfile(test_inner=INNER_TESTS)
    return pytester


def test_required_habitat_skips_fail(inner: pytest.Pytester, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OBJNAV_REQUIRE_HABITAT", "1")
    result = inner.runpytest("-rA")
    # the body skip fails, the skipif mark (setup phase) errors; both fail the run
    result.assert_outcomes(failed=1, errors=1, skipped=2, xfailed=1, passed=1)
    assert result.ret == pytest.ExitCode.TESTS_FAILED
    result.stdout.fnmatch_lines(["FAILED test_inner.py::test_body_skip - OBJNAV_REQUIRE_HABITAT=1 *"])
    result.stdout.fnmatch_lines(["ERROR test_inner.py::test_mark_skip - OBJNAV_REQUIRE_HABITAT=1 *"])
    assert result.stdout.lines.count(MESSAGE) == 2  # the full message, in the FAILURES and ERRORS sections
    result.stdout.fnmatch_lines(["SKIPPED [[]1[]] test_inner.py:*: habitat-sim is installed here"])
    result.stdout.fnmatch_lines(["SKIPPED [[]1[]] test_inner.py:*: HM3D ObjectNav data not found*"])


@pytest.mark.parametrize("value", [None, "0", ""])
def test_without_the_variable_they_skip(
    inner: pytest.Pytester, monkeypatch: pytest.MonkeyPatch, value
) -> None:
    if value is None:
        monkeypatch.delenv("OBJNAV_REQUIRE_HABITAT", raising=False)
    else:
        monkeypatch.setenv("OBJNAV_REQUIRE_HABITAT", value)
    result = inner.runpytest()
    result.assert_outcomes(skipped=4, xfailed=1, passed=1)
    assert result.ret == pytest.ExitCode.OK


def test_module_level_importorskip_fails(pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch) -> None:
    pytester.makeconftest(CONFTEST.read_text())
    pytester.makepyfile(
        test_mod='import pytest\npytest.importorskip("habitat_sim_missing_for_this_test")\n'
        "def test_x():\n    pass\n"
    )
    monkeypatch.delenv("OBJNAV_REQUIRE_HABITAT", raising=False)
    pytester.runpytest().assert_outcomes(skipped=1)
    monkeypatch.setenv("OBJNAV_REQUIRE_HABITAT", "1")
    result = pytester.runpytest()
    result.assert_outcomes(errors=1)
    result.stdout.fnmatch_lines(
        ["*OBJNAV_REQUIRE_HABITAT=1 but this habitat test skipped: could not import*"]
    )
