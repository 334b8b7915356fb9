"""The core install on its own: a fresh virtual environment with only ``pip install .`` (no
extras) brings no torch, transformers, ray or OpenCV, and runs examples/maps_quickstart.py."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LEFT_OUT = ("torch", "transformers", "ray", "opencv-python-headless", "opencv-python", "tokenizers")

pytestmark = pytest.mark.slow


def _run(*cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=900, **kw)


@pytest.fixture(scope="module")
def core_venv(tmp_path_factory) -> Path:
    """A venv holding ``pip install <a copy of the repository>`` (the copy keeps build/ out of the checkout)."""
    root = tmp_path_factory.mktemp("core")
    src = root / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, src / name)
    for name in ("objnav_jax", "workers"):
        shutil.copytree(REPO / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    venv = root / "venv"
    _run(sys.executable, "-m", "venv", str(venv))
    try:
        _run(str(venv / "bin" / "pip"), "install", "-q", str(src))
    except subprocess.CalledProcessError as err:
        pytest.fail(f"pip install . failed: {err.stderr[-2000:]}")
    return venv


def test_core_install_leaves_out_the_heavy_extras(core_venv):
    listed = _run(str(core_venv / "bin" / "pip"), "list", "--format=freeze").stdout.lower()
    installed = {line.split("==")[0] for line in listed.splitlines()}
    assert "objnav-jax" in installed and "jax" in installed
    assert not installed & set(LEFT_OUT), sorted(installed & set(LEFT_OUT))


def test_quickstart_runs_on_the_core_install(core_venv, tmp_path):
    png = tmp_path / "map.png"
    out = _run(str(core_venv / "bin" / "python"), str(REPO / "examples" / "maps_quickstart.py"), "--out", str(png),
               cwd=tmp_path).stdout
    assert "next action:" in out and png.stat().st_size > 1000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_missing_extra_is_a_one_line_hint(core_venv, tmp_path):
    """--ray without the ray extra: exit 2 and the pip command, no traceback."""
    proc = subprocess.run(
        [str(core_venv / "bin" / "objnav-jax"), "eval", "--config", str(REPO / "configs" / "procedural.yaml"),
         "--out", str(tmp_path / "run"), "--episodes", "1", "--ray"],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "objnav-jax: error: --ray needs ray, which the core install leaves out: pip install 'objnav-jax[ray]'"
    ]


def test_core_install_evaluates_a_selector_without_models(core_venv, tmp_path):
    """eval with `nearest` on the built-in simulator needs no extra: records and a summary."""
    out = tmp_path / "run"
    proc = subprocess.run(
        [str(core_venv / "bin" / "objnav-jax"), "eval", "--config", str(REPO / "configs" / "selectors" / "frontier_nearest.yaml"),
         "--out", str(out), "--episodes", "2", "--set", "sim.num_envs=2", "--set", "eval.num_pictures=1",
         "--set", "dataset.num_scenes=1", "--set", "dataset.episodes_per_scene=2"],
        capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 2
    assert (out / "summary.json").is_file() and list((out / "pictures").glob("*.png"))
