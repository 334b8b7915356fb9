"""The decision rules of :mod:`objnav_jax.agent.decide` on device scalars, for the jitted rollout.

Each function mirrors the host rule of the same name, on a :class:`JitProgress` of jnp scalars
(so it traces under ``jit`` and ``vmap``); a reason is an int code (``NO_REASON``: none) instead
of a string. ``tests/agent/test_decide_jit.py`` holds every one to its host twin on the rule
tables and on random inputs. Distances are f32 metres, as the host's are Python floats.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from objnav_jax.agent.decide import MAX_TARGET_STUCK, MIN_SELECT_STEPS, NO_GOAL_RETRY_EVERY, Mode, Progress, Rules
from objnav_jax.sim.types import ACTION_MOVE_FORWARD, ACTION_STOP, ACTION_TURN_LEFT, ACTION_TURN_RIGHT

__all__ = [
    "MODE_CODES",
    "NO_REASON",
    "RESELECT_REASONS",
    "TARGET_REASONS",
    "JitProgress",
    "after_select",
    "after_target_plan",
    "begin_step",
    "final_action",
    "from_progress",
    "reselect_reason",
    "target_plan_reason",
    "to_progress",
]

MODE_CODES = {Mode.NONE: 0, Mode.EXPLORE: 1, Mode.TARGET: 2}
NONE, EXPLORE, TARGET = (MODE_CODES[m] for m in (Mode.NONE, Mode.EXPLORE, Mode.TARGET))
NO_REASON = 0
TARGET_REASONS = (None, "seen", "collision", "stuck", "refresh")  # code -> host reason
RESELECT_REASONS = (None, "no_goal", "unreachable", "reached", "explored", "stuck", "timeout")
_RANDOM_ACTIONS = jnp.array([ACTION_MOVE_FORWARD, ACTION_TURN_LEFT, ACTION_TURN_RIGHT], jnp.int32)


class JitProgress(NamedTuple):
    """decide.Progress as device scalars: mode i32 (MODE_CODES), the counters i32, best f32 (m),
    gave_up bool."""

    mode: jax.Array
    step: jax.Array
    since_select: jax.Array
    best: jax.Array
    no_progress: jax.Array
    no_path: jax.Array
    target_retry: jax.Array
    target_stuck: jax.Array
    gave_up: jax.Array


def from_progress(p: Progress) -> JitProgress:
    i = lambda v: jnp.int32(v)  # noqa: E731
    return JitProgress(i(MODE_CODES[p.mode]), i(p.step), i(p.since_select), jnp.float32(p.best), i(p.no_progress),
                       i(p.no_path), i(p.target_retry), i(p.target_stuck), jnp.bool_(p.gave_up))


def to_progress(p: JitProgress) -> Progress:
    modes = {v: k for k, v in MODE_CODES.items()}
    return Progress(modes[int(p.mode)], int(p.step), int(p.since_select), float(p.best), int(p.no_progress),
                    int(p.no_path), int(p.target_retry), int(p.target_stuck), bool(p.gave_up))


def _first(conditions, codes) -> jax.Array:
    """i32 []: the code of the first true condition, NO_REASON when none is."""
    out = jnp.int32(NO_REASON)
    for cond, code in reversed(list(zip(conditions, codes))):
        out = jnp.where(cond, jnp.int32(code), out)
    return out


def begin_step(p: JitProgress) -> JitProgress:
    return p._replace(since_select=p.since_select + 1)


def target_plan_reason(p: JitProgress, seen, collided, rules: Rules) -> jax.Array:
    """i32 [] index into TARGET_REASONS (decide.target_plan_reason)."""
    allowed = seen & (p.step >= p.target_retry)
    code = _first(
        [p.mode != TARGET, collided, p.no_progress >= rules.stuck_steps, p.since_select >= rules.reselect_every_steps],
        [1, 2, 3, 4],
    )
    return jnp.where(allowed, code, NO_REASON)


def after_target_plan(p: JitProgress, why, here_m, rules: Rules) -> JitProgress:
    """decide.after_target_plan; ``why`` a TARGET_REASONS code."""
    stuck = p.target_stuck + (why == TARGET_REASONS.index("stuck")).astype(jnp.int32)
    follow = jnp.isfinite(here_m) & (stuck < MAX_TARGET_STUCK)
    w = lambda a, b: jnp.where(follow, a, b)  # noqa: E731
    return p._replace(
        mode=w(TARGET, NONE).astype(jnp.int32),
        best=w(here_m, p.best).astype(jnp.float32),
        no_progress=w(0, p.no_progress).astype(jnp.int32),
        since_select=w(0, p.since_select).astype(jnp.int32),
        target_stuck=w(stuck, 0).astype(jnp.int32),
        target_retry=w(p.target_retry, p.step + rules.reselect_every_steps).astype(jnp.int32),
    )


def reselect_reason(p: JitProgress, here_m, goal_explored, rules: Rules) -> jax.Array:
    """i32 [] index into RESELECT_REASONS (decide.reselect_reason; mode TARGET is the caller's)."""
    no_goal = jnp.where(p.no_path % NO_GOAL_RETRY_EVERY == 0, 1, NO_REASON).astype(jnp.int32)
    code = _first(
        [
            ~jnp.isfinite(here_m),
            here_m <= rules.goal_reached_m,
            goal_explored & (p.since_select >= MIN_SELECT_STEPS),
            p.no_progress >= rules.stuck_steps,
            p.since_select >= rules.reselect_every_steps,
        ],
        [2, 3, 4, 5, 6],
    )
    return jnp.where(p.mode == NONE, no_goal, code)


def after_select(p: JitProgress, found, here_m) -> JitProgress:
    """decide.after_select: ``found`` bool [] (a valid frontier was chosen) with ``here_m`` left."""
    return p._replace(
        mode=jnp.where(found, EXPLORE, NONE).astype(jnp.int32),
        since_select=jnp.where(found, 0, p.since_select).astype(jnp.int32),
        best=jnp.where(found, here_m, p.best).astype(jnp.float32),
        no_progress=jnp.where(found, 0, p.no_progress).astype(jnp.int32),
    )


def final_action(p: JitProgress, action, here_m, rules: Rules, key: jax.Array | None = None):
    """decide.final_action -> (progress, action i32 []); ``key``: a PRNG key for Random Walking
    (jax.random, so its actions are not the host's numpy draws)."""
    improved = here_m < p.best - rules.progress_m
    p = p._replace(
        best=jnp.where(improved, here_m, p.best).astype(jnp.float32),
        no_progress=jnp.where(improved, 0, p.no_progress + 1).astype(jnp.int32),
        step=p.step + 1,
    )
    stop = (p.mode == TARGET) & (here_m + rules.target_pad_m <= rules.stop_distance_m)
    none = p.mode == NONE
    no_path = jnp.where(none, p.no_path + 1, 0).astype(jnp.int32) if key is None else p.no_path
    give_up = none & (no_path >= rules.reselect_every_steps) if key is None else jnp.bool_(False)
    if key is not None:
        chosen = _RANDOM_ACTIONS[jax.random.randint(key, (), 0, 3)]
    else:
        chosen = jnp.where(none, ACTION_TURN_LEFT, jnp.where(action == ACTION_STOP, ACTION_TURN_LEFT, action))
    out = jnp.where(stop | give_up, ACTION_STOP, chosen).astype(jnp.int32)
    # no_path changes only on the branches that reach it on the host: not after a target STOP
    p = p._replace(no_path=jnp.where(stop, p.no_path, no_path).astype(jnp.int32),
                   gave_up=p.gave_up | (give_up & ~stop))
    return p, out
