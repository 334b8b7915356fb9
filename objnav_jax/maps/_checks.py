"""Input checks at the boundary of the public ops: shapes and dtypes at trace time, static
arguments and concrete scalars by value. Every failure is one :class:`MapInputError` line naming
the op, the argument, what was expected and what was given."""

from __future__ import annotations

from collections.abc import Sequence

import jax
import numpy as np

__all__ = ["GRID", "MapInputError", "check_array", "check_batch", "check_int", "check_unit_interval", "same_grid"]

# dtype kinds (numpy's ``dtype.kind`` letters) an argument may have, by name
_KINDS = {
    "float": "f",  # metres, radians, scores: an integer array is likely a unit mistake
    "int": "iu",  # category ids
    "mask": "biu",  # bool, or 0/1 integers
    "number": "fiu",  # any real number
}

Dim = tuple[str, int | None]  # (label, size); size None: any size


# the dims of one [N, M] map, and of a map the same size as ``of``
GRID: tuple[Dim, Dim] = (("N", None), ("M", None))


def same_grid(of) -> tuple[Dim, Dim]:
    n, m = np.shape(of)
    return ("N", n), ("M", m)


class MapInputError(ValueError):
    """Bad input to a public op of ``objnav_jax.maps`` (a ``ValueError``): a one-line message."""


def _dtype(x) -> np.dtype:
    dtype = getattr(x, "dtype", None)
    return np.dtype(dtype) if dtype is not None else np.asarray(x).dtype


def _describe(dims: Sequence[Dim], leading: bool) -> str:
    parts = [label if size is None else f"{label}={size}" for label, size in dims]
    return "[" + ", ".join(["...", *parts] if leading else parts) + "]"


def check_array(op: str, name: str, x, dims: Sequence[Dim], kind: str, *, leading: bool = False) -> None:
    """Raise unless ``x`` has the ``kind`` of dtype and the shape ``dims`` (with any leading
    axes when ``leading``). Works on tracers: it reads only the abstract shape and dtype."""
    shape, dtype = tuple(np.shape(x)), _dtype(x)
    tail = shape[len(shape) - len(dims):] if leading else shape
    fits = (len(shape) >= len(dims) if leading else len(shape) == len(dims)) and all(
        size is None or got == size for (_, size), got in zip(dims, tail)
    )
    if not fits or dtype.kind not in _KINDS[kind]:
        raise MapInputError(
            f"{op}: {name} must be {kind} {_describe(dims, leading)}, got {dtype} {list(shape)}"
        )


def check_batch(op: str, **arrays) -> int:
    """The common leading batch size B of ``arrays``; raise when they disagree or lack one."""
    sizes = {name: (np.shape(x)[0] if np.ndim(x) else None) for name, x in arrays.items()}
    if None in sizes.values() or len(set(sizes.values())) != 1:
        got = ", ".join(f"{name} {size}" for name, size in sizes.items())
        raise MapInputError(f"{op}: every argument needs the same leading batch axis B, got {got}")
    return next(iter(sizes.values()))


def check_int(op: str, name: str, value, minimum: int, maximum: int | None = None) -> int:
    """A static integer argument in [minimum, maximum]."""
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
    if not ok or value < minimum or (maximum is not None and value > maximum):
        bound = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise MapInputError(f"{op}: {name} must be an integer {bound}, got {value!r}")
    return int(value)


def check_unit_interval(op: str, name: str, value) -> None:
    """A concrete scalar or array in [0, 1] (traced values are not checked: they have no value)."""
    if isinstance(value, jax.core.Tracer):
        return
    arr = np.asarray(value, np.float64)
    if not np.all((arr >= 0.0) & (arr <= 1.0)):
        raise MapInputError(f"{op}: {name} must lie in [0, 1], got {value!r}")
