"""Run identity: what makes two tries of an evaluation the same run, and opening a run folder.

A run folder's ``identity.json`` records, at the run's first start:

* ``config``: the resolved config less :data:`VOLATILE_KEYS`, the keys that may change
  between tries of one run without changing any record (batch sizes, threads, devices of the
  renderer, pictures, progress, retries, timeouts, the whole ``ray`` section, the episode
  count ``dataset.max_episodes``, which may grow, ``dataset.path``, which the content hash
  stands for, and the paths of the scenes and of the prompt files, which may move); its
  ``agent.selector`` is the selector's label (``module:Class`` for a researcher's own);
* ``selector``: the selector's label, version (a distribution's version or its file's hash)
  and arguments, so a changed selector file is another run;
* ``files_sha256``: the contents of the prompts and target descriptions files;
* ``dataset_sha256``: the hash of every episode of the dataset file (before
  ``dataset.max_episodes`` and ``skip_multi_floor``), so a grown episode count is the same run;
* ``code_version``: the package version and the git commit of the checkout (see
  :func:`code_version`).

:func:`open_run` takes the folder's :class:`~objnav_jax.eval.run_lock.RunLock` first, then
refuses an existing ``episodes.jsonl`` without ``--resume``, and with ``--resume`` refuses a
folder whose identity differs (naming the keys) or that records none.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from objnav_jax.config import Config, config_to_dict
from objnav_jax.errors import UserError

__all__ = [
    "IDENTITY_FILE",
    "VOLATILE_KEYS",
    "IdentityMismatchError",
    "code_version",
    "dataset_sha256",
    "identity_diff",
    "open_run",
    "run_identity",
    "selector_identity",
]

IDENTITY_FILE = "identity.json"

# keys that may differ between tries of one run ("section.key"; "section.*": the whole section)
VOLATILE_KEYS = frozenset(
    {
        "sim.num_envs",
        "sim.threads",
        "sim.scenes_dir",
        "sim.scene_dataset_config",
        "sim.gpu_device_id",
        "sim.render_sleep_ms",
        "dataset.path",
        "dataset.max_episodes",
        "agent.host_threads",
        "vlm.max_batch_size",
        "vlm.max_wait_ms",
        "vlm.timeout_s",
        "vlm.cache_dir",
        "vlm.prompts_file",
        "vlm.target_descriptions_file",
        "vlm.num_gpus",
        "vlm.replicas",
        "vlm.sleep_time_scale",
        "vlm.api_key_env",
        "embedder.max_batch_size",
        "detection.max_batch_size",
        "detection.max_wait_ms",
        "eval.num_pictures",
        "eval.animation",
        "eval.progress",
        "eval.max_episode_tries",
        "eval.term_grace_s",
        "eval.compile_cache",
        "sim.ground_truth_cache",
        "ray.*",
    }
)


class IdentityMismatchError(UserError):
    """``--resume`` on a folder that holds another run."""


def _volatile(section: str, key: str) -> bool:
    return f"{section}.*" in VOLATILE_KEYS or f"{section}.{key}" in VOLATILE_KEYS


def stable_config(cfg: Config) -> dict[str, Any]:
    """The config as a flat ``{"section.key": value}`` without the volatile keys."""
    return {
        f"{section}.{key}": value
        for section, values in config_to_dict(cfg).items()
        for key, value in values.items()
        if not _volatile(section, key)
    }


def _episode_file(cfg: Config) -> Path:
    if cfg.dataset.path:
        return Path(cfg.dataset.path)
    from objnav_jax.sim.procedural.dataset import ensure_dataset

    return ensure_dataset(cfg)


def dataset_sha256(cfg: Config) -> str:
    """SHA-256 of every episode of the configured dataset file, as parsed (so the same
    episodes hash the same whatever the gzip header or the JSON layout)."""
    from objnav_jax.sim.episodes import read_episodes

    h = hashlib.sha256()
    for ep in read_episodes(_episode_file(cfg)):
        data = dataclasses.asdict(ep)
        data.pop("info", None)
        h.update(json.dumps(data, sort_keys=True, default=str).encode())
        h.update(b"\n")
    return h.hexdigest()


def _git_commit(start: Path) -> str | None:
    """The commit checked out in the git work tree holding ``start`` (read from ``.git``)."""
    for folder in (start, *start.parents):
        git = folder / ".git"
        if git.is_file():  # a linked work tree: "gitdir: <path>"
            text = git.read_text().strip()
            git = (folder / text.removeprefix("gitdir:").strip()).resolve()
        if not git.is_dir():
            continue
        try:
            head = (git / "HEAD").read_text().strip()
            if not head.startswith("ref:"):
                return head
            ref = head.removeprefix("ref:").strip()
            common = Path((git / "commondir").read_text().strip()) if (git / "commondir").exists() else Path(".")
            for root in (git, (git / common).resolve()):
                if (root / ref).is_file():
                    return (root / ref).read_text().strip()
                packed = root / "packed-refs"
                if packed.is_file():
                    for line in packed.read_text().splitlines():
                        if line.endswith(" " + ref):
                            return line.split()[0]
        except OSError:
            return None
        return None
    return None


def code_version() -> str:
    """``<version>+g<commit>``: the package version and the git commit of the checkout it runs
    from (found from ``objnav_jax`` or ``objnav_jax_workers``, so a ``ray job submit`` copy
    without ``.git`` gives the same); the version alone outside a checkout. Uncommitted edits
    are not part of it. ``OBJNAV_CODE_VERSION``, when set, replaces it (the tests pin it: in a
    shared checkout other commits land while a test runs)."""
    pinned = os.environ.get("OBJNAV_CODE_VERSION", "").strip()
    if pinned:
        return pinned
    import objnav_jax_workers

    import objnav_jax

    for package in (objnav_jax, objnav_jax_workers):
        commit = _git_commit(Path(package.__file__).resolve().parent)
        if commit:
            return f"{objnav_jax.__version__}+g{commit[:12]}"
    return objnav_jax.__version__


def selector_identity(cfg: Config) -> dict[str, Any]:
    """What names the run's selector: its label (a built-in's name, else ``module:Class``), its
    version (a distribution's, or a hash of its file) and its arguments."""
    from objnav_jax.agent.selectors import selector_info

    info = selector_info(cfg.agent.selector)
    return {"label": info.label, "version": info.version, "args": dict(cfg.agent.selector_args)}


def files_sha256(cfg: Config) -> dict[str, str]:
    """The contents the config names by path that change a run: the prompts and the target
    descriptions (their paths may move; what they say may not)."""
    from objnav_jax.models.prompts import PACKAGED_PROMPTS, PACKAGED_TARGET_DESCRIPTIONS

    out = {}
    for key, path, default in (("vlm.prompts_file", cfg.vlm.prompts_file, PACKAGED_PROMPTS),
                               ("vlm.target_descriptions_file", cfg.vlm.target_descriptions_file,
                                PACKAGED_TARGET_DESCRIPTIONS)):
        p = Path(path) if path else default
        out[key] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "<missing>"
    return out


def run_identity(cfg: Config) -> dict[str, Any]:
    """The identity of the run ``cfg`` describes (see the module docstring). The selector is named
    by its label, not by where its file lies."""
    selector = selector_identity(cfg)
    config = stable_config(cfg)
    config["agent.selector"] = selector["label"]
    return {
        "config": config,
        "selector": selector,
        "files_sha256": files_sha256(cfg),
        "dataset_sha256": dataset_sha256(cfg),
        "code_version": code_version(),
        "volatile_keys": sorted(VOLATILE_KEYS),
    }


def _short(value: Any) -> str:
    text = json.dumps(value, default=str)
    return text if len(text) <= 40 else text[:37] + "..."


def identity_diff(recorded: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """The differences, one ``key (recorded -> now)`` per key (config keys by their dotted name)."""
    out = []
    old_cfg, new_cfg = recorded.get("config", {}), now.get("config", {})
    for key in sorted(set(old_cfg) | set(new_cfg)):
        if "." in key and _volatile(*key.split(".", 1)):
            continue
        a, b = old_cfg.get(key, "<absent>"), new_cfg.get(key, "<absent>")
        if a != b:
            out.append(f"{key} ({_short(a)} -> {_short(b)})")
    if recorded.get("selector", {}).get("version") != now.get("selector", {}).get("version"):
        out.append(f"selector version ({_short(recorded.get('selector', {}).get('version'))} -> "
                   f"{_short(now.get('selector', {}).get('version'))})")
    old_files, new_files = recorded.get("files_sha256", {}), now.get("files_sha256", {})
    for key in sorted(set(old_files) | set(new_files)):
        if old_files.get(key) != new_files.get(key):
            out.append(f"the contents of {key} ({_short(old_files.get(key))} -> {_short(new_files.get(key))})")
    for key in ("dataset_sha256", "code_version"):
        if recorded.get(key) != now.get(key):
            out.append(f"{key} ({_short(recorded.get(key))} -> {_short(now.get(key))})")
    return out


def _read_identity(out_dir: Path) -> dict[str, Any] | None:
    path = out_dir / IDENTITY_FILE
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        raise UserError(f"{path}: not valid JSON; start a new --out") from None
    if not isinstance(data, dict):
        raise UserError(f"{path}: expected an object; start a new --out")
    return data


def _write_identity(out_dir: Path, identity: dict[str, Any]) -> None:
    path = out_dir / IDENTITY_FILE
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(identity, indent=1, default=str) + "\n")
    os.replace(tmp, path)


@contextlib.contextmanager
def open_run(cfg: Config, out_dir: str | Path, resume: bool = False) -> Iterator[tuple[Any, dict[str, Any]]]:
    """Hold ``out_dir`` for one evaluation: yields ``(ResultsWriter, identity)``.

    In order: the folder's lock (a second evaluation exits 2 at once); an existing
    ``episodes.jsonl`` needs ``--resume``; with ``--resume`` and records, the recorded identity
    must equal this run's. The identity is written before the first record. On exit the
    writer is closed and the lock released.
    """
    from objnav_jax.eval.results import EPISODES_FILE, ResultsWriter, read_records
    from objnav_jax.eval.run_lock import RunLock

    out_dir = Path(out_dir)
    with RunLock(out_dir):
        existing = read_records(out_dir / EPISODES_FILE)
        if existing and not resume:
            raise UserError(
                f"{out_dir / EPISODES_FILE} already holds {len(existing)} episodes: pass --resume to complete it"
            )
        identity = run_identity(cfg)
        if existing:
            recorded = _read_identity(out_dir)
            if recorded is None:
                raise IdentityMismatchError(
                    f"--resume: {out_dir} records no run identity ({IDENTITY_FILE}; written by an older "
                    "objnav-jax): start a new --out"
                )
            diff = identity_diff(recorded, identity)
            if diff:
                raise IdentityMismatchError(
                    f"--resume: {out_dir} holds another run; it differs in {len(diff)} key(s): "
                    + "; ".join(diff)
                    + " (use another --out, or the recorded settings)"
                )
        _write_identity(out_dir, identity)
        with ResultsWriter(out_dir, resume=resume) as writer:
            yield writer, identity
