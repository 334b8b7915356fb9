"""Where habitat-sim is missing, a habitat config stops with exit code 2 and one line saying
how to install it; nothing outside objnav_jax/sim/habitat imports habitat_sim."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from objnav_jax.config import load_config
from objnav_jax.errors import UserError
from objnav_jax.sim.habitat import INSTALL_HINT, require_habitat_sim

REPO = Path(__file__).resolve().parents[2]
HINT = "habitat-sim is not installed: conda install habitat-sim withbullet headless -c conda-forge -c aihabitat"


@pytest.fixture
def no_habitat_sim(monkeypatch):
    """Make ``import habitat_sim`` fail even where it is installed."""
    monkeypatch.setitem(sys.modules, "habitat_sim", None)


def test_install_hint_is_the_documented_one() -> None:
    assert INSTALL_HINT == HINT


def test_require_habitat_sim_raises_user_error(no_habitat_sim) -> None:
    with pytest.raises(UserError) as err:
        require_habitat_sim()
    assert str(err.value) == HINT


def test_env_creation_raises_before_anything_else(no_habitat_sim) -> None:
    from objnav_jax.sim import make_env
    from objnav_jax.sim.habitat.env import HabitatEnv

    cfg = load_config(REPO / "configs" / "hm3d.yaml")
    with pytest.raises(UserError, match="^habitat-sim is not installed"):
        HabitatEnv(cfg, 2)
    with pytest.raises(UserError, match="^habitat-sim is not installed"):
        make_env(cfg)


def test_backend_modules_import_without_habitat_sim() -> None:
    code = (
        "import sys; sys.modules['habitat_sim'] = None\n"
        "import objnav_jax.sim.habitat, objnav_jax.sim.habitat.env, objnav_jax.sim.habitat.settings\n"
        "import objnav_jax.sim.habitat.semantics, objnav_jax.sim.habitat.convert\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr


@pytest.mark.skipif(importlib.util.find_spec("habitat_sim") is not None, reason="habitat-sim is installed here")
def test_cli_eval_exits_2_with_one_line(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "objnav_jax", "eval", "--config", "configs/hm3d.yaml", "--out", str(tmp_path / "out")],
        cwd=REPO,
        capture_output=True,
        check=False,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == [f"objnav-jax: error: {HINT}"]
