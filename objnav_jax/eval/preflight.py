"""Everything a run needs, checked before ``--out`` is created or touched.

The local runner and the Ray driver call :func:`preflight` first. It raises a one-line
UserError (the CLI: exit 2, and the output folder is left as it was, or not created) for:

* the episodes: the episode file (or the built-in dataset), and every scene the episodes name;
* the selector's needs against the backend and the installed extras (a model selector needs
  torch and transformers; ``vlm`` needs a VLM backend; a privileged selector needs a simulator
  with ground truth); ``detection.mode=model`` needs torch and transformers too;
* the files the config names (the prompts, the target descriptions, the scene dataset config,
  a local model folder: ``vlm.model``, ``detection.model``);
* what the jitted rollout cannot run (``agent.rollout=jit``);
* the dataset's goal categories: each must have a map channel (a category of ours whose id is
  at most ``map.num_channels - 4``); one that has none is an error naming it and the episode
  file, or with ``dataset.unmapped_categories: skip`` its episodes are dropped and counted.

:func:`prepare` returns the config with ``map.num_channels: auto`` resolved (4 + the highest
category id the dataset's goal categories and the built-in sixteen need), the episodes to run
(read once) and what the summary adds; :func:`preflight` returns the episodes only.
"""

from __future__ import annotations

import dataclasses
import sys
from collections import Counter
from pathlib import Path
from typing import Any, NamedTuple

from objnav_jax.config import Config
from objnav_jax.errors import UserError
from objnav_jax.sim.types import Episode

__all__ = ["Prepared", "preflight", "prepare", "unmapped_categories"]


class Prepared(NamedTuple):
    """What :func:`prepare` found: ``cfg`` with ``map.num_channels`` an int, the episodes to
    run, and ``summary``: the keys summary.json adds (``unmapped_categories`` when skipped)."""

    cfg: Config
    episodes: list[Episode]
    summary: dict[str, Any]


def _check_scenes(cfg: Config, episodes: list[Episode]) -> None:
    from objnav_jax.sim.scene_paths import missing_scene

    for scene_id in dict.fromkeys(ep.scene_id for ep in episodes):
        path = missing_scene(cfg.sim.backend, scene_id, cfg.sim.scenes_dir, cfg.dataset.path)
        if path is not None:
            n = sum(ep.scene_id == scene_id for ep in episodes)
            raise UserError(f"{path}: scene file not found (scene_id {scene_id!r} of {n} episode(s); "
                            "sim.scenes_dir or the dataset's folder)")


def _check_selector(cfg: Config) -> None:
    from objnav_jax.agent.selectors import selector_info
    from objnav_jax.extras import require

    info = selector_info(cfg.agent.selector)
    needs = info.needs
    if needs.models:
        require("models", "torch", "transformers", purpose=f"agent.selector={info.label}")
    if needs.vlm and cfg.vlm.backend == "none":
        raise UserError(f"agent.selector={info.label} needs a VLM: set vlm.backend=transformers, openai or sleep")
    if needs.ground_truth and cfg.sim.backend != "procedural":
        raise UserError(f"agent.selector={info.label} needs the simulator's ground truth "
                        f"(sim.backend=procedural), not sim.backend={cfg.sim.backend!r}")
    if cfg.detection.mode == "model":
        require("models", "torch", "transformers", purpose="detection.mode=model")


def _check_files(cfg: Config) -> None:
    """The files the config names exist and parse (a hub id or a package name is not a file)."""
    from objnav_jax.agent.selectors import selector_info

    if selector_info(cfg.agent.selector).needs.models:
        from objnav_jax.models.prompts import load_prompts, load_target_descriptions

        load_prompts(cfg.vlm.prompts_file)
        load_target_descriptions(cfg.vlm.target_descriptions_file)
    config = cfg.sim.scene_dataset_config
    if cfg.sim.backend == "habitat" and config not in ("", "default") and not Path(config).is_file():
        raise UserError(f"sim.scene_dataset_config={config}: file not found")
    model = cfg.vlm.model
    if cfg.vlm.backend == "transformers" and Path(model).is_absolute() and not Path(model).exists():
        raise UserError(f"vlm.model={model}: folder not found")
    det = cfg.detection.model
    if cfg.detection.mode == "model" and _looks_like_path(det) and not Path(det).exists():
        raise UserError(f"detection.model={det}: folder not found")
    if cfg.detection.mode == "model" and not Path(det).exists() and not _in_hub_cache(det):
        raise UserError(f"detection.model={det}: neither a folder nor in the local hub cache "
                        f"(run `huggingface-cli download {det}` first)")


def _in_hub_cache(repo_id: str) -> bool:
    """Whether the local hub cache holds ``repo_id``'s config.json (no network)."""
    from huggingface_hub import try_to_load_from_cache

    try:
        return isinstance(try_to_load_from_cache(repo_id, "config.json"), str)
    except ValueError:  # not a valid repo id
        return False


def _looks_like_path(name: str) -> bool:
    """A model name meant as a folder (absolute, ./, ../, ~), not a hub id (owner/name)."""
    return Path(name).is_absolute() or name.startswith((".", "~"))


def unmapped_categories(episodes: list[Episode], num_channels: int) -> dict[str, str]:
    """goal category -> why it has no channel in a map of ``num_channels`` channels (none of
    ours, or an id beyond the map's category channels), for the episodes' categories."""
    from objnav_jax.categories import category_for_name
    from objnav_jax.maps import CATEGORY_OFFSET as offset

    out = {}
    for name in dict.fromkeys(ep.object_category for ep in episodes):
        found = category_for_name(name)
        if not found:
            out[name] = "none of objnav-jax's categories"
        elif found > num_channels - offset:
            out[name] = f"category id {found}, beyond map.num_channels={num_channels} (auto: {offset + found})"
    return out


def _resolve_categories(cfg: Config, episodes: list[Episode]) -> tuple[Config, list[Episode], dict[str, Any]]:
    """``map.num_channels`` resolved from the episodes' goal categories, the episodes whose
    category has a channel, and the summary's ``unmapped_categories`` entry (skip mode)."""
    from objnav_jax.categories import channels_for

    channels = cfg.map.num_channels
    if channels == "auto":
        channels = channels_for({ep.object_category for ep in episodes})
    cfg = dataclasses.replace(cfg, map=dataclasses.replace(cfg.map, num_channels=channels))
    bad = unmapped_categories(episodes, channels)
    if not bad:
        return cfg, episodes, {}
    counts = Counter(ep.object_category for ep in episodes if ep.object_category in bad)
    where = cfg.dataset.path or "the built-in dataset"
    listed = "; ".join(f"{name!r} ({counts[name]} episode(s): {why})" for name, why in bad.items())
    if cfg.dataset.unmapped_categories == "error":
        raise UserError(f"{where}: goal categories with no map channel: {listed} "
                        "(dataset.unmapped_categories=skip drops their episodes)")
    kept = [ep for ep in episodes if ep.object_category not in bad]
    print(f"objnav-jax: dataset.unmapped_categories=skip: dropped {len(episodes) - len(kept)} of "
          f"{len(episodes)} episodes of {where}: {listed}", file=sys.stderr)
    return cfg, kept, {"unmapped_categories": {"skipped_episodes": len(episodes) - len(kept),
                                               "by_category": dict(counts), "reason": dict(bad)}}


def prepare(cfg: Config) -> Prepared:
    """Check ``cfg`` as the module docstring says; the resolved config, the episodes of the run
    (``dataset.max_episodes`` after the unmapped ones are dropped) and the summary's additions."""
    from objnav_jax.eval.jit_runner import check_rollout
    from objnav_jax.sim import load_episodes

    check_rollout(cfg)
    _check_selector(cfg)
    _check_files(cfg)
    if cfg.dataset.path and not Path(cfg.dataset.path).is_file():
        raise UserError(f"dataset.path={cfg.dataset.path}: episode file not found")
    # the channels come from the whole dataset, so a run's map does not depend on max_episodes
    episodes = load_episodes(dataclasses.replace(cfg, dataset=dataclasses.replace(cfg.dataset, max_episodes=0)))
    cfg, episodes, summary = _resolve_categories(cfg, episodes)
    if cfg.dataset.max_episodes:
        episodes = episodes[: cfg.dataset.max_episodes]
    if not episodes:
        raise UserError(f"{cfg.dataset.path or 'the built-in dataset'}: no episodes to run")
    _check_scenes(cfg, episodes)
    return Prepared(cfg, episodes, summary)


def preflight(cfg: Config) -> list[Episode]:
    """Check ``cfg`` as the module docstring says; returns the episodes of the run
    (:func:`prepare` also returns the config as resolved)."""
    return prepare(cfg).episodes
