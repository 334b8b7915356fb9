"""The jitted rollout's rules (agent/decide_jit.py) against the host's (agent/decide.py): the
same reason and the same next Progress for every drawn state and fact.

Distances are drawn on a grid of 1/16 m and the thresholds are dyadic, so f32 (device) and
f64 (host) arithmetic agree exactly: the test checks the logic; the float difference is a
documented one (docs/agent-eval.md, "Jitted rollout")."""

from __future__ import annotations

import math

import jax
import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from objnav_jax.agent import decide
from objnav_jax.agent import decide_jit as dj
from objnav_jax.agent.decide import Mode, Progress, Rules
from objnav_jax.sim.types import ACTION_MOVE_FORWARD, ACTION_STOP, ACTION_TURN_LEFT, ACTION_TURN_RIGHT

RULES = Rules(goal_reached_m=0.5, stuck_steps=12, reselect_every_steps=40, stop_distance_m=0.75,
              target_pad_m=0.25, progress_m=0.0625)
metres = st.one_of(st.integers(0, 96).map(lambda k: k / 16), st.just(math.inf))
progress = st.builds(
    Progress,
    mode=st.sampled_from(list(Mode)),
    step=st.integers(0, 120),
    since_select=st.integers(0, 60),
    best=metres,
    no_progress=st.integers(0, 20),
    no_path=st.integers(0, 50),
    target_retry=st.integers(0, 120),
    target_stuck=st.integers(0, 3),
    gave_up=st.booleans(),
)
actions = st.sampled_from([ACTION_STOP, ACTION_MOVE_FORWARD, ACTION_TURN_LEFT, ACTION_TURN_RIGHT])

target_plan_reason = jax.jit(dj.target_plan_reason, static_argnums=3)
after_target_plan = jax.jit(dj.after_target_plan, static_argnums=3)
reselect_reason = jax.jit(dj.reselect_reason, static_argnums=3)
after_select = jax.jit(dj.after_select)
final_action = jax.jit(dj.final_action, static_argnums=3)
random_action = jax.jit(lambda p, a, h, key: dj.final_action(p, a, h, RULES, key))


def test_progress_round_trips():
    p = Progress(Mode.TARGET, 7, 3, 2.5, 1, 0, 9, 2, True)
    assert dj.to_progress(dj.from_progress(p)) == p


@settings(max_examples=150, deadline=None)
@given(progress, st.booleans(), st.booleans(), metres)
def test_target_plan_rules_match_the_host(p, seen, collided, here):
    want = decide.target_plan_reason(p, seen, collided, RULES)
    code = int(target_plan_reason(dj.from_progress(p), seen, collided, RULES))
    assert dj.TARGET_REASONS[code] == want
    if want is not None:
        got = dj.to_progress(after_target_plan(dj.from_progress(p), code, np.float32(here), RULES))
        assert got == decide.after_target_plan(p, want, here, RULES)


@settings(max_examples=150, deadline=None)
@given(progress.filter(lambda p: p.mode is not Mode.TARGET), metres, st.booleans())
@example(Progress(mode=Mode.EXPLORE), 0.5, False)  # reached, at the threshold
@example(Progress(mode=Mode.EXPLORE, since_select=3), 2.0, True)  # explored after 3 steps
@example(Progress(mode=Mode.EXPLORE, since_select=2), 2.0, True)  # not yet
def test_reselect_rules_match_the_host(p, here, explored):
    want = decide.reselect_reason(p, here, explored, RULES)
    assert dj.RESELECT_REASONS[int(reselect_reason(dj.from_progress(p), np.float32(here), explored, RULES))] == want


@settings(max_examples=60, deadline=None)
@given(progress, st.booleans(), metres)
def test_after_select_matches_the_host(p, found, here):
    want = decide.after_select(p, here if found else None)
    assert dj.to_progress(after_select(dj.from_progress(p), found, np.float32(here))) == want


@settings(max_examples=150, deadline=None)
@given(progress, actions, metres)
@example(Progress(mode=Mode.TARGET), ACTION_MOVE_FORWARD, 0.5)  # at the STOP distance
@example(Progress(mode=Mode.TARGET), ACTION_MOVE_FORWARD, 0.5625)  # just beyond it
@example(Progress(mode=Mode.NONE, no_path=39), ACTION_MOVE_FORWARD, math.inf)  # gives up
@example(Progress(mode=Mode.EXPLORE, best=1.0), ACTION_STOP, 0.9375)  # not progress: best - progress_m
@example(Progress(mode=Mode.EXPLORE, best=1.0), ACTION_TURN_RIGHT, 0.875)  # progress
def test_final_action_matches_the_host(p, action, here):
    want_p, want_a = decide.final_action(p, action, here, RULES)
    got_p, got_a = final_action(dj.from_progress(p), np.int32(action), np.float32(here), RULES)
    assert (dj.to_progress(got_p), int(got_a)) == (want_p, want_a)


@settings(max_examples=60, deadline=None)
@given(progress, metres, st.integers(0, 2**31 - 1))
def test_random_walk_matches_the_host_but_for_the_draw(p, here, seed):
    """Random Walking: the same Progress and STOP rule; the action is a move or a turn drawn
    by jax.random (the host draws with numpy)."""
    want_p, want_a = decide.final_action(p, ACTION_STOP, here, RULES, np.random.default_rng(seed))
    got_p, got_a = random_action(dj.from_progress(p), np.int32(ACTION_STOP), np.float32(here),
                                 jax.random.PRNGKey(seed))
    assert dj.to_progress(got_p) == want_p
    if want_a == ACTION_STOP:
        assert int(got_a) == ACTION_STOP
    else:
        assert int(got_a) in (ACTION_MOVE_FORWARD, ACTION_TURN_LEFT, ACTION_TURN_RIGHT)
