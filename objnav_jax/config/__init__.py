"""Typed, frozen configuration, resolved once from YAML files and ``--set`` overrides.

A config file has one mapping per section (``sim``, ``dataset``, ``map``, ``agent``,
``detection``, ``vlm``, ``embedder``, ``eval``, ``ray``); every key is a field of that
section's dataclass in ``sections.py``. A file may start from another: ``base: other.yaml``
(relative to it) loads that file first and lays this one over it, key by key (``layers.py``);
several ``--config`` files are laid over each other the same way, then the ``--set
section.key=value`` overrides (``--set agent.selector_args.name=value`` for a selector's own
parameters). ``values.py`` checks each value, ``load.py`` builds and writes the config.

Every relative path a file names is resolved against that file's folder, so a config runs
the same from anywhere; ``--set`` paths and the defaults of keys no file sets are resolved
against the working directory. Files that ship with the package (the prompts, the target descriptions) come from
the package when their key is empty.

Unknown keys (with the closest known one suggested), wrong types and out-of-range values raise
:class:`ConfigError` with a one-line message naming where the value came from (the file, or
``--set``) and the key; the CLI turns it into exit code 2 before any work is done.

Units are in the field names or comments: ``_m`` metres, ``_deg`` degrees, ``_s`` seconds,
``_ms`` milliseconds, ``_cells`` map cells.
"""

from __future__ import annotations

from objnav_jax.config.load import config_to_dict, dump_config, load_config, parse_config
from objnav_jax.config.sections import (
    AgentConfig,
    Config,
    ConfigError,
    DatasetConfig,
    DetectionConfig,
    EmbedderConfig,
    EvalConfig,
    FrozenDict,
    MapConfig,
    RayConfig,
    SimConfig,
    VlmConfig,
    base_urls,
)

__all__ = [
    "AgentConfig",
    "Config",
    "ConfigError",
    "DatasetConfig",
    "DetectionConfig",
    "EmbedderConfig",
    "EvalConfig",
    "FrozenDict",
    "MapConfig",
    "RayConfig",
    "SimConfig",
    "VlmConfig",
    "base_urls",
    "config_to_dict",
    "dump_config",
    "load_config",
    "parse_config",
]
