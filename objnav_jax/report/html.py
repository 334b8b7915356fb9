"""HTML building blocks of the report pages: escaping, tables, intervals, inlined media and
the page shell (styles and script inlined from ``assets/``, nothing fetched at view time)."""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Iterable, Sequence
from html import escape
from importlib import resources
from pathlib import Path

from objnav_jax.eval.results import finite_or_null
from objnav_jax.report.stats import Interval

__all__ = ["details", "fmt", "fmt_interval", "json_script", "media_uri", "page", "table"]

_MIME = {"png": "image/png", "gif": "image/gif", "mp4": "video/mp4"}


def fmt(value: object, digits: int = 3) -> str:
    """A number to ``digits`` decimals, '-' for None / NaN, anything else as text."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def fmt_interval(iv: Interval, scale: float = 100.0, digits: int = 1, signed: bool = False) -> str:
    """'43.2 [38.0, 48.1]' (times ``scale``)."""
    sign = "+" if signed else ""
    return (f"{scale * iv.mean:{sign}.{digits}f} "
            f"<span class=iv>[{scale * iv.low:{sign}.{digits}f}, {scale * iv.high:{sign}.{digits}f}]</span>")


def table(headers: Sequence[str], rows: Iterable[Sequence[object]], cls: str = "sortable",
          numeric_from: int = 1) -> str:
    """A table; cells are HTML (escape text first); columns from ``numeric_from`` align right."""
    head = "".join(f"<th{' class=num' if i >= numeric_from else ''}>{escape(h)}</th>"
                   for i, h in enumerate(headers))
    body = "".join(
        "<tr>" + "".join(f"<td{' class=num' if i >= numeric_from else ''}>{c}</td>" for i, c in enumerate(row))
        + "</tr>"
        for row in rows
    )
    return f"<table class='{cls}'><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def details(summary: str, body: str) -> str:
    return f"<details><summary>{escape(summary)}</summary>{body}</details>"


def media_uri(path: Path) -> str:
    """The file as a data URI (pictures and animations are inlined so the page can move)."""
    mime = _MIME[path.suffix.lstrip(".").lower()]
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode()


def json_script(element_id: str, data: object) -> str:
    """``data`` as a JSON script element (non-finite numbers as null), safe inside HTML (no
    '</script>' can close it)."""
    try:
        text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    except ValueError:  # a NaN somewhere: the slow path replaces every non-finite float
        text = json.dumps(finite_or_null(data), separators=(",", ":"), allow_nan=False)
    text = text.replace("<", "\\u003c")
    return f"<script type='application/json' id='{element_id}'>{text}</script>"


def _asset(name: str) -> str:
    return (resources.files("objnav_jax.report") / "assets" / name).read_text()


def page(title: str, body: str) -> str:
    """A complete HTML document with the report's CSS and JS inlined."""
    return (
        "<!DOCTYPE html><html lang=en><head><meta charset=utf-8>"
        "<meta name=viewport content='width=device-width, initial-scale=1'>"
        f"<title>{escape(title)}</title><style>{_asset('report.css')}</style></head>"
        f"<body><main>{body}</main><script>{_asset('report.js')}</script></body></html>\n"
    )
