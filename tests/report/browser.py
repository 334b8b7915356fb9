"""A small headless-chromium driver over the DevTools protocol (aiohttp's websocket client,
already installed with ray[default]): open a page, collect console errors, evaluate JS,
take a screenshot. Used by the report's browser tests."""

from __future__ import annotations

import asyncio
import base64
import json
import os
import shutil
import signal
import tempfile
import time
from pathlib import Path

import aiohttp

__all__ = ["FLAGS", "Page", "chromium", "open_page"]

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync")


def chromium() -> str | None:
    """The chromium executable, or None."""
    return shutil.which("chromium") or (str(Path("/usr/bin/chromium")) if Path("/usr/bin/chromium").exists() else None)


class Page:
    """One page target: ``evaluate`` JS, ``screenshot``; ``errors`` holds console errors,
    uncaught exceptions and failed loads seen so far."""

    def __init__(self, ws: aiohttp.ClientWebSocketResponse):
        self._ws = ws
        self._next = 0
        self._replies: dict[int, asyncio.Future] = {}
        self._events: dict[str, asyncio.Event] = {}
        self.errors: list[str] = []
        self._reader = asyncio.create_task(self._read())

    async def _read(self) -> None:
        async for msg in self._ws:
            data = json.loads(msg.data)
            if "id" in data:
                self._replies.pop(data["id"]).set_result(data)
                continue
            method, params = data.get("method"), data.get("params", {})
            if method == "Runtime.consoleAPICalled" and params.get("type") == "error":
                self.errors.append("console: " + " ".join(str(a.get("value", a.get("description"))) for a in params["args"]))
            elif method == "Runtime.exceptionThrown":
                self.errors.append("exception: " + json.dumps(params["exceptionDetails"])[:500])
            elif method == "Log.entryAdded" and params["entry"].get("level") == "error":
                self.errors.append("log: " + params["entry"].get("text", ""))
            self._events.setdefault(method, asyncio.Event()).set()

    async def send(self, method: str, **params) -> dict:
        self._next += 1
        reply = asyncio.get_running_loop().create_future()
        self._replies[self._next] = reply
        await self._ws.send_str(json.dumps({"id": self._next, "method": method, "params": params}))
        data = await asyncio.wait_for(reply, 30)
        if "error" in data:
            raise RuntimeError(f"{method}: {data['error']}")
        return data["result"]

    async def wait_for(self, method: str, timeout: float = 30) -> None:
        await asyncio.wait_for(self._events.setdefault(method, asyncio.Event()).wait(), timeout)

    async def evaluate(self, expression: str):
        """The JSON value of ``expression`` (promises awaited); an exception raises."""
        res = await self.send("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in res:
            raise RuntimeError(f"{expression[:80]}: {res['exceptionDetails']}")
        return res["result"].get("value")

    async def screenshot(self, path: Path) -> None:
        png = await self.send("Page.captureScreenshot", format="png")
        Path(path).write_bytes(base64.b64decode(png["data"]))


async def _page_ws(port_file: Path, proc: asyncio.subprocess.Process, timeout: float = 30) -> str:
    t0 = time.monotonic()
    while not port_file.exists() or not port_file.read_text().strip():
        if proc.returncode is not None or time.monotonic() - t0 > timeout:
            raise RuntimeError(f"chromium did not start (exit code {proc.returncode})")
        await asyncio.sleep(0.1)
    port = port_file.read_text().split()[0]
    async with aiohttp.ClientSession() as s, s.get(f"http://127.0.0.1:{port}/json/list") as r:
        targets = await r.json()
    return next(t["webSocketDebuggerUrl"] for t in targets if t["type"] == "page")


async def open_page(url: str, work, width: int = 1280, height: int = 900) -> None:
    """Start chromium, load ``url`` at width x height, then ``await work(page)``; chromium is
    stopped afterwards whatever happens."""
    with tempfile.TemporaryDirectory(ignore_cleanup_errors=True) as profile:
        cmd = [chromium(), *FLAGS, f"--user-data-dir={profile}", "--remote-debugging-port=0", "about:blank"]
        proc = await asyncio.create_subprocess_exec(*cmd, stdout=asyncio.subprocess.DEVNULL,
                                                    stderr=asyncio.subprocess.DEVNULL, start_new_session=True)
        try:
            ws_url = await _page_ws(Path(profile) / "DevToolsActivePort", proc)
            async with aiohttp.ClientSession() as s, s.ws_connect(ws_url, max_msg_size=0) as ws:
                page = Page(ws)
                for domain in ("Page", "Runtime", "Log"):
                    await page.send(f"{domain}.enable")
                await page.send("Emulation.setDeviceMetricsOverride", width=width, height=height,
                                deviceScaleFactor=1, mobile=False)
                await page.send("Page.navigate", url=url)
                await page.wait_for("Page.loadEventFired")
                await work(page)
        finally:  # chromium and its helper processes: the session this call started
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                await asyncio.wait_for(proc.wait(), 10)
            except TimeoutError:
                os.killpg(proc.pid, signal.SIGKILL)
                await proc.wait()
