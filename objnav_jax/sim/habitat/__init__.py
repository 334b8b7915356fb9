"""The habitat-sim backend: ``env.HabitatEnv(cfg, num_envs)`` implements ``BatchedEnv``.

Only this package imports ``habitat_sim``, and only inside functions: importing
``objnav_jax.sim.habitat`` (settings, semantics, conversion) works without it.
``require_habitat_sim()`` is the one gate: where habitat-sim is missing it raises a
``UserError`` whose one-line message says how to install it (the CLI exits 2).
"""

from __future__ import annotations

from types import ModuleType

from objnav_jax.errors import UserError

__all__ = ["INSTALL_HINT", "require_habitat_sim"]

INSTALL_HINT = "habitat-sim is not installed: conda install habitat-sim withbullet headless -c conda-forge -c aihabitat"


def require_habitat_sim() -> ModuleType:
    """The ``habitat_sim`` module, or UserError(INSTALL_HINT) when it cannot be imported."""
    try:
        import habitat_sim
    except ImportError:
        raise UserError(INSTALL_HINT) from None
    return habitat_sim
