"""``objnav-jax report`` through objnav_jax.cli.main: the files it writes, and bad input
(no episodes.jsonl, a torn last line, records of another version, different episode sets)
ending in one line and exit code 2 with nothing overwritten."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from objnav_jax.cli import main
from objnav_jax.report import write_report_or_warn


def _error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("objnav-jax: error: ")
    return err


def test_run_report_is_self_contained(make_run, capsys) -> None:
    run = make_run(n=30)
    assert main(["report", str(run)]) == 0
    html = (run / "report.html").read_text()
    assert "wrote" in capsys.readouterr().out
    # nothing is fetched at view time: no external URLs in src/href, no CDN
    assert not re.search(r"""(src|href)=['"]?(https?:)?//""", html)
    data = json.loads(re.search(r"id='episodes-data'>(.*?)</script>", html).group(1))
    assert len(data) == 30 and data[0]["media"]["png"].startswith("data:image/png;base64,")
    assert all(not row["media"] for row in data[2:])  # pictures only of the first two
    for reason in {r["fail"] for r in data} - {""}:
        assert f"#failure={reason}" in html
    assert html.count("<g id=\"trace-") == 30


def test_comparison_needs_out_and_writes_it(make_run, tmp_path: Path, capsys) -> None:
    a, b = make_run("a", n=20, seed=1), make_run("b", n=20, seed=2)
    assert main(["report", str(a), str(b)]) == 2
    assert "--out" in _error(capsys)
    out = tmp_path / "cmp" / "c.html"
    assert main(["report", str(a), str(b), "--out", str(out)]) == 0
    html = out.read_text()
    assert "Paired differences" in html and "Where the runs disagree most" in html


def test_runs_of_the_same_folder_name_are_told_apart(make_run, tmp_path: Path) -> None:
    a, b = make_run("x/lm", n=12, seed=1), make_run("y/lm", n=12, seed=2)
    assert main(["report", str(a), str(b), "--out", str(tmp_path / "c.html")]) == 0
    html = (tmp_path / "c.html").read_text()
    assert f"ΔSPL {b} (points)" in html and f"{a} vs {b}" in html


def _write(path: Path, text: str) -> None:
    path.write_text(text)


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda run: (run / "episodes.jsonl").unlink(), "no such file"),
        (lambda run: _write(run / "episodes.jsonl", (run / "episodes.jsonl").read_text()[:-40]), "torn last line"),
        (lambda run: _write(run / "episodes.jsonl", (run / "episodes.jsonl").read_text()
                            .replace('"soft_spl"', '"softspl"')), "no field 'soft_spl'"),
        (lambda run: _write(run / "episodes.jsonl", (run / "episodes.jsonl").read_text()
                            .replace('"success": true', '"success": 1')), "field 'success' is int"),
        (lambda run: _write(run / "episodes.jsonl", ""), "holds no episodes"),
        (lambda run: _write(run / "episodes.jsonl", (run / "episodes.jsonl").read_text() * 2), "recorded twice"),
    ],
    ids=["missing", "torn", "old-fields", "old-types", "empty", "duplicate"],
)
def test_bad_run_folders_exit_2_and_keep_the_old_report(make_run, capsys, damage, message) -> None:
    run = make_run(n=12)
    (run / "report.html").write_text("old report")
    damage(run)
    assert main(["report", str(run)]) == 2
    assert message in _error(capsys)
    assert (run / "report.html").read_text() == "old report"


def test_different_episode_sets_name_what_differs(make_run, tmp_path: Path, capsys) -> None:
    a, b = make_run("a", n=20), make_run("b", n=18)
    out = tmp_path / "c.html"
    out.write_text("old")
    assert main(["report", str(a), str(b), "--out", str(out)]) == 2
    err = _error(capsys)
    assert "hold different episodes" in err and "2 only in" in err and "synthetic/scene_0001.npz::18" in err
    assert out.read_text() == "old"


def test_the_eval_hook_only_warns(tmp_path: Path, caplog) -> None:
    assert write_report_or_warn(tmp_path) is None
    assert "report of" in caplog.text and "no such file" in caplog.text
