"""The house rules on imports (docs/CONTRACTS.md), checked on the source tree.

* ``objnav_jax.maps`` imports only jax, numpy, the standard library and itself (a library of its own);
* only ``workers/`` imports ray; only ``objnav_jax/sim/habitat/`` imports habitat_sim;
* only ``objnav_jax/models/`` imports torch and transformers, and never at module level
  (importing the package stays cheap).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "objnav_jax"
STDLIB = set(sys.stdlib_module_names)


def _imports(path: Path, full: bool = False) -> list[tuple[str, bool]]:
    """(top-level module, or the full dotted name with ``full``; at module level?) for every
    import in a file that runs (``if TYPE_CHECKING:`` blocks do not)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    top_level = {id(node) for node in tree.body}
    # imports under `if TYPE_CHECKING:` at module level do not run
    for node in tree.body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            top_level.update(id(n) for n in ast.walk(node))
            for n in ast.walk(node):
                if isinstance(n, (ast.Import, ast.ImportFrom)):
                    n.type_checking = True  # type: ignore[attr-defined]
    found = []
    for node in ast.walk(tree):
        if getattr(node, "type_checking", False):
            continue
        if isinstance(node, ast.Import):
            found += [(a.name if full else a.name.split(".")[0], id(node) in top_level) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.module if full else node.module.split(".")[0], id(node) in top_level))
    return found


def _files(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)


def test_maps_imports_only_jax_and_numpy() -> None:
    allowed = {"jax", "jaxlib", "numpy", "objnav_jax"} | STDLIB
    bad = [
        f"{p.relative_to(REPO)}: {mod}"
        for p in _files(PACKAGE / "maps")
        for mod, _ in _imports(p)
        if mod not in allowed
    ]
    assert not bad, bad


def test_maps_does_not_import_the_rest_of_the_package() -> None:
    """maps is a library of its own: no config, agent, eval, models, sim, errors or categories."""
    allowed = ("objnav_jax.maps",)
    bad = [
        f"{p.relative_to(REPO)}: {mod}"
        for p in _files(PACKAGE / "maps")
        for mod, _ in _imports(p, full=True)
        if mod.startswith("objnav_jax") and not mod.startswith(allowed)
    ]
    assert not bad, bad


@pytest.mark.parametrize(
    "module, home",
    [("ray", None), ("habitat_sim", PACKAGE / "sim" / "habitat"), ("torch", PACKAGE / "models"),
     ("transformers", PACKAGE / "models")],
)
def test_heavy_imports_stay_in_their_package(module: str, home: Path | None) -> None:
    bad = []
    for p in _files(PACKAGE):
        inside = home is not None and home in p.parents
        for mod, at_top in _imports(p):
            if mod != module:
                continue
            if not inside:
                bad.append(f"{p.relative_to(REPO)} imports {module}")
            elif at_top and module in ("torch", "transformers", "habitat_sim"):
                bad.append(f"{p.relative_to(REPO)} imports {module} at module level")
    assert not bad, bad


def test_importing_the_package_is_cheap() -> None:
    code = (
        "import sys, objnav_jax, objnav_jax.config, objnav_jax.sim, objnav_jax.models, objnav_jax.eval;"
        "heavy = [m for m in ('torch', 'transformers', 'ray', 'habitat_sim') if m in sys.modules];"
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""
