"""The agent: its per-slot step (written once for both drivers), the host loop's batched agent,
frontier selectors, semantic sources.

``step.pre_select`` / ``step.post_select`` / ``step.device_step`` are one slot's step on the
device; ``BatchAgent(cfg, num_envs, models, truth_grid)`` with ``reset_slots(slots,
episodes)``, ``act(obs, collided) -> int32 [B]`` and ``release(slot) -> dict`` runs it for B
slots from the host; see docs/agent-eval.md.
"""

from objnav_jax.agent.detection import NoiseParams, detects_at, needs_model_server, noisy_labels
from objnav_jax.agent.loop import BatchAgent
from objnav_jax.agent.selectors import (
    Choice,
    FrontierInfo,
    LmSelector,
    MapCrop,
    Needs,
    SelectRequest,
    make_selector,
    selector_info,
    value_index,
)
from objnav_jax.agent.state import AgentState, init_state
from objnav_jax.agent.step import Candidates, SlotCarry, StepParams, device_step, post_select, pre_select

__all__ = [
    "AgentState",
    "BatchAgent",
    "Candidates",
    "Choice",
    "FrontierInfo",
    "LmSelector",
    "MapCrop",
    "Needs",
    "NoiseParams",
    "SelectRequest",
    "SlotCarry",
    "StepParams",
    "detects_at",
    "device_step",
    "init_state",
    "make_selector",
    "needs_model_server",
    "noisy_labels",
    "post_select",
    "pre_select",
    "selector_info",
    "value_index",
]
