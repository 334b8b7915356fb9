"""The agent: the batched loop (paper Fig. 2), frontier selectors, semantic sources.

``BatchAgent(cfg, num_envs, models, detector)`` with ``reset_slots(slots, episodes)``,
``act(obs, collided) -> int32 [B]`` and ``release(slot) -> dict``; see docs/agent-eval.md.
"""

from objnav_jax.agent.detection import Detector, NoiseParams, noisy_labels, resolve_detector
from objnav_jax.agent.loop import BatchAgent
from objnav_jax.agent.selectors import (
    Choice,
    FrontierInfo,
    LmSelector,
    MapCrop,
    SelectRequest,
    make_selector,
    nearest_index,
    value_index,
)
from objnav_jax.agent.state import AgentState, init_state

__all__ = [
    "AgentState",
    "BatchAgent",
    "Choice",
    "Detector",
    "FrontierInfo",
    "LmSelector",
    "MapCrop",
    "NoiseParams",
    "SelectRequest",
    "init_state",
    "make_selector",
    "nearest_index",
    "noisy_labels",
    "resolve_detector",
    "value_index",
]
