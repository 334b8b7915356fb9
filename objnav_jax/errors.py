"""User-facing errors: the CLI prints ``str(err)`` on one line and exits with code 2."""

from __future__ import annotations

__all__ = ["UserError"]


class UserError(Exception):
    """Bad input (config, episode file, scene, model path): a one-line message, no traceback."""
