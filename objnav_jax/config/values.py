"""One config value checked against its section's field: known key, type, finite, in range."""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from typing import Any, Literal

from objnav_jax.config.sections import ConfigError, FrozenDict

__all__ = ["check_value", "suggest"]


def _type_name(tp: Any) -> str:
    if typing.get_origin(tp) is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp: Any, where: str) -> Any:
    """Check ``value`` against the annotation ``tp``; ints are accepted for floats."""
    origin = typing.get_origin(tp)
    if origin is Literal:
        if value not in typing.get_args(tp):
            raise ConfigError(f"{where}: expected {_type_name(tp)}, got {value!r}")
        return value
    if origin in (typing.Union, types.UnionType):
        for arm in typing.get_args(tp):
            try:
                return _coerce(value, arm, where)
            except ConfigError:
                continue
        raise ConfigError(f"{where}: expected {tp}, got {value!r}")
    if origin is tuple:  # tuple[X, ...]: a YAML list (or one X, kept as it is by a union's first arm)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        arm = typing.get_args(tp)[0]
        return tuple(_coerce(v, arm, f"{where}[{i}]") for i, v in enumerate(value))
    if tp is type(None):
        if value is not None:
            raise ConfigError(f"{where}: expected null, got {value!r}")
        return None
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected bool, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected int, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected float, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected str, got {value!r}")
        return value
    if tp is FrozenDict:
        if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
            raise ConfigError(f"{where}: expected a mapping of names to values, got {value!r}")
        bad = [k for k, v in value.items() if isinstance(v, (dict, list))]
        if bad:
            raise ConfigError(f"{where}.{bad[0]}: expected a number, a bool or a string")
        return FrozenDict(value)
    raise ConfigError(f"{where}: unsupported type {tp}")


def suggest(name: str, known: list[str]) -> str:
    near = difflib.get_close_matches(name, known, n=1)
    return f"did you mean {near[0]!r}? " if near else ""


def check_value(section_cls: type, key: str, value: Any, where: str) -> Any:
    """``value`` of ``section.key`` checked (known key, type, range); ``where`` names its source."""
    fields = {f.name: f for f in dataclasses.fields(section_cls)}
    if key not in fields:
        raise ConfigError(f"{where}: unknown key ({suggest(key, list(fields))}known: {', '.join(sorted(fields))})")
    value = _coerce(value, typing.get_type_hints(section_cls)[key], where)
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where}: expected a finite number, got {value!r}")
    meta = fields[key].metadata
    lo, hi = meta.get("min"), meta.get("max")
    if isinstance(value, str):  # a word a numeric field also takes (map.num_channels: auto)
        return value
    if lo is not None and value < lo or hi is not None and value > hi:
        raise ConfigError(f"{where}: {value!r} is out of range [{lo}, {hi}]")
    return value
