"""Building a :class:`Config` from layers: consistency across keys, the selector resolved, and
the resolved config written out."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import yaml

from objnav_jax.config.layers import layer_from_mapping, merge, override_layer, read_file
from objnav_jax.config.sections import SECTIONS, Config, ConfigError, FrozenDict, base_urls

__all__ = ["config_to_dict", "dump_config", "load_config", "parse_config"]


def _check_consistency(cfg: Config, where: str) -> None:
    if cfg.sim.min_depth_m >= cfg.sim.max_depth_m:
        raise ConfigError(f"{where}: sim.min_depth_m must be below sim.max_depth_m")
    if cfg.map.obstacle_min_height_m >= cfg.map.obstacle_max_height_m:
        raise ConfigError(f"{where}: map.obstacle_min_height_m must be below map.obstacle_max_height_m")
    if cfg.map.num_channels != "auto" and cfg.map.num_channels < 4 + 1:
        raise ConfigError(f"{where}: map.num_channels must leave room for categories")
    if cfg.detection.mode == "model" and not cfg.detection.model:
        raise ConfigError(f"{where}: detection.model is required with detection.mode=model")
    if cfg.dataset.extra_categories:
        from objnav_jax.categories import category_list
        from objnav_jax.sim.procedural.furniture import EXTRA_SPECS

        bad = [c for c in category_list(cfg.dataset.extra_categories) if c not in EXTRA_SPECS]
        if bad:
            raise ConfigError(f"{where}: dataset.extra_categories: unknown {bad[0]!r} "
                              f"(the built-in homes can hold: {', '.join(EXTRA_SPECS)})")
    if cfg.vlm.backend == "transformers" and not cfg.vlm.model:
        raise ConfigError(f"{where}: vlm.model is required with vlm.backend=transformers")
    if cfg.vlm.backend == "openai" and not (cfg.vlm.base_url and cfg.vlm.api_model):
        raise ConfigError(f"{where}: vlm.base_url and vlm.api_model are required with vlm.backend=openai")
    urls = base_urls(cfg.vlm)
    bad = [u for u in urls if not u.startswith(("http://", "https://"))]
    if bad and (cfg.vlm.backend == "openai" or isinstance(cfg.vlm.base_url, tuple)):
        raise ConfigError(f"{where}: vlm.base_url: {bad[0]!r} is not an http:// or https:// URL")
    if isinstance(cfg.vlm.base_url, tuple) and len(set(urls)) != len(urls):
        raise ConfigError(f"{where}: vlm.base_url: the list names a server twice")


def _build(sections: dict[str, dict]) -> Config:
    return Config(**{name: SECTIONS[name](**values) for name, values in sections.items()})


def _resolve_selector(cfg: Config, origin: dict, folders: list[Path]) -> Config:
    """``agent.selector`` found (imported) and ``agent.selector_args`` checked against what it
    declares; a selector found as a file becomes ``file.py:Class`` (other processes import it so)."""
    from objnav_jax.agent.selectors.registry import SelectorError, check_selector_args, resolve_selector

    where = origin.get(("agent", "selector"), "agent.selector (default)")
    search = tuple(dict.fromkeys([*folders, Path.cwd()]))
    try:
        info = resolve_selector(cfg.agent.selector, search)
    except SelectorError as err:
        raise ConfigError(f"{where}: {err}") from None
    names = {k[2]: v for k, v in origin.items() if len(k) == 3 and k[:2] == ("agent", "selector_args")}
    try:
        args = check_selector_args(info, dict(cfg.agent.selector_args), names)
    except SelectorError as err:
        raise ConfigError(str(err)) from None
    selector = cfg.agent.selector
    if info.spec != selector and not info.builtin and info.spec.partition(":")[0].endswith(".py"):
        selector = info.spec  # found as a file: other processes (Ray workers) import it from there
    return dataclasses.replace(cfg, agent=dataclasses.replace(cfg.agent, selector=selector, selector_args=FrozenDict(args)))


def parse_config(raw: Any, where: str = "<config>") -> Config:
    """Build a :class:`Config` from a nested mapping (as read from YAML; paths relative to the
    working directory). The selector is not resolved (see :func:`load_config`)."""
    sections, _ = merge([layer_from_mapping(raw, where, Path.cwd())])
    cfg = _build(sections)
    _check_consistency(cfg, where)
    return cfg


def load_config(path: str | Path | list | tuple | None, overrides: list[str] | tuple[str, ...] = ()) -> Config:
    """Read a YAML config file, or several laid over each other in order (or the defaults when
    ``path`` is None), apply the ``--set`` overrides, resolve every path and the selector."""
    paths = [] if path is None else [path] if isinstance(path, (str, Path)) else list(path)
    layers = [lay for p in paths for lay in read_file(Path(p))] + [override_layer(list(overrides))]
    sections, origin = merge(layers)
    where = ", ".join(str(p) for p in paths) or "<defaults>"
    cfg = _build(sections)
    _check_consistency(cfg, where)
    return _resolve_selector(cfg, origin, [lay.folder for lay in layers if lay.where != "--set"])


def config_to_dict(cfg: Config) -> dict:
    """The resolved config as plain data (written next to every result)."""
    out = dataclasses.asdict(cfg)
    out["agent"]["selector_args"] = dict(cfg.agent.selector_args)
    if isinstance(cfg.vlm.base_url, tuple):  # YAML and JSON write lists
        out["vlm"]["base_url"] = list(cfg.vlm.base_url)
    return out


def dump_config(cfg: Config, path: str | Path) -> None:
    """Write the resolved config as YAML."""
    Path(path).write_text(yaml.safe_dump(config_to_dict(cfg), sort_keys=False))
