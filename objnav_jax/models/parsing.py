"""Parsing the VLM's frontier choice, ``Selected Point: (x, y) Reason: ...``, tolerantly.

The reply is NFKC-normalised (full-width digits and brackets become ASCII), the first
coordinate pair after a "Selected Point" label is taken (or the first pair anywhere when there
is no label), brackets are optional, and the point is snapped to the nearest candidate within
``tolerance_px``. Anything else is a fallback with a reason from ``FALLBACK_REASONS``.
"""

from __future__ import annotations

import math
import re
import unicodedata
from collections.abc import Sequence
from typing import NamedTuple

__all__ = ["FALLBACK_REASONS", "ParseResult", "parse_selected_point"]

# Why a reply gave no candidate: no reply (the call timed out or the request failed: None),
# nothing written, no coordinate pair in it, the pair is farther than the tolerance from every
# candidate, or there were no candidates.
FALLBACK_REASONS = ("no_reply", "empty", "no_point", "off_candidates", "no_candidates")

_LABEL = re.compile(r"selected[\s_-]*point", re.IGNORECASE)
_NUM = r"([-+]?\d+(?:\.\d+)?)"
_PAIR = re.compile(
    rf"(?:\bx\s*[:=]\s*)?{_NUM}\s*(?:[,;]\s*|\s+)(?:\by\s*[:=]\s*)?{_NUM}(?![\d.])",
    re.IGNORECASE,
)


class ParseResult(NamedTuple):
    """``index`` of the chosen candidate (None: fall back), ``reason`` ("ok" or one of
    ``FALLBACK_REASONS``), ``point`` the (x, y) read from the reply, if any."""

    index: int | None
    reason: str
    point: tuple[float, float] | None = None


def _read_point(text: str) -> tuple[float, float] | None:
    label = _LABEL.search(text)
    for start in ([label.end()] if label else []) + [0]:
        match = _PAIR.search(text, start)
        if match:
            return float(match.group(1)), float(match.group(2))
    return None


def parse_selected_point(
    reply: str | None, candidates: Sequence[Sequence[float]], tolerance_px: float
) -> ParseResult:
    """Which of ``candidates`` ((x, y) pixels) the reply names; pure and deterministic."""
    if reply is None:
        return ParseResult(None, "no_reply")
    text = unicodedata.normalize("NFKC", reply).strip()
    if not text:
        return ParseResult(None, "empty")
    point = _read_point(text)
    if point is None:
        return ParseResult(None, "no_point")
    if len(candidates) == 0:
        return ParseResult(None, "no_candidates", point)
    dists = [math.hypot(point[0] - float(x), point[1] - float(y)) for x, y in candidates]
    best = min(range(len(dists)), key=dists.__getitem__)
    if dists[best] > tolerance_px:
        return ParseResult(None, "off_candidates", point)
    return ParseResult(best, "ok", point)
