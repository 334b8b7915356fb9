"""Whole-episode jitted rollout (``agent.rollout: jit``): simulator and agent in one compiled call.

For the selectors that need no model and choose on the device (``nearest``, ``oracle``, and
Random Walking) on the procedural simulator with ground-truth semantics, :func:`rollout` runs a
batch of episodes to their ends inside XLA: per slot a ``lax.while_loop`` of the simulator's
view (sim/procedural/core.py) -> the agent's step (agent/step.py's ``device_step``, the same one
the host loop calls) -> the simulator's step, until STOP or ``max_steps``. The slots run one
after another (``lax.map``): vmapping would turn every conditional plan into one computed on
every step, and run every slot as long as the slowest. The host sees only what the records
need: per step the position, the action and the collision flag, and per episode the detection
tally against the ground truth (agent/detection_quality.py, the host loop's rule).

It sits above the agent and the simulator: the one module that joins the two (the host loop
joins them in eval/runner.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from objnav_jax.agent.detection_quality import QualityCounts, quality_start, quality_update
from objnav_jax.agent.selectors.oracle import OracleInputs
from objnav_jax.agent.step import SlotCarry, StepParams, device_step, init_carry
from objnav_jax.sim.procedural import core
from objnav_jax.sim.types import ACTION_MOVE_FORWARD, ACTION_STOP, ACTION_TURN_LEFT, ACTION_TURN_RIGHT

__all__ = ["EpisodeInputs", "RolloutResult", "RolloutSpec", "rollout"]

_WALK_ACTIONS = jnp.array([ACTION_MOVE_FORWARD, ACTION_TURN_LEFT, ACTION_TURN_RIGHT], jnp.int32)


@dataclass(frozen=True)
class RolloutSpec:
    """Everything static of a rollout (hashable: a jit static argument): the agent's step, the
    simulator, the device selector (None: Random Walking), the episode length."""

    step: StepParams
    sim: core.SimParams
    selector: Any
    max_steps: int


class EpisodeInputs(NamedTuple):
    """One batch of episodes: scene tables i32 [B, G*G] (render.pack_scene), blocked bool
    [B, G*G] (ground_truth.obstacles), start f32 [B, 3] (world x, z, yaw), target map channel
    i32 [B], goal i32 [B] (its category id, objnav_jax.categories: the detection tally's), salt
    u32 [B] (Random Walking's stream), active bool [B] (False: padding, no steps), truth f32
    [B, G, G] (the oracle: the metric's geodesic field, metres; else [B, 1, 1], unused), seed
    u32 [] (agent.seed)."""

    tables: jax.Array
    blocked: jax.Array
    start: jax.Array
    channel: jax.Array
    goal: jax.Array
    salt: jax.Array
    active: jax.Array
    truth: jax.Array
    seed: jax.Array


class RolloutResult(NamedTuple):
    """Per episode: xz f32 [B, T + 1, 2] world positions (index 0: the start), action i32 [B, T],
    collided bool [B, T], steps i32 [B] (valid prefix of the above), gave_up bool [B], quality:
    the detection tally (QualityCounts, each field with a leading [B])."""

    xz: jax.Array
    action: jax.Array
    collided: jax.Array
    steps: jax.Array
    gave_up: jax.Array
    quality: QualityCounts


class _Carry(NamedTuple):
    sim: core.SimState
    agent: SlotCarry
    collided: jax.Array
    t: jax.Array
    done: jax.Array
    xz: jax.Array
    action: jax.Array
    hits: jax.Array
    quality: QualityCounts


def _step(rs: RolloutSpec, inp, c: _Carry) -> _Carry:
    """One env-step of one slot: the view of ``c.sim``, the agent's action, the move."""
    start, goal, salt, truth, seed = inp
    views, pose = core.observe(rs.sim, c.sim)
    quality = quality_update(c.quality, goal, views.semantic, views.instance, views.semantic)  # labels: gt
    inputs = OracleInputs(truth, start) if rs.selector is not None and rs.selector.needs.ground_truth else None
    walk = None
    if not rs.step.explores:  # Random Walking: jax.random, keyed by (agent.seed, episode salt, step)
        key = jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(seed), salt), c.agent.prog.step)
        walk = _WALK_ACTIONS[jax.random.randint(key, (), 0, 3)]
    agent, action, _ = device_step(rs.step, rs.selector, c.agent, views.depth, views.semantic, pose, c.collided,
                                   jnp.float32(0.0), inputs, walk)
    sim, hit = core.step(rs.sim, c.sim, action)
    t = c.t + 1
    return _Carry(
        sim, agent, hit, t,
        (action == ACTION_STOP) | (t >= rs.max_steps),
        c.xz.at[t].set(jnp.stack([sim.agent.x, sim.agent.z])),
        c.action.at[c.t].set(action),
        c.hits.at[c.t].set(hit),
        quality,
    )


def _episode(rs: RolloutSpec, inp):
    tables, blocked, start, channel, goal, salt, active, truth, seed = inp
    T = rs.max_steps
    init = _Carry(
        sim=core.start_state(tables, blocked, start),
        agent=init_carry(rs.step, channel),
        collided=jnp.bool_(False),
        t=jnp.int32(0),
        done=~active,
        xz=jnp.zeros((T + 1, 2), jnp.float32).at[0].set(start[:2]),
        action=jnp.zeros(T, jnp.int32),
        hits=jnp.zeros(T, jnp.bool_),
        quality=quality_start(),
    )
    out = lax.while_loop(lambda c: ~c.done, partial(_step, rs, (start, goal, salt, truth, seed)), init)
    return out.xz, out.action, out.hits, out.t, out.agent.prog.gave_up, out.quality


@partial(jax.jit, static_argnums=0)
def rollout(rs: RolloutSpec, episodes: EpisodeInputs) -> RolloutResult:
    """Run every episode of the batch to its end (STOP or ``rs.max_steps``), one slot after
    another; see the module docstring."""
    seed = jnp.broadcast_to(episodes.seed, episodes.salt.shape)
    per_slot = (episodes.tables, episodes.blocked, episodes.start, episodes.channel, episodes.goal, episodes.salt,
                episodes.active, episodes.truth, seed)
    return RolloutResult(*lax.map(partial(_episode, rs), per_slot))
