"""SIGTERM (what schedulers send before SIGKILL) ends an evaluation cleanly.

Inside :func:`sigterm_grace`, the first SIGTERM only sets :func:`stop_requested`: the runner
and the Ray driver start no new episode and let the running ones finish. When they are done,
or when ``grace_s`` has passed (SIGALRM), or at a second SIGTERM, :class:`Terminated` is raised
in the main thread; the run writes its summary, releases the run folder's lock, and the CLI
exits 143 (128 + SIGTERM). :func:`signals_deferred` keeps a record's append whole.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterable, Iterator
from typing import TypeVar

__all__ = [
    "EXIT_TERMINATED",
    "Terminated",
    "disarm",
    "raise_if_stopped",
    "signals_deferred",
    "sigterm_grace",
    "stop_requested",
    "until_stopped",
]

EXIT_TERMINATED = 128 + signal.SIGTERM
_stop = threading.Event()
T = TypeVar("T")


class Terminated(BaseException):
    """The run was stopped by SIGTERM (a BaseException, like KeyboardInterrupt: no ``except
    Exception`` of an episode's retry logic may swallow it)."""


def stop_requested() -> bool:
    """True once a SIGTERM arrived inside :func:`sigterm_grace`."""
    return _stop.is_set()


def until_stopped(items: Iterable[T]) -> Iterator[T]:
    """``items`` until a stop is requested (read lazily)."""
    for item in items:
        if _stop.is_set():
            return
        yield item


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def sigterm_grace(grace_s: float) -> Iterator[None]:
    """Handle SIGTERM as the module docstring says for the ``with`` block (main thread only;
    elsewhere, and for a previous handler, nothing changes)."""
    if not _in_main_thread():
        yield
        return

    def on_alarm(signum, frame):
        raise Terminated(f"SIGTERM: the grace period of {grace_s:g} s is over")

    def on_term(signum, frame):
        if _stop.is_set():
            raise Terminated("a second SIGTERM")
        _stop.set()
        signal.signal(signal.SIGALRM, on_alarm)
        signal.setitimer(signal.ITIMER_REAL, max(grace_s, 0.001))

    old_term = signal.signal(signal.SIGTERM, on_term)
    old_alarm = signal.getsignal(signal.SIGALRM)
    _stop.clear()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old_alarm)
        signal.signal(signal.SIGTERM, old_term)


def disarm() -> None:
    """Cancel a pending grace deadline (the run is writing its summary now)."""
    if _in_main_thread():
        signal.setitimer(signal.ITIMER_REAL, 0)


def raise_if_stopped(what: str) -> None:
    """Raise :class:`Terminated` (after a clean end of the run) if a stop was requested."""
    if _stop.is_set():
        _stop.clear()
        raise Terminated(f"SIGTERM: {what}")


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Block SIGTERM, SIGALRM and SIGINT for the block (main thread): their handlers run after
    it, so a record is appended and counted whole."""
    if not _in_main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM, signal.SIGALRM, signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
