"""The report in a real headless browser (Debian's chromium over the DevTools protocol): no
console errors, every image and plot loads, the table filters by category and by failure
reason, an episode opens with its picture; screenshots are saved."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from objnav_jax.report import write_report

pytest.importorskip("aiohttp", reason="aiohttp (installed with the ray extra) drives the browser")
from tests.report.browser import chromium, open_page  # after the skip: it needs aiohttp

pytestmark = pytest.mark.skipif(chromium() is None, reason="chromium not installed (.ci/run installs it)")

IMAGES_LOADED = """Promise.all(Array.from(document.images).map((img) => img.complete ? null :
    new Promise((ok) => { img.onload = img.onerror = ok; }))).then(() => ({
  images: Array.from(document.images).map((img) => img.naturalWidth),
  svgs: Array.from(document.querySelectorAll("div.plot svg")).map((s) => s.getBoundingClientRect().width),
}))"""

VISIBLE_ROWS = """Array.from(document.querySelectorAll("#episode-table tbody tr")).filter((tr) => !tr.hidden)
  .map((tr) => { const c = tr.cells; return {cat: c[3].textContent, fail: c[12].textContent}; })"""


def _filter(key: str, value: str) -> str:
    return (f"(() => {{ const s = document.querySelector('select[data-filter={key}]'); s.value = {json.dumps(value)};"
            " s.dispatchEvent(new Event('change')); return s.value; })()")


def _browse(url: str, work) -> None:
    asyncio.run(asyncio.wait_for(open_page(url, work), 120))


def test_run_report_in_chromium(make_run, tmp_path: Path) -> None:
    run = make_run(n=120)
    html = write_report([run])
    records = [json.loads(x) for x in (run / "episodes.jsonl").read_text().splitlines()]
    seen: dict = {}

    async def work(page) -> None:
        seen["loaded"] = await page.evaluate(IMAGES_LOADED)
        seen["all"] = len(await page.evaluate(VISIBLE_ROWS))
        assert await page.evaluate(_filter("cat", "bed")) == "bed"
        seen["bed"] = await page.evaluate(VISIBLE_ROWS)
        await page.evaluate(_filter("cat", ""))
        await page.evaluate("location.hash = '#failure=max_steps'; new Promise((ok) => setTimeout(ok, 100))")
        seen["max_steps"] = await page.evaluate(VISIBLE_ROWS)
        await page.evaluate("document.querySelector('#episode-table tbody tr[data-i=\"0\"]').click()")
        seen["episode"] = await page.evaluate(
            "new Promise((ok) => { const img = document.querySelector('#episode-body img');"
            " if (!img) return ok(null); if (img.complete) return ok(img.naturalWidth);"
            " img.onload = img.onerror = () => ok(img.naturalWidth); })")
        seen["chosen"] = await page.evaluate("document.querySelectorAll('.traces g.chosen').length")
        await page.screenshot(tmp_path / "report.png")
        seen["errors"] = list(page.errors)

    _browse(html.as_uri(), work)
    assert seen["errors"] == []
    assert seen["loaded"]["images"] and all(w > 0 for w in seen["loaded"]["images"])
    assert len(seen["loaded"]["svgs"]) == 2 and all(w > 0 for w in seen["loaded"]["svgs"])
    assert seen["all"] == len(records)
    assert {r["cat"] for r in seen["bed"]} == {"bed"}
    assert len(seen["bed"]) == sum(r["object_category"] == "bed" for r in records) > 0
    assert {r["fail"] for r in seen["max_steps"]} == {"max_steps"}
    assert len(seen["max_steps"]) == sum(r["failure_reason"] == "max_steps" for r in records) > 0
    assert seen["episode"] and seen["episode"] > 0  # record 0 has a picture in pictures/
    assert seen["chosen"] == 1
    png = (tmp_path / "report.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000


def test_comparison_report_in_chromium(make_run, tmp_path: Path) -> None:
    html = write_report([make_run("a", n=40, seed=1), make_run("b", n=40, seed=2)], tmp_path / "compare.html")
    seen: dict = {}

    async def work(page) -> None:
        seen["loaded"] = await page.evaluate(IMAGES_LOADED)
        seen["rows"] = await page.evaluate("document.querySelectorAll('table').length")
        await page.screenshot(tmp_path / "compare.png")
        seen["errors"] = list(page.errors)

    _browse(html.as_uri(), work)
    assert seen["errors"] == []
    assert len(seen["loaded"]["images"]) >= 2 and all(w > 0 for w in seen["loaded"]["images"])
    assert seen["rows"] == 3
