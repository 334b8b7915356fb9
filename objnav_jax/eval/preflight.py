"""Everything a run needs, checked before ``--out`` is created or touched.

The local runner and the Ray driver call :func:`preflight` first. It raises a one-line
UserError (the CLI: exit 2, and the output folder is left as it was, or not created) for:

* the episodes: the episode file (or the built-in dataset), and every scene the episodes name;
* the selector's needs against the backend and the installed extras (a model selector needs
  torch and transformers; ``vlm`` needs a VLM backend; a privileged selector needs a simulator
  with ground truth);
* the files the config names (the prompts, the target descriptions, the scene dataset config,
  a local model folder);
* what the jitted rollout cannot run (``agent.rollout=jit``).

It returns the episodes to run, so they are read once.
"""

from __future__ import annotations

from pathlib import Path

from objnav_jax.config import Config
from objnav_jax.errors import UserError
from objnav_jax.sim.types import Episode

__all__ = ["preflight"]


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


def preflight(cfg: Config) -> list[Episode]:
    """Check ``cfg`` as the module docstring says; returns the episodes of the run."""
    from objnav_jax.eval.jit_runner import check_rollout
    from objnav_jax.sim import load_episodes

    check_rollout(cfg)
    _check_selector(cfg)
    _check_files(cfg)
    if cfg.dataset.path and not Path(cfg.dataset.path).is_file():
        raise UserError(f"dataset.path={cfg.dataset.path}: episode file not found")
    episodes = load_episodes(cfg)
    if not episodes:
        raise UserError(f"{cfg.dataset.path or 'the built-in dataset'}: no episodes to run")
    _check_scenes(cfg, episodes)
    return episodes
