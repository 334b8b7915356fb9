"""One slot's agent step on the device, written once for both drivers and split at the one point
that may need the host: choosing a frontier with a model.

    carry, needs, cands = pre_select(params, carry, depth, sem, pose, collided, score)
    choice = a selector's choice: i32 [] index into cands (-1: none), on the device or the host
    carry, action, chosen = post_select(params, carry, needs, cands, choice, pose, random_action)

:func:`pre_select` updates the maps (``kernels.perceive``), applies the rules of
:mod:`objnav_jax.agent.rules` (plan to the mapped target, reselect, replan after a collision,
blacklist the given-up goal) and, when the slot reselects (``needs``), finds its candidates:
the frontiers of the explored crop with their path distance, value and nearby categories, minus
those reached at once or near a given-up goal. :func:`post_select` plans to the chosen frontier
(or notes that there was none), then takes the field's action (``kernels.act``) through
``rules.final_action``. :func:`device_step` joins the two around a selector's device choice
(``choose_on_device``). The jitted rollout (objnav_jax/eval/rollout.py) loops ``device_step``
inside XLA; the host loop (:class:`objnav_jax.agent.loop.BatchAgent`) calls the same pieces per
slot, jitted with the carry donated, and asks host selectors (models) in between.

Conditionals return only the small arrays a plan changes (field, origin, goal: :class:`_Plan`),
never the state: a branch that returns the ~10 MB map makes XLA copy the map out of it. The
crop a plan or a frontier search runs on is picked by ``lax.switch`` over NavParams' static sizes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from objnav_jax.agent import kernels
from objnav_jax.agent.kernels import Candidates
from objnav_jax.agent import rules as R
from objnav_jax.agent.navigation import GOAL_POINT, GOAL_TARGET, NavParams
from objnav_jax.agent.state import AgentState, init_state
from objnav_jax.maps import MapSpec, PlannerParams, pose_to_cell

__all__ = [
    "BLACKLIST_SLOTS",
    "Candidates",
    "allowed_candidates",
    "SlotCarry",
    "StepParams",
    "device_step",
    "init_carry",
    "post_select",
    "pre_select",
]

BLACKLIST_SLOTS = 64  # given-up goals kept per episode (a ring: the oldest is overwritten)


@dataclass(frozen=True)
class StepParams:
    """Everything static of the step (hashable: a jit static argument).

    value_mode: map.value_fusion, or None when no selector reads the value map; decay: its
    map.value_decay; explores: False for Random Walking (no frontier selection, a random action
    policy); blacklist_radius_cells: a given-up goal excludes frontiers this close (fine cells).
    """

    spec: MapSpec
    nav: NavParams
    planner: PlannerParams
    frontier: kernels.FrontierParams
    rules: R.Rules
    value_mode: str | None
    decay: float
    explores: bool
    blacklist_radius_cells: float


class SlotCarry(NamedTuple):
    """One slot's state between steps: the maps and field (AgentState), the rules' Progress, the
    current frontier goal f32 [2] (fine cells), the ring of given-up goals f32 [L, 2] and how
    many were added since it was last cleared i32 [], the last candidates (points f32 [K, 2],
    valid bool [K]: what the pictures draw)."""

    agent: AgentState
    prog: R.Progress
    frontier_goal: jax.Array
    blacklist: jax.Array
    blacklist_n: jax.Array
    last_points: jax.Array
    last_valid: jax.Array


def init_carry(params: StepParams, target_channel) -> SlotCarry:
    """A new episode's carry for the goal category's map channel i32 []."""
    k = params.frontier.max_frontiers
    return SlotCarry(
        agent=init_state(params.spec, params.nav, target_channel),
        prog=R.init_progress(),
        frontier_goal=jnp.zeros(2, jnp.float32),
        blacklist=jnp.zeros((BLACKLIST_SLOTS, 2), jnp.float32),
        blacklist_n=jnp.int32(0),
        last_points=jnp.zeros((k, 2), jnp.float32),
        last_valid=jnp.zeros(k, jnp.bool_),
    )


def empty_candidates(params: StepParams) -> Candidates:
    k, c = params.frontier.max_frontiers, params.frontier.num_categories
    return Candidates(jnp.zeros((k, 2), jnp.float32), jnp.zeros(k, jnp.bool_), jnp.full(k, jnp.inf, jnp.float32),
                      jnp.zeros(k, jnp.float32), jnp.zeros((k, c), jnp.bool_), jnp.zeros(k, jnp.int32))


# ---------------------------------------------------------------------------------- crops and plans


def _crop(nav: NavParams, pts: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(size index, coarse lo i32 [2], hi i32 [2]) of the crop holding fine points f32 [P, 2]:
    the smallest static size covering them plus an 8-cell margin (the last size is the map)."""
    lo = jnp.floor(pts.min(0) / nav.scale).astype(jnp.int32)
    hi = jnp.floor(pts.max(0) / nav.scale).astype(jnp.int32)
    need = jnp.max(hi - lo) + 1 + 8
    idx = jnp.minimum(jnp.sum(jnp.array(nav.sizes) < need), len(nav.sizes) - 1)
    return idx, lo, hi


def _origin(nav: NavParams, lo: jax.Array, hi: jax.Array, size: int) -> jax.Array:
    """i32 [2]: the top-left coarse cell of a ``size`` crop centred on [lo, hi], inside the map."""
    limit = jnp.maximum(jnp.array(nav.coarse_shape, jnp.int32) - size, 0)
    return jnp.minimum(jnp.maximum((lo + hi) // 2 - size // 2, 0), limit).astype(jnp.int32)


def _crop_points(st: AgentState, agent_cell: jax.Array, goal: jax.Array | None) -> jax.Array:
    """What a crop must hold: the explored box, the agent and the goal (fine cells f32 [P, 2])."""
    box = st.explored_box.astype(jnp.float32)
    return jnp.stack([box[:2], box[2:], agent_cell] + ([goal] if goal is not None else []))


class _Plan(NamedTuple):
    """The AgentState fields a plan changes and the distance left at the agent (coarse cells)."""

    field: jax.Array
    field_origin: jax.Array
    goal: jax.Array
    here: jax.Array

    @classmethod
    def of(cls, st: AgentState) -> _Plan:
        return cls(st.field, st.field_origin, st.goal, jnp.float32(jnp.inf))

    def into(self, st: AgentState) -> AgentState:
        return st._replace(field=self.field, field_origin=self.field_origin, goal=self.goal)


def _plan(params: StepParams, st: AgentState, pose, kind: int, goal: jax.Array | None) -> _Plan:
    """kernels.plan to the target (GOAL_TARGET) or a point (GOAL_POINT) on the crop holding the
    explored box, the agent and the goal."""
    agent = pose_to_cell(params.spec, pose)
    idx, lo, hi = _crop(params.nav, _crop_points(st, agent, goal))
    g = agent if goal is None else goal

    def branch(size):
        new, here = kernels.plan(params.spec, params.nav, size, st, _origin(params.nav, lo, hi, size),
                                 jnp.int32(kind), g, pose)
        return _Plan(new.field, new.field_origin, new.goal, here)

    return lax.switch(idx, [partial(branch, size) for size in params.nav.sizes])


def _frontier_info(params: StepParams, st: AgentState, pose) -> Candidates:
    agent = pose_to_cell(params.spec, pose)
    idx, lo, hi = _crop(params.nav, _crop_points(st, agent, None))

    def branch(size):
        return kernels.frontier_info(params.spec, params.nav, params.frontier, size, st,
                                     _origin(params.nav, lo, hi, size), pose)

    return lax.switch(idx, [partial(branch, size) for size in params.nav.sizes])


def _add(blacklist: jax.Array, n: jax.Array, goal: jax.Array, cond: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Append ``goal`` f32 [2] to the ring when ``cond`` (the oldest goal is overwritten)."""
    slot = n % blacklist.shape[0]
    return jnp.where(cond, blacklist.at[slot].set(goal), blacklist), n + cond.astype(jnp.int32)


def allowed_candidates(points, valid, dist_m, blacklist, n, goal_reached_m: float, radius_cells: float):
    """(allowed bool [K], the ring's count i32 []): the frontiers (points f32 [K, 2], valid bool
    [K], dist_m f32 [K]) farther than ``goal_reached_m`` (else reached at once) and not within
    ``radius_cells`` of the first ``n`` goals of the ring ``blacklist`` f32 [L, 2]; when every one
    of them was given up on, all of them again (the count goes to 0: the ring is emptied)."""
    valid = valid & (dist_m > goal_reached_m)
    listed = jnp.arange(blacklist.shape[0]) < jnp.minimum(n, blacklist.shape[0])
    d2 = jnp.sum((points[:, None, :] - blacklist[None, :, :]) ** 2, axis=-1)  # [K, L]
    allowed = valid & jnp.all(~listed[None, :] | (d2 > radius_cells**2), axis=1)
    cleared = valid.any() & ~allowed.any()
    return jnp.where(cleared, valid, allowed), jnp.where(cleared, 0, n)


def _candidates(params: StepParams, st: AgentState, pose, blacklist, n) -> tuple[Candidates, jax.Array]:
    """(candidates, the ring's count) of a reselecting slot (allowed_candidates)."""
    f = _frontier_info(params, st, pose)
    allowed, n = allowed_candidates(f.points, f.valid, f.dist_m, blacklist, n, params.rules.goal_reached_m,
                                    params.blacklist_radius_cells)
    return f._replace(valid=allowed), n


# ---------------------------------------------------------------------------------- the step


def pre_select(params: StepParams, carry: SlotCarry, depth, sem, pose, collided, score):
    """Observe and decide up to the frontier choice. depth f32 [H, W] (m), sem i32 [H, W], pose
    f32 [3] (episode frame), collided bool [] (the last step), score f32 [] (the value map's
    caption score; 0 without one) -> (carry, needs bool [] (the slot reselects), Candidates)."""
    res = params.nav.planner.resolution_m
    st, (seen, goal_explored, here) = kernels.perceive(
        params.spec, params.nav, params.planner, params.value_mode, carry.agent, depth, sem, pose, collided,
        jnp.float32(score), jnp.float32(params.decay),
    )
    p = R.begin_step(carry.prog)
    why = R.target_plan_reason(p, seen, collided, params.rules)

    def plan_target(q):
        plan = _plan(params, st, pose, GOAL_TARGET, None)
        return plan, R.after_target_plan(q, why, plan.here * res, params.rules)

    plan, p = lax.cond(why != R.NO_REASON, plan_target, lambda q: (_Plan.of(st), q), p)
    st = plan.into(st)
    carry = carry._replace(agent=st, prog=p)
    if not params.explores:
        return carry, jnp.bool_(False), empty_candidates(params)

    goal = carry.frontier_goal
    explore = p.mode != R.TARGET
    why = jnp.where(explore, R.reselect_reason(p, here * res, goal_explored, params.rules), R.NO_REASON)
    gave_up_goal = (why == R.RESELECT_REASONS.index("stuck")) | (why == R.RESELECT_REASONS.index("unreachable"))
    blacklist, n = _add(carry.blacklist, carry.blacklist_n, goal, gave_up_goal)
    replan = explore & (why == R.NO_REASON) & collided & (p.mode == R.EXPLORE)

    def replan_goal(q):
        plan = _plan(params, st, pose, GOAL_POINT, goal)
        return plan, q._replace(best=(plan.here * res).astype(jnp.float32))

    plan, p = lax.cond(replan, replan_goal, lambda q: (_Plan.of(st), q), p)
    st = plan.into(st)
    needs = why != R.NO_REASON
    cands, n = lax.cond(needs, lambda: _candidates(params, st, pose, blacklist, n),
                        lambda: (empty_candidates(params), n))
    return carry._replace(agent=st, prog=p, blacklist=blacklist, blacklist_n=n), needs, cands


def post_select(params: StepParams, carry: SlotCarry, needs, cands: Candidates, choice, pose, random_action=None):
    """Plan to the chosen frontier and act. needs bool [] and cands from :func:`pre_select`;
    choice i32 [] (index into cands, -1: none valid); random_action i32 [] (Random Walking only,
    else None) -> (carry, action i32 [], chosen f32 [2]: the new frontier goal, NaN when none)."""
    res = params.nav.planner.resolution_m
    st, p = carry.agent, carry.prog
    goal, blacklist, n = carry.frontier_goal, carry.blacklist, carry.blacklist_n
    if params.explores:
        found = needs & (choice >= 0)
        chosen = cands.points[jnp.maximum(choice, 0)]
        plan = lax.cond(found, lambda: _plan(params, st, pose, GOAL_POINT, chosen), lambda: _Plan.of(st))
        p = jax.tree.map(lambda a, b: jnp.where(needs, a, b), R.after_select(p, found, plan.here * res), p)
        blacklist, n = _add(blacklist, n, chosen, found & ~jnp.isfinite(plan.here))
        boxed_in = needs & ~found & ~jnp.isfinite(cands.dist_m).any()  # forget the collision marks
        st = plan.into(st)._replace(blocked=st.blocked & ~boxed_in)
        goal = jnp.where(found, chosen, goal)
        carry = carry._replace(last_points=jnp.where(needs, cands.points, carry.last_points),
                               last_valid=jnp.where(needs, cands.valid, carry.last_valid))
        chosen = jnp.where(found, chosen, jnp.nan)
    else:
        chosen = jnp.full(2, jnp.nan, jnp.float32)
    action, here = kernels.act(params.spec, params.nav, st.field, st.field_origin, pose)
    p, action = R.final_action(p, action, here * res, params.rules, random_action)
    carry = carry._replace(agent=st, prog=p, frontier_goal=goal, blacklist=blacklist, blacklist_n=n)
    return carry, action, chosen


def device_step(params: StepParams, selector: Any, carry: SlotCarry, depth, sem, pose, collided, score,
                inputs=None, random_action=None):
    """:func:`pre_select`, the selector's ``choose_on_device(cands, inputs)`` (``inputs``: what
    it needs per slot, e.g. the oracle's ground truth), :func:`post_select`; ``selector`` is
    hashable (static) or None for Random Walking."""
    carry, needs, cands = pre_select(params, carry, depth, sem, pose, collided, score)
    choice = jnp.int32(-1) if selector is None else selector.choose_on_device(cands, inputs)
    return post_select(params, carry, needs, cands, choice, pose, random_action)
