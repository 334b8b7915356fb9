"""The run's progress bar (local and Ray runs alike): episodes done, SR, SPL, env-steps/s."""

from __future__ import annotations

import time

from objnav_jax.config import Config

__all__ = ["RunProgress"]


class RunProgress:
    """A tqdm bar over ``total`` episodes (off with ``eval.progress=false``)."""

    def __init__(self, cfg: Config, total: int):
        from tqdm import tqdm

        self.bar = tqdm(total=total, disable=not cfg.eval.progress, unit="ep", dynamic_ncols=True)
        self.t0 = time.perf_counter()
        self._seen = 0  # records of ``done`` already added to the sums
        self._success = self._spl = 0.0

    def update(self, n: int, done: list[dict], env_steps: int, **extra) -> None:
        """``n`` more episodes; ``done``: every record so far, in order (only appended to:
        the sums take the new ones, so a call costs O(new records), not O(all)); ``extra``:
        more fields to show."""
        wall = time.perf_counter() - self.t0
        if len(done) < self._seen:  # another list: start over
            self._seen, self._success, self._spl = 0, 0.0, 0.0
        for r in done[self._seen:]:
            self._success += float(r["success"])
            self._spl += float(r["spl"] or 0.0)
        self._seen = len(done)
        postfix = {}
        if done:
            postfix["SR"] = f"{self._success / len(done):.2f}"
            postfix["SPL"] = f"{self._spl / len(done):.2f}"
        postfix["steps_s"] = f"{env_steps / max(wall, 1e-9):.0f}"
        self.bar.set_postfix(postfix | extra, refresh=False)
        self.bar.update(n)

    def close(self) -> None:
        self.bar.close()
