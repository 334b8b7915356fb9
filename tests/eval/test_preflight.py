"""One preflight before anything is written (objnav_jax/eval/preflight.py): each bad input is
one line on stderr and exit 2, and ``--out`` is left as it was, or not created. Each case below
used to write a folder first (a missing episode file left ``run.lock``; a wrong
``sim.scenes_dir`` exited 0 with every episode an error record)."""

from __future__ import annotations

from pathlib import Path

import pytest

from objnav_jax.cli import main
from objnav_jax.config import load_config
from objnav_jax.eval.preflight import preflight
from objnav_jax.sim.procedural.dataset import generate_dataset

REPO = Path(__file__).resolve().parents[2]
TINY = ["sim.width=64", "sim.height=48", "map.size_cells=160", "sim.max_steps=20", "eval.num_pictures=0",
        "eval.progress=false", "agent.selector=nearest"]


@pytest.fixture(scope="module")
def episodes_file(tmp_path_factory) -> Path:
    """Two scenes, four episodes, scenes under <root>/scenes."""
    root = tmp_path_factory.mktemp("pre")
    cfg = load_config(None, [f"sim.scenes_dir={root / 'scenes'}"])
    return generate_dataset(cfg, 2, 2, 3, root / "eps.json.gz")


def _eval(out: Path, *overrides: str, resume: bool = False) -> int:
    args = ["eval", "--config", str(REPO / "configs" / "procedural.yaml"), "--out", str(out)]
    for item in [*TINY, *overrides]:
        args += ["--set", item]
    return main(args + (["--resume"] if resume else []))


def _one_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_a_missing_episode_file_creates_no_folder(tmp_path, capsys):
    out = tmp_path / "out"
    assert _eval(out, f"dataset.path={tmp_path / 'nope.json.gz'}") == 2
    assert "nope.json.gz: episode file not found" in _one_line(capsys)
    assert not out.exists()


def test_a_wrong_scenes_dir_stops_before_the_run(episodes_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert _eval(out, f"dataset.path={episodes_file}", f"sim.scenes_dir={tmp_path / 'wrong'}") == 2
    line = _one_line(capsys)
    assert "scene file not found" in line and str(tmp_path / "wrong") in line and "2 episode(s)" in line
    assert not out.exists()


def test_a_failed_preflight_leaves_an_existing_run_as_it_was(episodes_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert _eval(out, f"dataset.path={episodes_file}", f"sim.scenes_dir={episodes_file.parent / 'scenes'}") == 0
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()}
    capsys.readouterr()
    assert _eval(out, f"dataset.path={episodes_file}", f"sim.scenes_dir={tmp_path / 'wrong'}", resume=True) == 2
    assert "scene file not found" in _one_line(capsys)
    assert {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()} == before


def test_a_selector_that_needs_a_vlm_is_refused_without_one(tmp_path, capsys):
    out = tmp_path / "out"
    assert _eval(out, "agent.selector=vlm", "vlm.backend=none") == 2
    assert "agent.selector=vlm needs a VLM" in _one_line(capsys)
    assert not out.exists()


def test_the_model_selectors_preflight_from_outside_the_repository(episodes_file, tmp_path, monkeypatch):
    """Was: ``vlm.target_descriptions_file=configs/target_descriptions.yaml: file not found``
    after ``--out`` already held a config, an empty episodes.jsonl and a summary."""
    monkeypatch.chdir(tmp_path)
    for name in ("value", "lm"):
        cfg = load_config(REPO / "configs" / "selectors" / f"{name}.yaml",
                          [f"dataset.path={episodes_file}", f"sim.scenes_dir={episodes_file.parent / 'scenes'}"])
        assert len(preflight(cfg)) == 4


# ------------------------------------------------------------------ goal categories (issue 27)


@pytest.fixture(scope="module")
def odd_categories(episodes_file, tmp_path_factory) -> Path:
    """The four episodes with episode 1 asking for 'spaceship' (no category of ours) and
    episode 2 for 'cushion' (MP3D's, id 18: channel 21)."""
    import dataclasses

    from objnav_jax.sim.episodes import read_episodes, write_episodes

    eps = read_episodes(episodes_file)
    eps[1] = dataclasses.replace(eps[1], object_category="spaceship")
    eps[2] = dataclasses.replace(eps[2], object_category="cushion")
    return write_episodes(tmp_path_factory.mktemp("odd") / "odd.json.gz", eps)


def test_an_unmapped_goal_category_is_one_line_naming_it_and_the_file(odd_categories, episodes_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert _eval(out, f"dataset.path={odd_categories}", f"sim.scenes_dir={episodes_file.parent / 'scenes'}") == 2
    line = _one_line(capsys)
    assert str(odd_categories) in line and "'spaceship' (1 episode(s): none of objnav-jax's categories)" in line
    assert "cushion" not in line  # auto gives the map cushion's channel
    assert not out.exists()


def test_a_map_too_narrow_for_a_goal_category_is_one_line_too(odd_categories, episodes_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert _eval(out, f"dataset.path={odd_categories}", f"sim.scenes_dir={episodes_file.parent / 'scenes'}",
                 "map.num_channels=20", "dataset.unmapped_categories=error") == 2
    line = _one_line(capsys)
    assert "'cushion' (1 episode(s): category id 18, beyond map.num_channels=20 (auto: 22))" in line
    assert not out.exists()


def test_skip_drops_the_unmapped_episodes_and_says_how_many(odd_categories, episodes_file, tmp_path, capsys):
    import json

    import yaml

    out = tmp_path / "out"
    assert _eval(out, f"dataset.path={odd_categories}", f"sim.scenes_dir={episodes_file.parent / 'scenes'}",
                 "dataset.unmapped_categories=skip") == 0
    assert "dropped 1 of 4 episodes" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["unmapped_categories"]["skipped_episodes"] == 1
    assert summary["unmapped_categories"]["by_category"] == {"spaceship": 1}
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert "spaceship" not in {r["object_category"] for r in records} and len(records) == 3
    # the run's map was resolved from the dataset: 4 + cushion's id 18
    assert yaml.safe_load((out / "config.yaml").read_text())["map"]["num_channels"] == 22


def test_auto_channels_follow_the_whole_dataset_not_max_episodes(odd_categories, episodes_file):
    from objnav_jax.eval.preflight import prepare

    base = [f"dataset.path={odd_categories}", f"sim.scenes_dir={episodes_file.parent / 'scenes'}",
            "dataset.unmapped_categories=skip"]
    assert prepare(load_config(None, base + ["dataset.max_episodes=1"])).cfg.map.num_channels == 22
    assert prepare(load_config(None, [f"dataset.path={episodes_file}",
                                      f"sim.scenes_dir={episodes_file.parent / 'scenes'}"])).cfg.map.num_channels == 20
