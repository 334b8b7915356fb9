"""The built-in simulator's pure core: one slot's state as a pytree, its view and its step.

:class:`~objnav_jax.sim.procedural.env.ProceduralEnv` vmaps these over its slots; the jitted
rollout (objnav_jax/eval/rollout.py) runs them inside its episode loop. Write the single-slot
function, vmap at the call site.

* :class:`SimParams` (static, hashable): the renderer's and the dynamics' specs.
* :class:`SimState` (pytree): the slot's scene tables i32 [G*G] (render.pack_scene), its blocked
  cells bool [G*G] (ground_truth.obstacles), its episode start f32 [3] (world x, z metres, yaw
  rad) and the agent's world pose.
* :func:`observe` -> (rgb / depth / semantic / instance images, episode-frame pose f32 [3]);
  :func:`step` -> (new state, collided bool []).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from objnav_jax.sim.procedural import dynamics
from objnav_jax.sim.procedural.render import Records, RenderSpec, Views, column_records, shade_pixels
from objnav_jax.sim.procedural.scene_types import GRID_CELLS

__all__ = ["SimParams", "SimState", "observe", "pixels", "pose", "records", "sim_params", "start_state", "step"]


@dataclass(frozen=True)
class SimParams:
    """Everything static of the simulator (a jit static argument)."""

    render: RenderSpec
    dynamics: dynamics.DynamicsSpec


class SimState(NamedTuple):
    """One slot: tables i32 [G*G], blocked bool [G*G], start f32 [3] (world x, z, yaw), agent
    (world x, z, yaw, f32 [] each)."""

    tables: jax.Array
    blocked: jax.Array
    start: jax.Array
    agent: dynamics.AgentState


def sim_params(cfg) -> SimParams:
    """The SimParams of ``cfg.sim`` (image size, camera, actions, agent radius)."""
    s = cfg.sim
    return SimParams(
        RenderSpec(s.width, s.height, s.hfov_deg, s.camera_height_m, s.min_depth_m, s.max_depth_m,
                   GRID_CELLS, GRID_CELLS),
        dynamics.DynamicsSpec(s.forward_step_m, math.radians(s.turn_angle_deg), s.agent_radius_m,
                              GRID_CELLS, GRID_CELLS),
    )


def start_state(tables: jax.Array, blocked: jax.Array, start: jax.Array) -> SimState:
    """An episode's first state: the agent at ``start`` (world x, z, yaw)."""
    start = jnp.asarray(start, jnp.float32)
    return SimState(tables, blocked, start, dynamics.AgentState(start[0], start[1], start[2]))


def pose(state: SimState) -> jax.Array:
    """f32 [3] episode-frame pose (x forward, y left, metres; theta CCW, rad) relative to the start."""
    a, (sx, sz, ys) = state.agent, (state.start[0], state.start[1], state.start[2])
    dx, dz = a.x - sx, a.z - sz
    px = -dx * jnp.sin(ys) - dz * jnp.cos(ys)
    py = -dx * jnp.cos(ys) + dz * jnp.sin(ys)
    return jnp.stack([px, py, dynamics.wrap_angle(a.yaw - ys)]).astype(jnp.float32)


def records(params: SimParams, state: SimState) -> Records:
    """The renderer's first stage: every image column's visible surfaces."""
    a = state.agent
    return column_records(params.render, state.tables, a.x, a.z, a.yaw)


def pixels(params: SimParams, recs: Records) -> Views:
    """The renderer's second stage: every pixel from its column's records."""
    return shade_pixels(params.render, recs)


def observe(params: SimParams, state: SimState) -> tuple[Views, jax.Array]:
    """(images, episode-frame pose f32 [3]) of one slot. The two render stages are kept apart:
    fused, XLA on a CPU recomputes work per pixel (ProceduralEnv jits them separately)."""
    recs = lax.optimization_barrier(records(params, state))
    return _materialized(pixels(params, recs), pose(state))


def _materialized(views: Views, where: jax.Array) -> tuple[Views, jax.Array]:
    """The per-pixel depth, semantic and instance images computed once, as arrays.

    Left to itself XLA:CPU fuses the pixel stage into every consumer in the same program (the
    jitted rollout's map fusion reads depth in four passes) and recomputes it in each: 0.4 ms
    more per slot-step at 160 x 120 (docs/maps-fusion.md). A conditional's result is an array;
    its other branch (a non-finite pose: NaN depth, which the map ignores, and empty labels)
    keeps XLA from folding it away. Each image must differ between the branches: one passed
    through unchanged is forwarded out of the conditional and fused again (semantic and
    instance were, into the map fusion and the detection tally: 0.6 ms more per slot-step).
    ``lax.optimization_barrier`` does not stop this fusion."""

    def unseen(depth, semantic, instance):
        return jnp.full_like(depth, jnp.nan), jnp.zeros_like(semantic), jnp.zeros_like(instance)

    images = (views.depth, views.semantic, views.instance)
    depth, semantic, instance = lax.cond(jnp.all(jnp.isfinite(where)), lambda *a: a, unseen, *images)
    return views._replace(depth=depth, semantic=semantic, instance=instance), where


def step(params: SimParams, state: SimState, action: jax.Array) -> tuple[SimState, jax.Array]:
    """Apply one action i32 [] (sim.types order): (new state, collided bool [])."""
    agent, collided = dynamics.step_agent(params.dynamics, state.blocked, state.agent, action)
    return state._replace(agent=agent), collided
