"""Small end-to-end settings for the agent and evaluation tests (fast on 2 CPU cores)."""

from __future__ import annotations

import re

from objnav_jax.config import Config, load_config
from objnav_jax.models.base import VlmRequest

SMALL = [
    "map.size_cells=240",  # 12 m x 12 m around the start
    "sim.max_steps=120",
    "sim.num_envs=2",
    "dataset.num_scenes=2",
    "dataset.episodes_per_scene=2",
    "dataset.seed=7",
    "eval.progress=false",
    "eval.num_pictures=1",
]


def small_config(selector: str = "nearest", *extra: str, base: str = "configs/procedural.yaml") -> Config:
    return load_config(base, SMALL + [f"agent.selector={selector}", *extra])


_PAIR = re.compile(r"\((\d+), (\d+)\)")


class ScriptedVlm:
    """A VLM backend for tests (the thing under test is the agent's use of it): captions and
    target descriptions are fixed sentences; frontier replies cycle through ``replies``, where
    "FIRST" names the first candidate point of the prompt and None is a timeout."""

    model_key = "scripted-test-vlm"

    def __init__(self, replies=("FIRST", "I am not sure where to go.", None)):
        self.replies = list(replies)
        self.calls = 0
        self.sent: list[str] = []

    def generate(self, requests: list[VlmRequest]) -> list[str | None]:
        out = []
        for req in requests:
            if "Selected Point" not in req.text:
                out.append("A room with a bed, a nightstand and a wardrobe.")
                continue
            reply = self.replies[self.calls % len(self.replies)]
            self.calls += 1
            if reply == "FIRST":
                x, y = _PAIR.search(req.text.split("points:", 1)[1]).groups()
                reply = f"Selected Point: ({x}, {y}) Reason: it is the closest to the target."
            self.sent.append(reply)
            out.append(reply)
        return out
