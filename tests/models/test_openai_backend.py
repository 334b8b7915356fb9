"""The OpenAI-compatible backend against a small chat-completions server on 127.0.0.1."""

import base64
import io
import json
import re
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import ClassVar

import numpy as np
import pytest
from PIL import Image

from objnav_jax.config import load_config
from objnav_jax.models import FrameSet, VlmRequest, build_models, load_prompts, parse_selected_point
from objnav_jax.models.openai_vlm import OpenAiVlm

PROMPTS = load_prompts()


class _ChatHandler(BaseHTTPRequestHandler):
    """Answers like a VLM server: picks the last candidate point of the prompt and says how
    many images of which sizes it got. ``FAIL`` in the prompt: HTTP 500; ``SLOW``: answers only
    once ``release`` is set (after the client gave up); ``HUGE``: a reply larger than the client's
    bound."""

    seen: ClassVar[list] = []
    release: ClassVar[threading.Event] = threading.Event()

    def log_message(self, *args):
        pass

    def do_POST(self):
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        self.seen.append((self.path, self.headers.get("Authorization"), body))
        parts = body["messages"][0]["content"]
        text = next(p["text"] for p in parts if p["type"] == "text")
        sizes = []
        for p in parts:
            if p["type"] == "image_url":
                url = p["image_url"]["url"]
                assert url.startswith("data:image/png;base64,")
                sizes.append(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).size)
        if "FAIL" in text:
            self.send_error(500, "model crashed")
            return
        if "SLOW" in text:
            self.release.wait(60)
        points = re.findall(r"\((\d+), (\d+)\)", text.split("points:", 1)[-1])
        answer = (
            f"Selected Point: ({points[-1][0]}, {points[-1][1]}) Reason: images {sizes}" if points else "ok"
        )
        if "HUGE" in text:
            answer = "x" * 5000
        out = json.dumps(
            {
                "id": "chatcmpl-1",
                "object": "chat.completion",
                "model": body["model"],
                "choices": [
                    {"index": 0, "message": {"role": "assistant", "content": answer}, "finish_reason": "stop"}
                ],
                "usage": {"prompt_tokens": 1, "completion_tokens": 1, "total_tokens": 2},
            }
        ).encode()
        try:
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(out)))
            self.end_headers()
            self.wfile.write(out)
        except (BrokenPipeError, ConnectionResetError):  # the client gave up (the SLOW case)
            pass


@pytest.fixture
def chat_server():
    _ChatHandler.seen = []
    _ChatHandler.release = threading.Event()
    server = ThreadingHTTPServer(("127.0.0.1", 0), _ChatHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/v1", _ChatHandler.seen
    _ChatHandler.release.set()
    server.shutdown()
    server.server_close()
    thread.join()


def test_select_frontier_round_trip(chat_server, map_images, tmp_path, monkeypatch):
    url, seen = chat_server
    sem, val, points = map_images
    monkeypatch.setenv("TEST_VLM_KEY", "sk-test")
    cfg = load_config(
        None,
        [
            "vlm.backend=openai",
            f"vlm.base_url={url}",
            "vlm.api_model=llava-1.5",
            "vlm.api_key_env=TEST_VLM_KEY",
            f"vlm.cache_dir={tmp_path}",
            "vlm.max_wait_ms=1",
        ],
    )
    with build_models(cfg) as models:
        replies = models.select_frontier(
            [sem, sem],
            [val, val[:32]],
            [points, points[:2]],
            ["red: bed"] * 2,
            PROMPTS.select_frontier,
            ["bed", "sofa"],
        )
        stats = models.stats()
    assert [parse_selected_point(r, p, 1.0).index for r, p in zip(replies, [points, points[:2]])] == [2, 1]
    assert "images [(64, 64), (64, 64)]" in replies[0] and "images [(64, 64), (64, 32)]" in replies[1]
    assert len(seen) == 2 and stats["select_frontier"]["requests"] == 2
    path, auth, body = seen[0]
    assert path == "/v1/chat/completions" and auth == "Bearer sk-test"
    assert (
        body["model"] == "llava-1.5"
        and body["temperature"] == 0.0
        and body["max_tokens"] == cfg.vlm.max_new_tokens
    )
    assert [p["type"] for p in body["messages"][0]["content"]] == ["image_url", "image_url", "text"]


def test_failures_are_none_and_counted(chat_server):
    url, _ = chat_server
    vlm = OpenAiVlm(url, "m", timeout_s=3.0, max_reply_bytes=1000)  # SLOW never answers in time
    replies = vlm.generate(
        [VlmRequest("FAIL"), VlmRequest("SLOW"), VlmRequest("HUGE"), VlmRequest("points: [(3, 4)]")]
    )
    assert replies[:3] == [None, None, None] and replies[3].startswith("Selected Point: (3, 4)")
    assert vlm.errors == 3
    assert parse_selected_point(replies[0], [(3, 4)], 1.0).reason == "no_reply"
    assert OpenAiVlm("http://127.0.0.1:9/v1", "m", timeout_s=0.5).generate([VlmRequest("x")]) == [None]


def test_target_descriptions_come_from_the_server_and_are_cached(chat_server, tmp_path):
    url, seen = chat_server
    cfg = load_config(
        None,
        [
            "vlm.backend=openai",
            f"vlm.base_url={url}",
            "vlm.api_model=m",
            f"vlm.cache_dir={tmp_path}",
            "vlm.max_wait_ms=1",
        ],
    )
    for _ in range(2):
        with build_models(cfg) as models:
            assert models.describe_target(["plant"], PROMPTS.describe_target) == ["ok"]
    assert len(seen) == 1
    assert "The target is a plant." in seen[0][2]["messages"][0]["content"][-1]["text"]


def test_captions_send_every_frame_and_failures_give_empty_text(chat_server, tmp_path):
    url, seen = chat_server
    cfg = load_config(
        None,
        [
            "vlm.backend=openai",
            f"vlm.base_url={url}",
            "vlm.api_model=m",
            f"vlm.cache_dir={tmp_path}",
            "vlm.max_wait_ms=1",
        ],
    )
    frames = FrameSet(np.zeros((5, 24, 32, 3), np.uint8))
    with build_models(cfg) as models:
        assert models.caption([frames], PROMPTS.caption) == ["ok"]
        assert models.caption([frames], "FAIL " + PROMPTS.caption) == [""]
        assert models.stats()["caption"]["no_replies"] == 1
    parts = seen[0][2]["messages"][0]["content"]
    assert [p["type"] for p in parts] == ["image_url"] * 5 + ["text"] and parts[-1]["text"] == PROMPTS.caption


class _CountingHandler(BaseHTTPRequestHandler):
    """A chat server of several: notes its port per request; ``HOLD`` in the prompt waits for
    ``release`` (so that requests stay in flight), and ``arrived`` counts the requests come in."""

    hits: ClassVar[list] = []
    release: ClassVar[threading.Event] = threading.Event()
    arrived: ClassVar[threading.Semaphore] = threading.Semaphore(0)

    def log_message(self, *args):
        pass

    def do_POST(self):
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        text = next(p["text"] for p in body["messages"][0]["content"] if p["type"] == "text")
        port = self.server.server_address[1]
        self.hits.append(port)
        self.arrived.release()
        if "HOLD" in text:
            self.release.wait(60)
        out = json.dumps({"choices": [{"message": {"content": f"Selected Point: (1, 2) from {port}"}}]}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(out)))
        self.end_headers()
        self.wfile.write(out)


@pytest.fixture
def three_servers():
    _CountingHandler.hits = []
    _CountingHandler.release = threading.Event()
    _CountingHandler.arrived = threading.Semaphore(0)
    servers = [ThreadingHTTPServer(("127.0.0.1", 0), _CountingHandler) for _ in range(3)]
    threads = [threading.Thread(target=s.serve_forever, daemon=True) for s in servers]
    for t in threads:
        t.start()
    yield [s.server_address[1] for s in servers]
    _CountingHandler.release.set()
    for s, t in zip(servers, threads):
        s.shutdown()
        s.server_close()
        t.join()


def test_requests_spread_over_a_list_of_servers_least_loaded(three_servers, tmp_path):
    ports = three_servers
    urls = [f"http://127.0.0.1:{p}/v1" for p in ports]
    cfg = load_config(None, ["vlm.backend=openai", f"vlm.base_url=[{', '.join(urls)}]", "vlm.api_model=m",
                             f"vlm.cache_dir={tmp_path}", "vlm.max_batch_size=2"])
    vlm = OpenAiVlm.from_config(cfg.vlm)
    assert vlm.urls == [u + "/chat/completions" for u in urls]
    # six requests held in flight at once: least-loaded puts two on each server
    batch = threading.Thread(target=lambda: held.extend(vlm.generate([VlmRequest("HOLD")] * 6)))
    held: list = []
    batch.start()
    for _ in range(6):
        assert _CountingHandler.arrived.acquire(timeout=30)
    assert sorted(_CountingHandler.hits.count(p) for p in ports) == [2, 2, 2] and vlm.served == [2, 2, 2]
    _CountingHandler.release.set()
    batch.join(30)
    assert len(held) == 6 and all(r.startswith("Selected Point: (1, 2)") for r in held)


def test_a_busy_server_gets_no_more_until_the_others_are_as_busy(three_servers):
    ports = three_servers
    vlm = OpenAiVlm([f"http://127.0.0.1:{p}/v1" for p in ports], "m", max_parallel=4)
    slow = threading.Thread(target=lambda: vlm.generate([VlmRequest("HOLD")]))
    slow.start()
    assert _CountingHandler.arrived.acquire(timeout=30)  # in flight on the first server
    replies = [vlm.generate([VlmRequest("quick")])[0] for _ in range(4)]  # one at a time
    assert [r.rsplit(" ", 1)[1] for r in replies] == [str(ports[1]), str(ports[2])] * 2
    assert _CountingHandler.hits.count(ports[0]) == 1
    _CountingHandler.release.set()
    slow.join(30)
