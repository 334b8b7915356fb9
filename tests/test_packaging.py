"""The built wheel: only the project's own top-level names, every package folder included."""

from __future__ import annotations

import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
OWN_TOP_LEVEL = {"objnav_jax", "objnav_jax_workers"}


def _declared_packages() -> list[str]:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]


def test_every_package_folder_is_declared():
    """A new subpackage missing from pyproject's list would be missing from the wheel."""
    found = set()
    for init in [*(REPO / "objnav_jax").rglob("__init__.py"), *(REPO / "workers").rglob("__init__.py")]:
        parts = list(init.parent.relative_to(REPO).parts)
        if parts[0] == "workers":
            parts[0] = "objnav_jax_workers"
        found.add(".".join(parts))
    assert found == set(_declared_packages())


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(REPO)],
        check=True,
        capture_output=True,
    )
    (path,) = out.glob("objnav_jax-*.whl")
    return path


def test_wheel_top_level_names_are_the_projects_own(wheel):
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
        assert top == OWN_TOP_LEVEL, top
        assert "objnav_jax_workers/driver.py" in names
        assert not any(n.startswith("workers/") for n in names)
        top_level_txt = [n for n in names if n.endswith(".dist-info/top_level.txt")]
        if top_level_txt:
            assert set(zf.read(top_level_txt[0]).decode().split()) <= OWN_TOP_LEVEL
