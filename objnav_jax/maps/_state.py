"""The map state of one environment (a pytree) and its channel layout."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from objnav_jax.maps._checks import MapInputError, check_array
from objnav_jax.maps._spec import MapSpec

__all__ = [
    "CATEGORY_OFFSET",
    "CURRENT",
    "EXPLORED",
    "OBSTACLE",
    "VISITED",
    "MapState",
    "check_spec",
    "check_state",
    "init_map",
]

OBSTACLE = 0  # points in the obstacle height band
EXPLORED = 1  # cells any point fell in, plus the free space along the camera rays
CURRENT = 2  # the agent's cell neighbourhood this step (cleared every step)
VISITED = 3  # every cell ever in CURRENT
CATEGORY_OFFSET = 4  # category k (1-based) is channel CATEGORY_OFFSET + k - 1 


class MapState(NamedTuple):
    """One environment's maps; batch with a leading axis and ``jax.vmap``.

    grid        uint8   [C, N, M]  binary channels (0 or 1), layout above
    value       float32 [N, M]     value map V (paper III.B)
    confidence  float32 [N, M]     "decay": 1 where ever observed; "confidence": VLFM's weight
    """

    grid: jnp.ndarray
    value: jnp.ndarray
    confidence: jnp.ndarray


def check_spec(op: str, spec) -> None:
    """Raise unless ``spec`` is a MapSpec (the static first argument of the ops)."""
    if not isinstance(spec, MapSpec):
        raise MapInputError(f"{op}: spec must be a MapSpec, got {type(spec).__name__}")


def check_state(op: str, spec: MapSpec, state) -> None:
    """Raise unless ``state`` is a MapState of ``spec``'s sizes (one environment's)."""
    if not isinstance(state, MapState):
        raise MapInputError(f"{op}: state must be a MapState, got {type(state).__name__}")
    n, m = ("N", spec.rows), ("M", spec.cols)
    check_array(op, "state.grid", state.grid, (("C", spec.num_channels), n, m), "mask")
    check_array(op, "state.value", state.value, (n, m), "float")
    check_array(op, "state.confidence", state.confidence, (n, m), "float")


def init_map(spec: MapSpec) -> MapState:
    """An empty map with the cells within ``explored_radius_m`` of the origin explored."""
    check_spec("init_map", spec)
    rows = jnp.arange(spec.rows, dtype=jnp.float32)[:, None] + 0.5 - spec.rows // 2
    cols = jnp.arange(spec.cols, dtype=jnp.float32)[None, :] + 0.5 - spec.cols // 2
    radius = spec.explored_radius_m / spec.resolution_m
    footprint = (rows * rows + cols * cols) <= radius * radius
    grid = jnp.zeros((spec.num_channels, spec.rows, spec.cols), jnp.uint8)
    grid = grid.at[EXPLORED].set(footprint.astype(jnp.uint8))
    value = jnp.zeros((spec.rows, spec.cols), jnp.float32)
    confidence = jnp.zeros((spec.rows, spec.cols), jnp.float32)  # a separate buffer (donation)
    return MapState(grid=grid, value=value, confidence=confidence)
