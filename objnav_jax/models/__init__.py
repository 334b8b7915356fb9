"""Models: the batched ModelClient interface, the in-process batching server (``build_models``),
the ground-truth captioner, the sentence embedder, VLM backends (transformers, OpenAI-compatible),
prompts and reply parsing. torch and transformers are imported lazily by the backends."""

from objnav_jax.models.base import FrameSet, ModelClient, Point, VlmRequest
from objnav_jax.models.captioner import GroundTruthCaptioner, describe_labels
from objnav_jax.models.parsing import FALLBACK_REASONS, ParseResult, parse_selected_point
from objnav_jax.models.prompts import (
    Prompts,
    display_name,
    format_points,
    load_prompts,
    load_target_descriptions,
)
from objnav_jax.models.server import ModelServer, ModelTimeoutError, build_models, make_vlm

__all__ = [
    "FALLBACK_REASONS",
    "FrameSet",
    "GroundTruthCaptioner",
    "ModelClient",
    "ModelServer",
    "ModelTimeoutError",
    "ParseResult",
    "Point",
    "Prompts",
    "VlmRequest",
    "build_models",
    "describe_labels",
    "display_name",
    "format_points",
    "load_prompts",
    "load_target_descriptions",
    "make_vlm",
    "parse_selected_point",
]
