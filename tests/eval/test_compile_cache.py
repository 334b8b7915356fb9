"""JAX's persistent compilation cache (eval.compile_cache): a second process compiles nothing."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from objnav_jax.compile_cache import compile_cache_dir, enable_compile_cache

REPO = Path(__file__).resolve().parents[2]

RUN = """
import sys
from objnav_jax.config import load_config
from objnav_jax.eval.runner import BatchEvaluator
from objnav_jax.sim import load_episodes
cfg = load_config("configs/procedural.yaml", ["map.size_cells=240", "sim.max_steps=8", "sim.num_envs=1",
    "dataset.num_scenes=1", "dataset.episodes_per_scene=1", "eval.progress=false", "agent.selector=nearest",
    "eval.compile_cache=" + sys.argv[1]])
records = list(BatchEvaluator(cfg, num_envs=1).run(load_episodes(cfg)[:1]))
print(len(records))
"""


def _run(setting: str, tmp_path: Path) -> None:
    out = subprocess.run([sys.executable, "-c", RUN, setting], cwd=REPO, capture_output=True, text=True, timeout=600,
                         env={"HOME": str(tmp_path), "PATH": "/usr/bin:/bin", "XDG_CACHE_HOME": str(tmp_path / "xdg")})
    assert out.returncode == 0 and out.stdout.strip() == "1", out.stderr[-2000:]


@pytest.mark.slow
def test_second_run_reuses_every_compiled_program(tmp_path):
    cache = tmp_path / "jax-cache"
    _run(str(cache), tmp_path)
    first = sorted(p.name for p in cache.iterdir())
    assert len(first) >= 4  # the kernels of one step (perceive, frontiers, plan, act) at least
    _run(str(cache), tmp_path)
    assert sorted(p.name for p in cache.iterdir()) == first  # nothing compiled anew
    assert not (tmp_path / "xdg" / "objnav-jax" / "jax").exists()  # an explicit folder: nothing in the default one


def test_settings():
    assert enable_compile_cache("none") is None and compile_cache_dir("") is None
    assert compile_cache_dir("~/x") == Path.home() / "x"
    assert compile_cache_dir("auto").parts[-2:] == ("objnav-jax", "jax")
