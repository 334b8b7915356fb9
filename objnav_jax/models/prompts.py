"""Prompt templates, offline target descriptions and the on-disk cache of model-generated ones.

The paper's prompts and the offline T_target sentences ship with the package
(objnav_jax/models/data/prompts.yaml, .../target_descriptions.yaml): an empty
``vlm.prompts_file`` / ``vlm.target_descriptions_file`` means those; a path means a file of
the same shape."""

from __future__ import annotations

import hashlib
import os
import string
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from objnav_jax.categories import ALL_CATEGORIES, CATEGORIES
from objnav_jax.errors import UserError

__all__ = [
    "PACKAGED_PROMPTS",
    "PACKAGED_TARGET_DESCRIPTIONS",
    "PLACEHOLDERS",
    "Prompts",
    "TargetDescriptionCache",
    "display_name",
    "fill",
    "format_points",
    "load_prompts",
    "load_target_descriptions",
]

PACKAGED_PROMPTS = Path(__file__).resolve().parent / "data" / "prompts.yaml"
PACKAGED_TARGET_DESCRIPTIONS = Path(__file__).resolve().parent / "data" / "target_descriptions.yaml"
# MP3D's extra goal categories (objnav_jax.categories.EXTRA_CATEGORIES), where a file lacks them
PACKAGED_EXTRA_TARGET_DESCRIPTIONS = PACKAGED_TARGET_DESCRIPTIONS.with_name("target_descriptions_extra.yaml")

# Placeholders each template may use.
PLACEHOLDERS: dict[str, frozenset[str]] = {
    "caption": frozenset(),
    "describe_target": frozenset({"target"}),
    "select_frontier": frozenset({"points", "semantic_info", "target"}),
}


@dataclass(frozen=True)
class Prompts:
    caption: str
    describe_target: str
    select_frontier: str


def display_name(category: str) -> str:
    """How a category is named in a prompt: ``tv_monitor`` -> ``tv monitor``."""
    return category.replace("_", " ")


def format_points(points: Sequence[Sequence[float]]) -> str:
    """``[(x1, y1), (x2, y2)]`` with integer pixel coordinates."""
    return "[" + ", ".join(f"({round(float(x))}, {round(float(y))})" for x, y in points) + "]"


def _fields(template: str) -> set[str]:
    return {name for _, name, _, _ in string.Formatter().parse(template) if name is not None}


def fill(template: str, **values: str) -> str:
    """``template.format(**values)`` where unused values are allowed and unknown fields raise."""
    missing = _fields(template) - values.keys()
    if missing:
        raise UserError(f"prompt template uses unknown placeholder(s) {sorted(missing)}: {template[:60]!r}")
    return template.format(**values)


def load_prompts(path: str | Path = "") -> Prompts:
    """Read and check a prompts file (empty: the package's): the three keys, strings, known
    placeholders only."""
    p = Path(path) if str(path) else PACKAGED_PROMPTS
    if not p.is_file():
        raise UserError(f"vlm.prompts_file={path}: file not found")
    try:
        raw = yaml.safe_load(p.read_text())
    except yaml.YAMLError:
        raise UserError(f"{path}: not valid YAML") from None
    if not isinstance(raw, dict) or set(raw) != set(PLACEHOLDERS):
        raise UserError(f"{path}: expected exactly the keys {sorted(PLACEHOLDERS)}")
    for key, allowed in PLACEHOLDERS.items():
        if not isinstance(raw[key], str) or not raw[key].strip():
            raise UserError(f"{path}: {key} must be a non-empty string")
        try:
            unknown = _fields(raw[key]) - allowed
        except ValueError as err:
            raise UserError(f"{path}: {key}: {err}") from None
        if unknown:
            raise UserError(
                f"{path}: {key} uses unknown placeholder(s) {sorted(unknown)} (allowed: {sorted(allowed)})"
            )
    return Prompts(**{k: raw[k].strip() for k in PLACEHOLDERS})


def load_target_descriptions(path: str | Path = "") -> dict[str, str]:
    """category -> T_target sentence (empty path: the package's); each of the sixteen
    ``CATEGORIES`` must be present; the ``EXTRA_CATEGORIES`` (MP3D's) the file does not give come
    from the package's ``target_descriptions_extra.yaml``."""
    p = Path(path) if str(path) else PACKAGED_TARGET_DESCRIPTIONS
    if not p.is_file():
        raise UserError(f"vlm.target_descriptions_file={path}: file not found")
    try:
        raw = yaml.safe_load(p.read_text())
    except yaml.YAMLError:
        raise UserError(f"{path}: not valid YAML") from None
    if not isinstance(raw, dict):
        raise UserError(f"{path}: expected a mapping category -> sentence")
    missing = [c for c in CATEGORIES if not isinstance(raw.get(c), str) or not raw[c].strip()]
    if missing:
        raise UserError(f"{path}: no description for {', '.join(missing)}")
    extra = yaml.safe_load(PACKAGED_EXTRA_TARGET_DESCRIPTIONS.read_text())
    given = {c: raw[c].strip() for c in ALL_CATEGORIES if isinstance(raw.get(c), str) and raw[c].strip()}
    return {c: given.get(c) or extra[c].strip() for c in ALL_CATEGORIES}


class TargetDescriptionCache:
    """Model-generated T_target per category, cached in one YAML file per (model, prompt).

    ``get`` generates the missing categories in one batch and stores them; a category whose
    generation failed (None) gets ``fallback[category]`` and is not stored, so a later run retries.
    """

    def __init__(self, cache_dir: str | Path | None, model_key: str, fallback: dict[str, str]):
        self.cache_dir = Path(cache_dir) if cache_dir else None  # None: keep them in memory only
        self.model_key = model_key
        self.fallback = fallback
        self._memory: dict[str, str] = {}
        self._lock = threading.Lock()

    def path(self, prompt: str) -> Path | None:
        digest = hashlib.sha256(f"{self.model_key}\n{prompt}".encode()).hexdigest()[:16]
        return None if self.cache_dir is None else self.cache_dir / f"target_descriptions_{digest}.yaml"

    def _read(self, path: Path | None) -> dict[str, str]:
        if path is None:
            return dict(self._memory)
        if not path.is_file():
            return {}
        raw = yaml.safe_load(path.read_text()) or {}
        return dict(raw.get("descriptions", {}))

    def get(
        self,
        categories: Sequence[str],
        prompt: str,
        generate: Callable[[list[str]], list[str | None]],
    ) -> list[str]:
        """Descriptions for ``categories``; ``generate(missing)`` is called at most once."""
        with self._lock:
            path = self.path(prompt)
            known = self._read(path)
            missing = sorted({c for c in categories if c not in known})
            if missing:
                fresh = {c: r.strip() for c, r in zip(missing, generate(missing)) if r and r.strip()}
                if fresh and path is None:
                    known.update(fresh)
                    self._memory.update(fresh)
                elif fresh:
                    known.update(fresh)
                    self.cache_dir.mkdir(parents=True, exist_ok=True)
                    tmp = path.with_suffix(f".tmp{os.getpid()}")
                    body = {"model": self.model_key, "prompt": prompt, "descriptions": known}
                    tmp.write_text(yaml.safe_dump(body, sort_keys=True, allow_unicode=True))
                    os.replace(tmp, path)
            return [known.get(c) or self.fallback[c] for c in categories]
