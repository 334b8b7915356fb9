"""Config layers: a YAML file (after its ``base``), or the ``--set`` overrides, as checked
values with their origins; laid over each other with every path resolved against the folder
of the file that set it."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from objnav_jax.config.sections import SECTIONS, ConfigError, FrozenDict
from objnav_jax.config.values import check_value, suggest

__all__ = ["Layer", "layer_from_mapping", "merge", "override_layer", "read_file"]


@dataclass
class Layer:
    """One source of values: a config file (its folder resolves its paths) or the overrides."""

    where: str  # "c.yaml" or "--set"
    folder: Path
    values: dict  # (section, key) -> value, checked
    origin: dict  # (section, key) or (section, key, arg) -> how to name it in an error


def layer_from_mapping(raw: Any, where: str, folder: Path) -> Layer:
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}: expected a mapping of sections, got {type(raw).__name__}")
    values, origin = {}, {}
    for name, section in raw.items():
        if name not in SECTIONS:
            raise ConfigError(f"{where}: {name}: unknown section ({suggest(str(name), list(SECTIONS))}"
                              f"known: {', '.join(SECTIONS)})")
        if section is None:
            section = {}
        if not isinstance(section, dict):
            raise ConfigError(f"{where}: {name}: expected a mapping, got {type(section).__name__}")
        for key, value in section.items():
            values[name, key] = check_value(SECTIONS[name], key, value, f"{where}: {name}.{key}")
            origin[name, key] = f"{where}: {name}.{key}"
            if isinstance(value, dict):
                origin.update({(name, key, k): f"{where}: {name}.{key}.{k}" for k in value})
    return Layer(where, folder, values, origin)


def read_file(path: Path, seen: tuple[Path, ...] = ()) -> list[Layer]:
    """The layers of a config file: its ``base`` (recursively) first, then the file itself."""
    where = str(path)
    if not path.is_file():
        raise ConfigError(f"{where}: config file not found")
    if path.resolve() in seen:
        raise ConfigError(f"{where}: base: a cycle ({' -> '.join(str(p) for p in (*seen, path.resolve()))})")
    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = f" line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{where}:{line} not valid YAML") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}: expected a mapping of sections, got {type(raw).__name__}")
    layers = []
    base = raw.pop("base", None)
    if base is not None:
        if not isinstance(base, str) or not base:
            raise ConfigError(f"{where}: base: expected the path of another config file, got {base!r}")
        if not (path.parent / base).is_file():
            raise ConfigError(f"{where}: base: {path.parent / base}: config file not found")
        layers = read_file((path.parent / base), (*seen, path.resolve()))
    return layers + [layer_from_mapping(raw, where, path.parent.resolve())]


def _parse_override_value(text: str) -> Any:
    """A ``--set`` value as a YAML scalar; ``key=`` (nothing after ``=``) is the empty string,
    not YAML's null."""
    if not text.strip():
        return ""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def override_layer(overrides: list[str] | tuple[str, ...]) -> Layer:
    """``--set section.key=value`` (and ``--set agent.selector_args.name=value``) as a layer;
    its paths resolve against the working directory."""
    values: dict = {}
    origin: dict = {}
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected section.key=value")
        dotted, text = item.split("=", 1)
        parts = dotted.strip().split(".")
        where = f"--set {dotted.strip()}"
        if len(parts) not in (2, 3) or not all(parts):
            raise ConfigError(f"--set {item!r}: expected section.key=value")
        name, key = parts[0], parts[1]
        if name not in SECTIONS:
            raise ConfigError(f"{where}: unknown section ({suggest(name, list(SECTIONS))}known: {', '.join(SECTIONS)})")
        value = _parse_override_value(text)
        if len(parts) == 3:  # one entry of a mapping key (agent.selector_args.name)
            mapping = dict(values.get((name, key), {}))
            mapping[parts[2]] = value
            values[name, key] = check_value(SECTIONS[name], key, mapping, f"--set {name}.{key}")
            origin[name, key, parts[2]] = where
        else:
            values[name, key] = check_value(SECTIONS[name], key, value, where)
            origin[name, key] = where
    return Layer("--set", Path.cwd(), values, origin)


def _resolve_path(value: str, kind: str, folder: Path) -> str:
    if not value or value in {"cache": ("auto", "none"), "path": ("default",)}.get(kind, ()):
        return value
    p = Path(value).expanduser()
    if p.is_absolute():
        return str(p)
    if kind == "model" and not (folder / p).exists():
        return value  # a hub id or an installed package's name
    return os.path.normpath(folder / p)


def merge(layers: list[Layer]) -> tuple[dict, dict]:
    """The raw sections of the layers laid over each other, paths resolved, and the origins."""
    values: dict = {}
    origin: dict = {}
    kinds = {(n, f.name): f.metadata["path"] for n, cls in SECTIONS.items() for f in dataclasses.fields(cls)
             if "path" in f.metadata}
    for (name, key), kind in kinds.items():  # defaults resolve against the working directory
        default = next(f.default for f in dataclasses.fields(SECTIONS[name]) if f.name == key)
        values[name, key] = _resolve_path(default, kind, Path.cwd())
    for lay in layers:
        for (name, key), value in lay.values.items():
            if (name, key) in kinds:
                value = _resolve_path(value, kinds[name, key], lay.folder)
            if isinstance(value, FrozenDict) and isinstance(values.get((name, key)), FrozenDict):
                value = FrozenDict({**values[name, key], **value})  # mapping keys merge entry by entry
            values[name, key] = value
        origin.update(lay.origin)
    sections: dict[str, dict] = {}
    for (name, key), value in values.items():
        sections.setdefault(name, {})[key] = value
    return sections, origin
