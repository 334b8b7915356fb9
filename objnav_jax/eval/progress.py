"""The run's progress bar (local and Ray runs alike): episodes done, SR, SPL, env-steps/s."""

from __future__ import annotations

import time

import numpy as np

from objnav_jax.config import Config

__all__ = ["RunProgress"]


class RunProgress:
    """A tqdm bar over ``total`` episodes (off with ``eval.progress=false``)."""

    def __init__(self, cfg: Config, total: int):
        from tqdm import tqdm

        self.bar = tqdm(total=total, disable=not cfg.eval.progress, unit="ep", dynamic_ncols=True)
        self.t0 = time.perf_counter()

    def update(self, n: int, done: list[dict], env_steps: int, **extra) -> None:
        """``n`` more episodes; ``done``: every record so far; ``extra``: more fields to show."""
        wall = time.perf_counter() - self.t0
        postfix = {}
        if done:
            postfix["SR"] = f"{np.mean([r['success'] for r in done]):.2f}"
            postfix["SPL"] = f"{np.mean([r['spl'] or 0.0 for r in done]):.2f}"
        postfix["steps_s"] = f"{env_steps / max(wall, 1e-9):.0f}"
        self.bar.set_postfix(postfix | extra, refresh=False)
        self.bar.update(n)

    def close(self) -> None:
        self.bar.close()
