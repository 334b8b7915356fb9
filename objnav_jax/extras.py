"""Optional dependencies: a one-line install hint when an extra is missing (pyproject.toml)."""

from __future__ import annotations

import importlib.util

from objnav_jax.errors import UserError

__all__ = ["require"]


def require(extra: str, *modules: str, purpose: str) -> None:
    """Raise a UserError naming the extra unless every module in ``modules`` is installed."""
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise UserError(
            f"{purpose} needs {', '.join(missing)}, which the core install leaves out: "
            f"pip install 'objnav-jax[{extra}]'"
        )
