"""One writer per run folder: an exclusive OS lock on ``<out>/run.lock``.

``RunLock(out_dir)`` takes ``fcntl.flock(LOCK_EX | LOCK_NB)`` on the lock file and writes the
holder (pid, host, start time) into it. The kernel drops the lock when the holding process
ends, however it ends (SIGKILL included), so a crash never leaves a stale lock; the file itself
stays and only says who held it last. A second evaluation of the same folder fails at once
with a one-line :class:`RunLockedError` naming the holder. The descriptor is not inherited by
programs the holder starts (Python opens files close-on-exec), so Ray's processes never hold it.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from pathlib import Path
from typing import Any, Self

from objnav_jax.errors import UserError

__all__ = ["LOCK_FILE", "RunLock", "RunLockedError", "lock_holder"]

LOCK_FILE = "run.lock"


class RunLockedError(UserError):
    """Another evaluation holds the run folder."""


def lock_holder(out_dir: str | Path) -> dict[str, Any]:
    """What the lock file says about its (last) holder: ``pid``, ``host``, ``started``; {} if unknown."""
    try:
        data = json.loads((Path(out_dir) / LOCK_FILE).read_text() or "{}")
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


class RunLock:
    """The exclusive lock of one run folder, held from :meth:`acquire` to :meth:`release`
    (or the end of the process). Use as a context manager."""

    def __init__(self, out_dir: str | Path):
        self.out_dir = Path(out_dir)
        self.path = self.out_dir / LOCK_FILE
        self._fd: int | None = None

    def acquire(self) -> Self:
        if self._fd is not None:
            return self
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise UserError(f"--out {self.out_dir}: cannot create {LOCK_FILE} ({err.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            h = lock_holder(self.out_dir)
            who = f"pid {h.get('pid', '?')} on {h.get('host', '?')}, started {h.get('started', '?')}"
            raise RunLockedError(
                f"--out {self.out_dir} is in use by another evaluation ({who}); wait for it or use another --out"
            ) from None
        holder = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(holder) + "\n").encode(), 0)
        os.fsync(fd)
        self._fd = fd
        return self

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """Unlock (the file stays, naming the last holder)."""
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)

    def __enter__(self) -> Self:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()
