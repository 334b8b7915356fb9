"""An OpenAI-compatible chat-completions VLM backend (vLLM, llama.cpp server, Ollama, ...).

Each request is one POST to ``{base_url}/chat/completions`` with the images as base64 PNG data
URLs before the text, ``temperature`` 0 and ``max_tokens``; a batch runs its requests
concurrently (at most ``max_parallel`` at once per server). With several base URLs (one server
per GPU) each request goes to the server with the fewest requests in flight
(:class:`~objnav_jax.models.balance.LeastLoaded`); ``served`` counts them per server. Requests are bounded: ``timeout_s`` per
request and at most ``max_reply_bytes`` read. A failed request gives None (counted in
``errors``) so the caller falls back instead of stopping the run.
"""

from __future__ import annotations

import base64
import io
import json
import os
import threading
import urllib.error
import urllib.request
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from objnav_jax.models.balance import LeastLoaded
from objnav_jax.models.base import VlmRequest

__all__ = ["OpenAiVlm", "png_data_url"]


def png_data_url(image: np.ndarray) -> str:
    """uint8 [H, W, 3] -> ``data:image/png;base64,...``."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image, np.uint8)).save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _reply_text(body: dict) -> str:
    content = body["choices"][0]["message"]["content"]
    if isinstance(content, list):  # some servers answer with content parts
        content = "".join(p.get("text", "") for p in content if isinstance(p, dict))
    if not isinstance(content, str):
        raise TypeError("message.content is not text")
    return content


class OpenAiVlm:
    """``generate(requests) -> list[str | None]`` through a chat-completions server."""

    def __init__(
        self,
        base_url: str | Sequence[str],
        model: str,
        api_key: str | None = None,
        max_new_tokens: int = 64,
        timeout_s: float = 120.0,
        max_parallel: int = 8,
        max_reply_bytes: int = 1 << 20,
    ):
        bases = [base_url] if isinstance(base_url, str) else list(base_url)
        if not bases:
            raise ValueError("OpenAiVlm needs at least one base URL")
        self.urls = [b.rstrip("/") + "/chat/completions" for b in bases]
        self.url = self.urls[0]
        self.model = model
        # one model behind every URL: the first names the cache of target descriptions
        self.model_key = f"openai:{bases[0].rstrip('/')}:{model}"
        self._balance = LeastLoaded(len(self.urls))
        self.api_key = api_key
        self.max_new_tokens = max_new_tokens
        self.timeout_s = timeout_s
        self.max_reply_bytes = max_reply_bytes
        self._pool = ThreadPoolExecutor(max_workers=max_parallel * len(self.urls), thread_name_prefix="openai-vlm")
        self._lock = threading.Lock()
        self.errors = 0
        self.last_error = ""

    @classmethod
    def from_config(cls, vlm_cfg: Any) -> OpenAiVlm:
        """From ``objnav_jax.config.VlmConfig`` (the key is read from ``vlm.api_key_env``)."""
        return cls(
            vlm_cfg.base_url,
            vlm_cfg.api_model,
            api_key=os.environ.get(vlm_cfg.api_key_env) or None,
            max_new_tokens=vlm_cfg.max_new_tokens,
            timeout_s=vlm_cfg.timeout_s,
            max_parallel=vlm_cfg.max_batch_size,
        )

    def payload(self, request: VlmRequest) -> dict:
        """The chat-completions JSON body of one request."""
        parts = [{"type": "image_url", "image_url": {"url": png_data_url(im)}} for im in request.images]
        parts.append({"type": "text", "text": request.text})
        return {
            "model": self.model,
            "messages": [{"role": "user", "content": parts}],
            "max_tokens": self.max_new_tokens,
            "temperature": 0.0,
        }

    def _post(self, request: VlmRequest) -> str | None:
        headers = {"Content-Type": "application/json"}
        if self.api_key:
            headers["Authorization"] = f"Bearer {self.api_key}"
        data = json.dumps(self.payload(request)).encode()
        server = self._balance.acquire()
        http_request = urllib.request.Request(self.urls[server], data=data, headers=headers, method="POST")
        try:
            with urllib.request.urlopen(http_request, timeout=self.timeout_s) as resp:
                raw = resp.read(self.max_reply_bytes + 1)
            if len(raw) > self.max_reply_bytes:
                raise ValueError(f"reply longer than {self.max_reply_bytes} bytes")
            return _reply_text(json.loads(raw))
        except (urllib.error.URLError, OSError, ValueError, KeyError, IndexError, TypeError) as err:
            with self._lock:
                self.errors += 1
                self.last_error = f"{type(err).__name__}: {err}"
            return None
        finally:
            self._balance.release(server)

    @property
    def served(self) -> list[int]:
        """Requests sent to each base URL so far (in the order given)."""
        return list(self._balance.calls)

    def generate(self, requests: Sequence[VlmRequest]) -> list[str | None]:
        return list(self._pool.map(self._post, requests))
