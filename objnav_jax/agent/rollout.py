"""Whole-episode jitted rollout (``agent.rollout: jit``): simulator and agent in one compiled call.

For the selectors that need no model (``random``, ``nearest``, ``oracle``) on the procedural simulator with
ground-truth semantics, :func:`rollout` runs a batch of episodes to their ends inside XLA: per
slot a ``lax.while_loop`` of render -> ``kernels.perceive`` -> the rules of
:mod:`~objnav_jax.agent.decide_jit` -> plan / frontier choice (``lax.cond``, crop size by
``lax.switch``) -> ``kernels.act`` -> the simulator's step, until STOP or ``max_steps``. The
slots run one after another (``lax.map``): vmapping would turn every conditional plan into one
computed on every step, and run every slot as long as the slowest. The host sees only what the
records need: per step the position, the action and the collision flag.

It is the host loop (:class:`~objnav_jax.agent.loop.BatchAgent`) step for step, with three
differences, each explained in docs/agent-eval.md ("Jitted rollout"): distances compared in f32
(the host: f64), the blacklist holds the last ``BLACKLIST_SLOTS`` given-up goals, and Random
Walking draws its actions with ``jax.random``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from objnav_jax.agent import decide_jit as dj
from objnav_jax.agent import kernels
from objnav_jax.agent.decide import Progress, Rules
from objnav_jax.agent.navigation import GOAL_POINT, GOAL_TARGET, NavParams
from objnav_jax.agent.state import AgentState, init_state
from objnav_jax.maps import MapSpec, PlannerParams, pose_to_cell
from objnav_jax.sim.procedural import dynamics
from objnav_jax.sim.procedural.env import episode_pose
from objnav_jax.agent.selectors.oracle import LOOKUP_RADIUS_M
from objnav_jax.sim.procedural.render import RenderSpec, column_records, shade_pixels
from objnav_jax.sim.procedural.scene_types import CELL_M, X_MIN, Z_MIN
from objnav_jax.sim.types import ACTION_STOP

__all__ = ["BLACKLIST_SLOTS", "EpisodeInputs", "RolloutResult", "RolloutSpec", "rollout"]

BLACKLIST_SLOTS = 64  # given-up goals kept per episode (the host keeps all; more is rare)


@dataclass(frozen=True)
class RolloutSpec:
    """Everything static of a rollout (hashable: a jit static argument)."""

    spec: MapSpec
    nav: NavParams
    planner: PlannerParams
    frontier: kernels.FrontierParams
    rules: Rules
    render: RenderSpec
    dynamics: dynamics.DynamicsSpec
    max_steps: int
    selector: str  # random (random actions, no frontiers), nearest or oracle
    decay: float  # map.value_decay (unused without a value map; perceive takes it)
    blacklist_radius_cells: float


class EpisodeInputs(NamedTuple):
    """One batch of episodes: scene tables i32 [B, G*G] (render.pack_scene), blocked bool
    [B, G*G] (ground_truth.obstacles), start f32 [B, 3] (world x, z, yaw), target map channel
    i32 [B], salt u32 [B] (Random Walking's stream), active bool [B] (False: padding, no steps),
    truth f32 [B, G, G] (oracle: the metric's geodesic field, metres; else [B, 1, 1], unused),
    seed u32 [] (agent.seed)."""

    tables: jax.Array
    blocked: jax.Array
    start: jax.Array
    channel: jax.Array
    salt: jax.Array
    active: jax.Array
    truth: jax.Array
    seed: jax.Array


class RolloutResult(NamedTuple):
    """Per episode: xz f32 [B, T + 1, 2] world positions (index 0: the start), action i32 [B, T],
    collided bool [B, T], steps i32 [B] (valid prefix of the above), gave_up bool [B]."""

    xz: jax.Array
    action: jax.Array
    collided: jax.Array
    steps: jax.Array
    gave_up: jax.Array


class _Carry(NamedTuple):
    sim: dynamics.AgentState
    agent: AgentState
    prog: dj.JitProgress
    frontier_goal: jax.Array  # f32 [2] the chosen frontier (fine cells)
    blacklist: jax.Array  # f32 [L, 2]
    blacklist_n: jax.Array  # i32 [] goals ever added since the last clearing
    collided: jax.Array
    t: jax.Array
    done: jax.Array
    xz: jax.Array
    action: jax.Array
    hits: jax.Array


def _crop_index(nav: NavParams, pts: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(size index, coarse lo i32 [2], hi i32 [2]) of the crop holding fine points f32 [P, 2]
    (NavParams.choose_size)."""
    lo = jnp.floor(pts.min(0) / nav.scale).astype(jnp.int32)
    hi = jnp.floor(pts.max(0) / nav.scale).astype(jnp.int32)
    need = jnp.max(hi - lo) + 1 + 8
    idx = jnp.minimum(jnp.sum(jnp.array(nav.sizes) < need), len(nav.sizes) - 1)
    return idx, lo, hi


def _origin(nav: NavParams, lo: jax.Array, hi: jax.Array, size: int) -> jax.Array:
    """NavParams.crop_origin on device: i32 [2]."""
    limit = jnp.maximum(jnp.array(nav.coarse_shape, jnp.int32) - size, 0)
    return jnp.minimum(jnp.maximum((lo + hi) // 2 - size // 2, 0), limit).astype(jnp.int32)


def _crop_points(st: AgentState, agent_cell: jax.Array, goal: jax.Array | None) -> jax.Array:
    box = st.explored_box.astype(jnp.float32)
    pts = [box[:2], box[2:], agent_cell] + ([goal] if goal is not None else [])
    return jnp.stack(pts)


class _Plan(NamedTuple):
    """A new plan of one slot: the AgentState fields it changes, and the distance left at the
    agent (coarse cells). Conditionals return these few small arrays, never the state: XLA
    would copy the whole map (~10 MB) out of every branch."""

    field: jax.Array
    field_origin: jax.Array
    goal: jax.Array
    here: jax.Array

    @classmethod
    def of(cls, st: AgentState) -> _Plan:
        return cls(st.field, st.field_origin, st.goal, jnp.float32(jnp.inf))

    def into(self, st: AgentState) -> AgentState:
        return st._replace(field=self.field, field_origin=self.field_origin, goal=self.goal)


def _plan(rs: RolloutSpec, st: AgentState, pose, kind: int, goal: jax.Array | None) -> _Plan:
    """kernels.plan on the host's crop (BatchAgent._plan)."""
    agent = pose_to_cell(rs.spec, pose)
    idx, lo, hi = _crop_index(rs.nav, _crop_points(st, agent, goal))
    g = agent if goal is None else goal

    def branch(size):
        new, here = kernels.plan(rs.spec, rs.nav, size, st, _origin(rs.nav, lo, hi, size), jnp.int32(kind), g, pose)
        return _Plan(new.field, new.field_origin, new.goal, here)

    return lax.switch(idx, [partial(branch, size) for size in rs.nav.sizes])


def _frontier_info(rs: RolloutSpec, st: AgentState, pose):
    agent = pose_to_cell(rs.spec, pose)
    idx, lo, hi = _crop_index(rs.nav, _crop_points(st, agent, None))
    def branch(size):
        return kernels.frontier_info(rs.spec, rs.nav, rs.frontier, size, st, _origin(rs.nav, lo, hi, size), pose)

    return lax.switch(idx, [partial(branch, size) for size in rs.nav.sizes])


def _add(blacklist, n, goal, cond):
    """Append ``goal`` f32 [2] when ``cond`` (a ring: the oldest goal is overwritten)."""
    slot = n % blacklist.shape[0]
    return jnp.where(cond, blacklist.at[slot].set(goal), blacklist), n + cond.astype(jnp.int32)


def _to_goal_m(rs: RolloutSpec, truth: jax.Array, start: jax.Array, points: jax.Array) -> jax.Array:
    """OracleSelector.to_goal_m on device: f32 [K] true geodesic metres from fine map points f32
    [K, 2] to the goal, the least of ``truth`` within LOOKUP_RADIUS_M (inf: none near)."""
    spec, r = rs.spec, max(1, round(LOOKUP_RADIUS_M / CELL_M))
    px = (points[:, 1] - spec.cols // 2) * spec.resolution_m
    py = (spec.rows // 2 - points[:, 0]) * spec.resolution_m
    s, c = jnp.sin(start[2]), jnp.cos(start[2])
    x, z = start[0] - px * s - py * c, start[1] - px * c + py * s
    rows, cols = jnp.floor((z - Z_MIN) / CELL_M).astype(jnp.int32), jnp.floor((x - X_MIN) / CELL_M).astype(jnp.int32)
    padded = jnp.pad(truth, 2 * r, constant_values=jnp.inf)  # row i - r of the window at padded i + r
    g = truth.shape[0]

    def window_min(i, j):
        inside = (i >= -r) & (i < g + r) & (j >= -r) & (j < g + r)
        corner = (jnp.clip(i + r, 0, g + 2 * r - 1), jnp.clip(j + r, 0, g + 2 * r - 1))
        return jnp.where(inside, lax.dynamic_slice(padded, corner, (2 * r + 1, 2 * r + 1)).min(), jnp.inf)

    return jax.vmap(window_min)(rows, cols)


def _select(rs: RolloutSpec, c: _Carry, st: AgentState, p: dj.JitProgress, pose, truth, start):
    """BatchAgent._select for one slot with the nearest or oracle selector: (plan, progress,
    goal, blacklist, its count, boxed in: the collision marks are to be cleared)."""
    pts, valid, dist, _, _ = _frontier_info(rs, st, pose)
    valid = valid & (dist > rs.rules.goal_reached_m)
    listed = jnp.arange(BLACKLIST_SLOTS) < jnp.minimum(c.blacklist_n, BLACKLIST_SLOTS)
    d2 = jnp.sum((pts[:, None, :] - c.blacklist[None, :, :]) ** 2, axis=-1)  # [K, L]
    allowed = valid & jnp.all(~listed[None, :] | (d2 > rs.blacklist_radius_cells**2), axis=1)
    cleared = valid.any() & ~allowed.any()
    allowed = jnp.where(cleared, valid, allowed)
    n = jnp.where(cleared, 0, c.blacklist_n)
    found = allowed.any()
    cost = jnp.where(allowed, dist, jnp.inf)
    if rs.selector == "oracle":
        oracle = jnp.where(allowed, dist + _to_goal_m(rs, truth, start, pts), jnp.inf)
        cost = jnp.where(jnp.isfinite(oracle).any(), oracle, cost)  # none near a reachable cell: nearest
    goal = pts[jnp.argmin(cost)]
    boxed_in = ~found & ~jnp.isfinite(dist).any()
    plan = lax.cond(found, lambda: _plan(rs, st, pose, GOAL_POINT, goal), lambda: _Plan.of(st))
    p = dj.after_select(p, found, plan.here * rs.nav.planner.resolution_m)
    blacklist, n = _add(c.blacklist, n, goal, found & ~jnp.isfinite(plan.here))
    return plan, p, jnp.where(found, goal, c.frontier_goal), blacklist, n, boxed_in


def _step(rs: RolloutSpec, inp, c: _Carry) -> _Carry:
    """One env-step of one slot: the observation of ``c.sim``, the agent's action, the move."""
    tables, blocked, start, salt, truth, seed = inp
    res = rs.nav.planner.resolution_m
    pose = episode_pose(jax.tree.map(lambda a: a[None], c.sim), start[None])[0]
    # the renderer's two stages apart (as ProceduralEnv jits them): fused, XLA recomputes per pixel
    records = lax.optimization_barrier(column_records(rs.render, tables, c.sim.x, c.sim.z, c.sim.yaw))
    views = shade_pixels(rs.render, records)
    st, (seen, goal_explored, here) = kernels.perceive(
        rs.spec, rs.nav, rs.planner, None, c.agent, views.depth, views.semantic, pose, c.collided, jnp.float32(0.0),
        jnp.float32(rs.decay),
    )
    p = dj.begin_step(c.prog)
    why = dj.target_plan_reason(p, seen, c.collided, rs.rules)

    def plan_target(q):
        plan = _plan(rs, st, pose, GOAL_TARGET, None)
        return plan, dj.after_target_plan(q, why, plan.here * res, rs.rules)

    plan, p = lax.cond(why != dj.NO_REASON, plan_target, lambda q: (_Plan.of(st), q), p)
    st = plan.into(st)
    goal, blacklist, n = c.frontier_goal, c.blacklist, c.blacklist_n
    if rs.selector != "random":
        explore = p.mode != dj.TARGET
        why = jnp.where(explore, dj.reselect_reason(p, here * res, goal_explored, rs.rules), dj.NO_REASON)
        give_up_goal = (why == dj.RESELECT_REASONS.index("stuck")) | (why == dj.RESELECT_REASONS.index("unreachable"))
        blacklist, n = _add(blacklist, n, goal, give_up_goal)
        replan = explore & (why == dj.NO_REASON) & c.collided & (p.mode == dj.EXPLORE)

        def replan_goal(q):
            plan = _plan(rs, st, pose, GOAL_POINT, goal)
            return plan, q._replace(best=(plan.here * res).astype(jnp.float32))

        plan, p = lax.cond(replan, replan_goal, lambda q: (_Plan.of(st), q), p)
        st = plan.into(st)
        c = c._replace(blacklist=blacklist, blacklist_n=n)
        plan, p, goal, blacklist, n, boxed_in = lax.cond(
            why != dj.NO_REASON,
            lambda q: _select(rs, c, st, q, pose, truth, start),
            lambda q: (_Plan.of(st), q, goal, blacklist, n, jnp.bool_(False)),
            p,
        )
        st = plan.into(st)._replace(blocked=st.blocked & ~boxed_in)
    action, here = kernels.act(rs.spec, rs.nav, st.field, st.field_origin, pose)
    walk = rs.selector == "random"
    key = jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(seed), salt), p.step) if walk else None
    p, action = dj.final_action(p, action, here * res, rs.rules, key)
    sim, hit = dynamics.step_agent(rs.dynamics, blocked, c.sim, action)
    t = c.t + 1
    return _Carry(
        sim, st, p, goal, blacklist, n, hit, t,
        (action == ACTION_STOP) | (t >= rs.max_steps),
        c.xz.at[t].set(jnp.stack([sim.x, sim.z])),
        c.action.at[c.t].set(action),
        c.hits.at[c.t].set(hit),
    )


def _episode(rs: RolloutSpec, inp):
    tables, blocked, start, channel, salt, active, truth, seed = inp
    sim = dynamics.AgentState(start[0], start[1], start[2])
    T = rs.max_steps
    init = _Carry(
        sim=sim,
        agent=init_state(rs.spec, rs.nav, channel),
        prog=dj.from_progress(Progress()),
        frontier_goal=jnp.zeros(2, jnp.float32),
        blacklist=jnp.zeros((BLACKLIST_SLOTS, 2), jnp.float32),
        blacklist_n=jnp.int32(0),
        collided=jnp.bool_(False),
        t=jnp.int32(0),
        done=~active,
        xz=jnp.zeros((T + 1, 2), jnp.float32).at[0].set(start[:2]),
        action=jnp.zeros(T, jnp.int32),
        hits=jnp.zeros(T, jnp.bool_),
    )
    step = partial(_step, rs, (tables, blocked, start, salt, truth, seed))
    out = lax.while_loop(lambda c: ~c.done, step, init)
    return out.xz, out.action, out.hits, out.t, out.prog.gave_up


@partial(jax.jit, static_argnums=0)
def rollout(rs: RolloutSpec, episodes: EpisodeInputs) -> RolloutResult:
    """Run every episode of the batch to its end (STOP or ``rs.max_steps``), one slot after
    another; see the module docstring."""
    seed = jnp.broadcast_to(episodes.seed, episodes.salt.shape)
    per_slot = (episodes.tables, episodes.blocked, episodes.start, episodes.channel, episodes.salt, episodes.active,
                episodes.truth, seed)
    return RolloutResult(*lax.map(partial(_episode, rs), per_slot))
