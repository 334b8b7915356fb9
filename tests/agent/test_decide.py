"""The decision rules of docs/agent-eval.md, one table per rule (objnav_jax/agent/decide.py)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from objnav_jax.agent import decide
from objnav_jax.agent.decide import Mode, Progress, Rules
from objnav_jax.sim.types import ACTION_MOVE_FORWARD, ACTION_STOP, ACTION_TURN_LEFT, ACTION_TURN_RIGHT

RULES = Rules(goal_reached_m=0.5, stuck_steps=12, reselect_every_steps=40, stop_distance_m=0.8,
              target_pad_m=0.25, progress_m=0.05)
INF = math.inf


def P(**kw) -> Progress:
    return replace(Progress(), **kw)


# (progress, seen, collided) -> reason
TARGET_PLAN = [
    (P(), False, False, None),  # target not mapped
    (P(mode=Mode.EXPLORE), True, False, "seen"),  # just mapped: plan to it
    (P(mode=Mode.NONE), True, True, "seen"),
    (P(mode=Mode.EXPLORE, step=5, target_retry=10), True, False, None),  # gave it up until step 10
    (P(mode=Mode.TARGET), True, True, "collision"),
    (P(mode=Mode.TARGET, no_progress=12), True, False, "stuck"),
    (P(mode=Mode.TARGET, since_select=40), True, False, "refresh"),
    (P(mode=Mode.TARGET, no_progress=11, since_select=39), True, False, None),  # on its way
]


@pytest.mark.parametrize("p, seen, collided, want", TARGET_PLAN)
def test_target_plan_reason(p, seen, collided, want):
    assert decide.target_plan_reason(p, seen, collided, RULES) == want


# (progress, why, distance left after the plan) -> (mode, target_stuck, target_retry)
AFTER_TARGET_PLAN = [
    (P(mode=Mode.EXPLORE, step=7), "seen", 3.0, (Mode.TARGET, 0, 0)),
    (P(mode=Mode.TARGET, step=7, target_stuck=1), "stuck", 3.0, (Mode.TARGET, 2, 0)),
    (P(mode=Mode.TARGET, step=7, target_stuck=2), "stuck", 3.0, (Mode.NONE, 0, 47)),  # third time stuck
    (P(mode=Mode.EXPLORE, step=7), "seen", INF, (Mode.NONE, 0, 47)),  # unreachable: explore 40 steps
]


@pytest.mark.parametrize("p, why, here, want", AFTER_TARGET_PLAN)
def test_after_target_plan(p, why, here, want):
    out = decide.after_target_plan(replace(p, no_progress=5, since_select=9), why, here, RULES)
    assert (out.mode, out.target_stuck, out.target_retry) == want
    if out.mode is Mode.TARGET:  # a fresh start along the new field
        assert (out.best, out.no_progress, out.since_select) == (here, 0, 0)


# (progress, distance left, goal explored) -> reason
RESELECT = [
    (P(mode=Mode.NONE, no_path=0), 2.0, False, "no_goal"),
    (P(mode=Mode.NONE, no_path=3), 2.0, False, None),  # looks again every 4 steps
    (P(mode=Mode.NONE, no_path=8), 2.0, False, "no_goal"),
    (P(mode=Mode.EXPLORE), INF, False, "unreachable"),
    (P(mode=Mode.EXPLORE), 0.5, False, "reached"),
    (P(mode=Mode.EXPLORE, since_select=3), 2.0, True, "explored"),
    (P(mode=Mode.EXPLORE, since_select=2), 2.0, True, None),  # kept 3 steps at least
    (P(mode=Mode.EXPLORE, no_progress=12), 2.0, False, "stuck"),
    (P(mode=Mode.EXPLORE, since_select=40), 2.0, False, "timeout"),
    (P(mode=Mode.EXPLORE, since_select=39, no_progress=11), 0.51, False, None),
]


@pytest.mark.parametrize("p, here, explored, want", RESELECT)
def test_reselect_reason(p, here, explored, want):
    assert decide.reselect_reason(p, here, explored, RULES) == want


def test_after_select():
    old = P(mode=Mode.NONE, since_select=9, best=1.0, no_progress=4)
    assert decide.after_select(old, None) == replace(old, mode=Mode.NONE)
    assert decide.after_select(old, 6.5) == replace(old, mode=Mode.EXPLORE, since_select=0, best=6.5, no_progress=0)


# (progress, field action, distance left, random walk) -> (action, mode, no_path, gave_up, no_progress)
FINAL = [
    (P(mode=Mode.TARGET, best=2.0), ACTION_MOVE_FORWARD, 0.55, False, (ACTION_STOP, Mode.TARGET, 0, False, 0)),
    (P(mode=Mode.TARGET, best=2.0), ACTION_MOVE_FORWARD, 0.56, False, (ACTION_MOVE_FORWARD, Mode.TARGET, 0, False, 0)),
    (P(mode=Mode.EXPLORE, best=2.0, no_path=3), ACTION_TURN_RIGHT, 1.96, False, (ACTION_TURN_RIGHT, Mode.EXPLORE, 0, False, 1)),
    (P(mode=Mode.EXPLORE, best=2.0), ACTION_STOP, 0.3, False, (ACTION_TURN_LEFT, Mode.EXPLORE, 0, False, 0)),  # on a frontier
    (P(mode=Mode.NONE, no_path=10), ACTION_MOVE_FORWARD, INF, False, (ACTION_TURN_LEFT, Mode.NONE, 11, False, 1)),
    (P(mode=Mode.NONE, no_path=39), ACTION_MOVE_FORWARD, INF, False, (ACTION_STOP, Mode.NONE, 40, True, 1)),  # gives up
]


@pytest.mark.parametrize("p, action, here, rw, want", FINAL)
def test_final_action(p, action, here, rw, want):
    out, act = decide.final_action(p, action, here, RULES)
    assert (act, out.mode, out.no_path, out.gave_up, out.no_progress) == want
    assert out.step == p.step + 1


def test_final_action_random_walk_draws_moves_but_still_stops_at_the_target():
    rng = np.random.default_rng(0)
    acts = {decide.final_action(P(mode=Mode.NONE), ACTION_STOP, INF, RULES, rng)[1] for _ in range(50)}
    assert acts == {ACTION_MOVE_FORWARD, ACTION_TURN_LEFT, ACTION_TURN_RIGHT}
    assert decide.final_action(P(mode=Mode.TARGET), ACTION_MOVE_FORWARD, 0.2, RULES, rng)[1] == ACTION_STOP


def test_allowed_frontiers_skip_reached_and_given_up_goals():
    points = np.array([[10.0, 10.0], [30.0, 30.0], [50.0, 50.0]], np.float32)
    valid = np.array([True, True, True])
    dist = np.array([0.4, 3.0, 5.0], np.float32)  # the first is "reached" at once
    out, cleared = decide.allowed_frontiers(points, valid, dist, [(31.0, 30.0)], RULES, radius_cells=10)
    assert out.tolist() == [False, False, True] and not cleared
    out, cleared = decide.allowed_frontiers(points, valid, dist, [(30, 30), (50, 50)], RULES, radius_cells=10)
    assert out.tolist() == [False, True, True] and cleared  # all given up on: try them again
