"""Agent dynamics: habitat-lab's discrete ObjectNav actions on the column grid, no sliding.

``move_forward`` moves ``forward_m`` along the heading if the agent disc (``radius_m``) at the
new position overlaps no obstacle cell (ground_truth.obstacles: columns taller than
OBSTACLE_MIN_M; cells outside the grid count as obstacles); otherwise the agent stays and the
step counts a collision. ``turn_left`` / ``turn_right`` add / subtract ``turn_rad`` to the yaw
(CCW about +y seen from above); ``stop`` changes nothing. Yaw 0 looks along world -z, so the
heading vector in (x, z) is (-sin yaw, -cos yaw).

Write the single-agent function, ``jax.vmap`` it over environments at the call site.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp

from objnav_jax.sim.procedural.scene_types import CELL_M, X_MIN, Z_MIN
from objnav_jax.sim.types import ACTION_MOVE_FORWARD, ACTION_TURN_LEFT, ACTION_TURN_RIGHT

__all__ = ["AgentState", "DynamicsSpec", "collides", "step_agent", "wrap_angle"]


@dataclass(frozen=True)
class DynamicsSpec:
    """Static step parameters (hashable: a jit static argument)."""

    forward_m: float = 0.25
    turn_rad: float = math.radians(30.0)
    radius_m: float = 0.18
    grid_rows: int = 320
    grid_cols: int = 320

    @property
    def window(self) -> int:
        """Half-width in cells of the neighbourhood that can touch the disc."""
        return int(math.ceil(self.radius_m / CELL_M)) + 1


class AgentState(NamedTuple):
    """World pose of one agent: x, z (metres, f32 []), yaw (rad, f32 [], in (-pi, pi])."""

    x: jax.Array
    z: jax.Array
    yaw: jax.Array


def wrap_angle(a: jax.Array) -> jax.Array:
    """Angle in (-pi, pi]."""
    return jnp.pi - jnp.mod(jnp.pi - a, 2 * jnp.pi)


def collides(spec: DynamicsSpec, blocked: jax.Array, x: jax.Array, z: jax.Array) -> jax.Array:
    """bool []: the disc of ``spec.radius_m`` at world (x, z) overlaps a blocked cell.

    blocked: bool [N * M] (row-major grid, ground_truth.obstacles).
    """
    k = spec.window
    gc, gr = (x - X_MIN) / CELL_M, (z - Z_MIN) / CELL_M
    off = jnp.arange(-k, k + 1, dtype=jnp.float32)
    rows = jnp.floor(gr) + off[:, None]  # [K, 1]
    cols = jnp.floor(gc) + off[None, :]  # [1, K]
    gap_r = jnp.maximum(jnp.maximum(rows - gr, gr - (rows + 1.0)), 0.0)
    gap_c = jnp.maximum(jnp.maximum(cols - gc, gc - (cols + 1.0)), 0.0)
    near = (gap_r**2 + gap_c**2) * CELL_M**2 < spec.radius_m**2  # [K, K]
    inside = (rows >= 0) & (rows < spec.grid_rows) & (cols >= 0) & (cols < spec.grid_cols)
    cell = jnp.where(inside, rows.astype(jnp.int32) * spec.grid_cols + cols.astype(jnp.int32), 0)
    hit = jnp.where(inside, blocked[cell], True)
    return jnp.any(near & hit)


def step_agent(spec: DynamicsSpec, blocked: jax.Array, state: AgentState, action: jax.Array) -> tuple[AgentState, jax.Array]:
    """Apply one int32 [] action; returns the new state and bool [] collided."""
    nx = state.x - spec.forward_m * jnp.sin(state.yaw)
    nz = state.z - spec.forward_m * jnp.cos(state.yaw)
    forward = action == ACTION_MOVE_FORWARD
    collided = forward & collides(spec, blocked, nx, nz)
    moved = forward & ~collided
    turn = jnp.where(action == ACTION_TURN_LEFT, 1.0, jnp.where(action == ACTION_TURN_RIGHT, -1.0, 0.0))
    new = AgentState(
        x=jnp.where(moved, nx, state.x).astype(jnp.float32),
        z=jnp.where(moved, nz, state.z).astype(jnp.float32),
        yaw=wrap_angle(state.yaw + turn * spec.turn_rad).astype(jnp.float32),
    )
    return new, collided
