"""The batched agent (paper Fig. 2): observation -> semantic map -> value map -> frontiers ->
frontier choice -> geodesic field -> action, for B environment slots at once.

Per step (``BatchAgent.act``):

1. semantics: the simulator's labels, noisy labels (one jit, vmap over B) or a detector;
2. value scores: every ``agent.caption_frames`` steps all slots are captioned from their last
   frames and scored cos_sim(T_image, T_target) (one caption and one embed call for all slots);
3. ``_perceive`` per slot (jit, state donated): map fusion, value update, collision marks,
   explored box, "target mapped", distance left along the current field, "goal explored";
4. host decisions (small arrays): re-select a frontier when the goal is reached, explored,
   unreachable, ``reselect_every_steps`` old or no progress for ``stuck_steps``; plan to the
   target cells once the target category is mapped; replan the same goal after a collision;
5. for the slots that need it, one jitted call each: ``_frontier_info`` (frontiers, distances
   from the agent, values, nearby categories), the selector (batched over slots), ``_plan``
   (the geodesic field of the new goal, written into the slot's state in place);
6. ``_act`` per slot (jit): the next action along the slot's field; STOP when the mapped target
   is within ``stop_distance_m``.

Batching choice (measured on the 2-core CPU): every map op runs as a loop of single-slot jitted
calls, each slot's state donated. A vmapped fuse over 8 slots took 17.8 ms against 9.8 ms for the
loop; a vmapped geodesic field over 16 crops of 128^2 took 33x one crop, and only the few slots
that replan on a step need one. The loops are in ``BatchAgent.act`` and nowhere else; they run
on ``agent.host_threads`` threads (``BatchAgent._each``), since XLA:CPU runs one small call on
one core.
"""

from __future__ import annotations

import math
import zlib
from collections import Counter, deque
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from objnav_jax.agent.detection import Detector, NoiseParams, noisy_labels, resolve_detector
from objnav_jax.agent.navigation import (
    GOAL_AGENT,
    GOAL_POINT,
    GOAL_TARGET,
    NavParams,
    field_at,
    follow,
    plan_field,
)
from objnav_jax.agent.scoring import TextScorer
from objnav_jax.agent.selectors import Choice, FrontierInfo, SelectRequest, make_selector
from objnav_jax.agent.state import AgentState, init_state
from objnav_jax.categories import CATEGORIES, category_id
from objnav_jax.config import Config
from objnav_jax.agent.map_config import map_spec, planner_params
from objnav_jax.maps import (
    CATEGORY_OFFSET,
    CURRENT,
    EXPLORED,
    OBSTACLE,
    MapSpec,
    PlannerParams,
    frontiers,
    fuse_reporting,
    mark_collision,
    pose_to_cell,
    update_value,
)
from objnav_jax.sim.types import (
    ACTION_MOVE_FORWARD,
    ACTION_STOP,
    ACTION_TURN_LEFT,
    ACTION_TURN_RIGHT,
    Episode,
    EpisodeError,
    Observation,
)

__all__ = ["BatchAgent", "FrontierParams"]

VALUE_RADIUS_M = 0.5  # value selector: max of the value map within this of a frontier
NEAR_RADIUS_M = 2.0  # lm selector: categories mapped within this of a frontier
BLACKLIST_RADIUS_M = 0.5  # a given-up goal excludes frontiers this close
GOAL_EXPLORED_CELLS = 5  # a frontier goal is explored when this square around it is
MIN_SELECT_STEPS = 3  # an explored goal is kept at least this many steps (hysteresis)



def _target_category_id(name: str) -> int:
    """Our category id for an episode's category, accepting the datasets' spellings
    (HSSD's ``couch``, MP3D's ``tv``); EpisodeError if it has none of ours."""
    if name in CATEGORIES:
        return category_id(name)
    from objnav_jax.sim.habitat.semantics import category_for_name  # pure Python, no habitat_sim

    found = category_for_name(name)
    if not found:
        raise EpisodeError(f"episode category {name!r} maps to none of objnav-jax's categories")
    return found

class FrontierParams(NamedTuple):
    """Static sizes of :func:`_frontier_info` (hashable)."""

    max_frontiers: int
    min_size: int
    value_radius: int  # fine cells
    near_radius: int  # fine cells
    num_categories: int


# ----------------------------------------------------------------------------- jitted slot ops


@partial(jax.jit, static_argnums=(0, 1, 2, 3), donate_argnums=4)
def _perceive(spec, nav, planner, value_mode, st: AgentState, depth, sem, pose, collided, score, decay):
    """One slot: depth f32 [H, W], sem i32 [H, W], pose f32 [3], collided bool [], score f32 [],
    decay f32 [] -> (state, (target mapped bool [], goal explored bool [], distance left f32 []
    along the current field in coarse cells)); the state is donated. ``value_mode`` (static):
    map.value_fusion, or None to skip the value map."""
    maps, origin, added = fuse_reporting(spec, st.maps, depth, sem, pose)
    if value_mode is not None:
        maps = update_value(spec, maps, score, depth, pose, decay, mode=value_mode)
    # a pose far outside the map makes mark_collision drop its patch: no copy of the plane
    far = jnp.array([1e6, 1e6, 0.0], jnp.float32)
    blocked = mark_collision(st.blocked, jnp.where(collided, pose, far), params=planner)
    # What this observation added (not the fused grid, see fuse_reporting): channels only
    # gain cells, so the target is mapped once any observation added it, and the explored box
    # grows by the box of the cells this one explored.
    shape = spec.window_shape
    win = added[EXPLORED] > 0
    seen = st.target_seen | jnp.any(lax.dynamic_index_in_dim(added, st.target_channel, 0, keepdims=False) > 0)
    rows, cols = win.any(1), win.any(0)
    lo = origin + jnp.stack([jnp.argmax(rows), jnp.argmax(cols)]).astype(jnp.int32)
    hi = origin + jnp.array(shape, jnp.int32) - 1 - jnp.stack([jnp.argmax(rows[::-1]), jnp.argmax(cols[::-1])]).astype(jnp.int32)
    box = jnp.concatenate([jnp.minimum(st.explored_box[:2], lo), jnp.maximum(st.explored_box[2:], hi)])
    box = jnp.where(rows.any(), box, st.explored_box)
    k = GOAL_EXPLORED_CELLS
    g = jnp.clip(jnp.floor(st.goal).astype(jnp.int32) - k // 2, 0, jnp.array([spec.rows - k, spec.cols - k]))
    goal_explored = jnp.all(lax.dynamic_slice(maps.grid[EXPLORED], (g[0], g[1]), (k, k)) > 0)
    here = field_at(nav, st.field, st.field_origin, pose_to_cell(spec, pose))
    st = st._replace(maps=maps, blocked=blocked, explored_box=box, target_seen=seen)
    return st, (seen, goal_explored, here)


@partial(jax.jit, donate_argnums=0)
def _clear_collisions(st: AgentState) -> AgentState:
    """Forget a slot's collision marks (when they box the agent in)."""
    return st._replace(blocked=jnp.zeros_like(st.blocked))


@partial(jax.jit, static_argnums=(0, 1))
def _act(spec, nav, field, origin, pose):
    """One slot: (action i32 [] along its field, distance left f32 [] in coarse cells)."""
    cell = pose_to_cell(spec, pose)
    return follow(nav, field, origin, pose, (spec.rows, spec.cols)), field_at(nav, field, origin, cell)


@partial(jax.jit, static_argnums=(0, 1, 2), donate_argnums=3)
def _plan(spec, nav, size, st: AgentState, origin, kind, goal, pose):
    """Plan one slot to its goal on a ``size`` crop at coarse ``origin``; the field goes into
    the (donated) state. Returns (state, distance left at the agent, coarse cells)."""
    grid = st.maps.grid
    obstacle = (grid[OBSTACLE] > 0) | st.blocked
    target = lax.dynamic_index_in_dim(grid, st.target_channel, 0, keepdims=False) > 0
    agent = pose_to_cell(spec, pose)
    fld = plan_field(nav, size, obstacle, grid[CURRENT] > 0, target, origin, kind, goal, agent)
    st = st._replace(field=fld, field_origin=origin, goal=goal)
    return st, field_at(nav, fld, origin, agent)


@partial(jax.jit, static_argnums=(0, 1, 2, 3))
def _frontier_info(spec, nav, fp: FrontierParams, size, st: AgentState, origin, pose):
    """Frontiers of one slot on the fine cells of a ``size`` crop and, per frontier: fine
    point f32 [K, 2], valid bool [K], geodesic metres from the agent f32 [K], value f32 [K],
    nearby categories bool [K, num_categories]."""
    grid = st.maps.grid
    obstacle = (grid[OBSTACLE] > 0) | st.blocked
    explored = grid[EXPLORED] > 0
    fine0 = origin * nav.scale
    side = min(size * nav.scale, spec.rows, spec.cols)
    crop = lambda x: lax.dynamic_slice(x, (fine0[0], fine0[1]), (side, side))
    fr = frontiers(crop(explored & ~obstacle), crop(explored), max_frontiers=fp.max_frontiers, min_size=fp.min_size)
    points = fr.points + fine0.astype(jnp.float32)
    agent = pose_to_cell(spec, pose)
    fld = plan_field(nav, size, obstacle, grid[CURRENT] > 0, jnp.zeros_like(obstacle), origin, GOAL_AGENT, agent, agent)
    dist = jax.vmap(lambda p: field_at(nav, fld, origin, p, nav.goal_radius))(points) * nav.planner.resolution_m

    def window(p, arr, r):
        c = jnp.floor(p).astype(jnp.int32) - r
        if arr.ndim == 2:
            return lax.dynamic_slice(arr, (c[0], c[1]), (2 * r + 1, 2 * r + 1))
        return lax.dynamic_slice(arr, (CATEGORY_OFFSET, c[0], c[1]), (fp.num_categories, 2 * r + 1, 2 * r + 1))

    value = jax.vmap(lambda p: window(p, st.maps.value, fp.value_radius).max())(points)
    near = jax.vmap(lambda p: (window(p, grid, fp.near_radius) > 0).any(axis=(1, 2)))(points)
    return points, fr.valid & jnp.isfinite(dist), dist, value, near


# ----------------------------------------------------------------------------- host side


@dataclass
class _Slot:
    """Host bookkeeping of one slot's episode."""

    episode: Episode
    category: str
    salt: int
    rng: np.random.Generator
    step: int = 0
    mode: str = "explore"  # explore | target | none
    goal: tuple[float, float] | None = None
    since_select: int = 0
    best: float = math.inf
    no_progress: int = 0
    no_path: int = 0
    target_retry: int = 0
    target_stuck: int = 0
    blacklist: list = field(default_factory=list)
    frames: deque = field(default_factory=deque)
    score: float = 0.0
    gave_up: bool = False
    goals: list = field(default_factory=list)
    last_frontiers: list = field(default_factory=list)
    vlm_calls: int = 0
    vlm_fallbacks: int = 0
    vlm_reasons: Counter = field(default_factory=Counter)
    vlm_log: list = field(default_factory=list)


class BatchAgent:
    """B slots' agent. ``reset_slots`` starts episodes, ``act(obs, collided)`` returns int32 [B]
    actions (STOP ends the episode; slots without an episode get STOP and are ignored).

    models: the ModelClient (needed by the value map and the lm / vlm selectors; ``nearest``
    and ``random`` run without one). detector: the ``detection.mode=detector`` backend.
    ground_truth: ``slot -> f32 [N, M]`` geodesic field of the slot's episode, for the
    ``oracle`` selector only (objnav_jax.agent.oracle).
    """

    def __init__(self, cfg: Config, num_envs: int, models=None, detector: Detector | None = None,
                 ground_truth: Callable[[int], np.ndarray] | None = None):
        self.cfg = cfg
        self.num_envs = int(num_envs)
        self.spec = map_spec(cfg)
        self.nav = NavParams.from_config(cfg)
        self.planner = planner_params(cfg)
        a = cfg.agent
        res = self.spec.resolution_m
        self.fparams = FrontierParams(
            a.max_frontiers,
            a.min_frontier_size,
            max(1, round(VALUE_RADIUS_M / res)),
            max(1, round(NEAR_RADIUS_M / res)),
            min(len(CATEGORIES), self.spec.num_channels - CATEGORY_OFFSET),
        )
        self.with_value = a.selector in ("value", "lm", "vlm")
        self.value_mode = cfg.map.value_fusion if self.with_value else None
        if (self.with_value or a.selector == "vlm") and models is None:
            raise ValueError(f"agent.selector={a.selector} needs a ModelClient (objnav_jax.models.build_models)")
        self.models = models
        self.scorer = None
        self.prompts = None
        if models is not None:
            from objnav_jax.models.prompts import load_prompts

            self.prompts = load_prompts(cfg.vlm.prompts_file)
            self.scorer = TextScorer(models, self.prompts.describe_target)
        if a.selector == "oracle":  # a diagnostic that reads the simulator's geodesic field
            if ground_truth is None:
                raise ValueError("agent.selector=oracle needs the simulator's ground truth (sim.backend=procedural)")
            from objnav_jax.agent.oracle import OracleSelector

            self.selector = OracleSelector(self.spec, lambda i: (self.slots[i].episode, ground_truth(i)))
        else:
            self.selector = make_selector(cfg, models, self.scorer)
        self.detector = resolve_detector(cfg, detector)
        self.noise = NoiseParams.from_config(cfg.detection, self.spec.focal_px)
        self.coarse_res = self.nav.planner.resolution_m
        # the target goal zone is the target dilated by dilation + 1 fine cells: add that back
        self.target_pad_m = (self.nav.dilation_cells + 1) * res
        self.states: list[AgentState | None] = [None] * self.num_envs
        self.slots: list[_Slot | None] = [None] * self.num_envs
        self.counters: Counter = Counter()  # decisions by reason, over the agent's life
        self._tick = 0  # act() calls
        self._box = np.zeros((self.num_envs, 4), np.int64)
        self._model_thread = ThreadPoolExecutor(1, thread_name_prefix="objnav-scores")
        self._score_job = None  # (future of the due slots' scores, [(slot index, _Slot)])
        self._threads = min(a.host_threads, self.num_envs)
        self._pool = ThreadPoolExecutor(self._threads, thread_name_prefix="objnav-slots") if self._threads > 1 else None

    def _each(self, fn: Callable[[int], object], slots: Sequence[int]) -> dict:
        """{slot: fn(slot)} for independent per-slot jitted calls, spread over the host threads
        (agent.host_threads): XLA:CPU runs each small call on one core, so two threads use both.
        Each thread waits for its own results, so the computations overlap."""
        slots = list(slots)
        if self._pool is None or len(slots) < 2:
            return {i: fn(i) for i in slots}
        n = self._threads

        def run(chunk):
            out = {i: fn(i) for i in chunk}
            jax.block_until_ready([v for v in out.values() if not isinstance(v, float)])
            return out

        merged: dict = {}
        for part in self._pool.map(run, [slots[k::n] for k in range(n)]):
            merged.update(part)
        return merged

    # ------------------------------------------------------------------ episodes

    def reset_slots(self, slots: Sequence[int], episodes: Sequence[Episode]) -> None:
        """Start ``episodes[j]`` in slot ``slots[j]`` (call after the env's reset_slots)."""
        for slot, ep in zip(slots, episodes):
            cat = ep.object_category
            channel = CATEGORY_OFFSET + _target_category_id(cat) - 1
            salt = zlib.crc32(f"{ep.scene_id}::{ep.episode_id}".encode()) & 0xFFFFFFFF
            self.states[slot] = init_state(self.spec, self.nav, jnp.int32(channel))
            rng = np.random.default_rng([self.cfg.agent.seed, salt])
            self.slots[slot] = _Slot(ep, cat, salt, rng, frames=deque(maxlen=self.cfg.agent.caption_frames))

    def release(self, slot: int) -> dict:
        """End the slot's episode; returns its agent log (model calls, goals, give-up)."""
        s = self.slots[slot]
        self.slots[slot] = None
        self.states[slot] = None
        if s is None:
            return {}
        return {
            "vlm_calls": s.vlm_calls,
            "vlm_fallbacks": s.vlm_fallbacks,
            "vlm_fallback_reasons": dict(s.vlm_reasons),
            "vlm_log": s.vlm_log,
            "goals": s.goals,
            "frontiers": s.last_frontiers,
            "gave_up": s.gave_up,
        }

    def map_snapshot(self, slot: int) -> tuple[np.ndarray, np.ndarray]:
        """(grid u8 [C, N, M], value f32 [N, M]) of a slot, host copies (for pictures)."""
        st = self.states[slot]
        return np.asarray(st.maps.grid), np.asarray(st.maps.value)

    def warm_up(self) -> None:
        """Compile every jitted shape (each planning crop size) on a dummy slot, so that
        timed runs do not compile (benchmarks call this outside their timed region)."""
        sp = self.spec
        st = init_state(sp, self.nav, jnp.int32(CATEGORY_OFFSET))
        depth = np.full((sp.height, sp.width), sp.max_depth_m, np.float32)
        sem = np.zeros((sp.height, sp.width), np.int32)
        pose = np.zeros(3, np.float32)
        st, _ = _perceive(
            sp, self.nav, self.planner, self.value_mode, st, depth, sem, pose, np.bool_(False), np.float32(0.0),
            np.float32(self.cfg.map.value_decay),
        )
        _act(sp, self.nav, st.field, st.field_origin, pose)
        for size in self.nav.sizes:
            origin = np.zeros(2, np.int32)
            _frontier_info(sp, self.nav, self.fparams, size, st, origin, pose)
            st, _ = _plan(sp, self.nav, size, st, origin, jnp.int32(GOAL_POINT), np.zeros(2, np.float32), pose)
        jax.block_until_ready(st)

    # ------------------------------------------------------------------ one step

    def _semantics(self, obs: Observation) -> jnp.ndarray:
        mode = self.cfg.detection.mode
        if mode == "gt":
            return np.asarray(obs.semantic, np.int32)
        if mode == "noisy":
            steps = np.array([s.step if s else 0 for s in self.slots], np.int32)
            salts = np.array([s.salt if s else 0 for s in self.slots], np.uint32)
            return np.asarray(
                noisy_labels(
                    self.noise, np.uint32(self.cfg.agent.seed), steps, obs.semantic, obs.instance, obs.depth, salts
                )
            )
        return np.asarray(self.detector(obs.rgb), np.int32)

    def _update_scores(self, obs: Observation, sem) -> np.ndarray:
        """f32 [B] value scores: every caption_frames agent steps all slots are captioned
        together (one caption and one embed call) on the agent's model thread, while the step
        goes on; the scores apply from the next step (a new episode scores 0 until then)."""
        if self._score_job is not None:  # the captions of the last due step
            job, owners = self._score_job
            self._score_job = None
            for (i, slot), v in zip(owners, job.result()):
                if self.slots[i] is slot:  # not an episode that ended meanwhile
                    slot.score = float(v)
        due = []
        for i, s in enumerate(self.slots):
            if s is None:
                continue
            s.frames.append((obs.rgb[i], sem[i]))
            if self._tick % self.cfg.agent.caption_frames == 0:  # all slots at once: one call
                due.append(i)
        if due:
            from objnav_jax.models.base import FrameSet

            sets = [
                FrameSet(
                    np.stack([f[0] for f in self.slots[i].frames]), np.stack([f[1] for f in self.slots[i].frames])
                )
                for i in due
            ]
            cats = [self.slots[i].category for i in due]

            def score():
                return self.scorer.similarity(self.models.caption(sets, self.prompts.caption), cats)

            self._score_job = (self._model_thread.submit(score), [(i, self.slots[i]) for i in due])
        return np.array([s.score if s else 0.0 for s in self.slots], np.float32)

    def _cell(self, pose: np.ndarray) -> np.ndarray:
        """f32 [2] fine (row, col) of an episode-frame pose (host numpy; geometry.pose_to_cell)."""
        res = self.spec.resolution_m
        return np.array([self.spec.rows // 2 - pose[1] / res, self.spec.cols // 2 + pose[0] / res], np.float32)

    def _crop(self, slot: int, pose: np.ndarray, goal: tuple[float, float] | None) -> tuple[int, np.ndarray]:
        """(size, coarse origin i32 [2]) of a crop holding the explored box, agent and goal."""
        box = self._box[slot]
        agent = self._cell(pose)
        pts = [box[:2], box[2:], agent] + ([np.asarray(goal)] if goal is not None else [])
        lo = np.floor(np.min(pts, axis=0) / self.nav.scale).astype(int)
        hi = np.floor(np.max(pts, axis=0) / self.nav.scale).astype(int)
        size = self.nav.choose_size(lo, hi)
        return size, np.asarray(self.nav.crop_origin(lo, hi, size), np.int32)

    def _plan_slot(self, slot: int, pose: np.ndarray, kind: int, goal: tuple[float, float] | None) -> float:
        """Compute the slot's field; returns the distance left at the agent in metres."""
        size, origin = self._crop(slot, pose, goal)
        g = np.asarray(goal if goal is not None else self._cell(pose), np.float32)
        self.states[slot], here = _plan(
            self.spec, self.nav, size, self.states[slot], origin, jnp.int32(kind), g, pose
        )
        return float(here) * self.coarse_res

    def _frontier_arrays(self, slot: int, pose: np.ndarray) -> tuple[np.ndarray, ...]:
        """_frontier_info of one slot as host arrays (thread-safe: touches only its slot)."""
        size, origin = self._crop(slot, pose, None)
        return tuple(
            np.asarray(x)
            for x in _frontier_info(self.spec, self.nav, self.fparams, size, self.states[slot], origin, pose)
        )

    def _frontiers(self, slot: int, arrays: tuple[np.ndarray, ...]) -> FrontierInfo:
        """The slot's candidates: reachable, not "reached" at once, not given up on."""
        pts, valid, dist, value, near = arrays
        s = self.slots[slot]
        r2 = (BLACKLIST_RADIUS_M / self.spec.resolution_m) ** 2
        valid = valid & (dist > self.cfg.agent.goal_reached_m)  # else "reached" at once
        allowed = valid
        for b in s.blacklist:
            allowed = allowed & (np.sum((pts - np.asarray(b)) ** 2, axis=1) > r2)
        if valid.any() and not allowed.any():  # every candidate was given up on once: try again
            s.blacklist.clear()
            self.counters["blacklist_cleared"] += 1
        else:
            valid = allowed
        s.last_frontiers = pts[valid].tolist()
        return FrontierInfo(pts, valid, dist, value, near)

    def _select(self, slots: list[int], pose: np.ndarray) -> list[int]:
        """Choose and plan new frontier goals; returns the slots left without any."""
        if not slots:
            return []
        arrays = self._each(lambda i: self._frontier_arrays(i, pose[i]), slots)
        requests = []
        for i in slots:
            info = self._frontiers(i, arrays[i])
            images = None
            if self.selector.needs_images:
                images = self.selector.prompt_images(self, i, info)
            requests.append(SelectRequest(i, self.slots[i].category, info, images))
        choices: list[Choice] = self.selector.choose(requests)
        left, goals = [], {}
        for req, ch in zip(requests, choices):
            s = self.slots[req.slot]
            if ch.called:
                s.vlm_calls += 1
                s.vlm_log.append({"step": s.step, "reply": ch.reply, "fallback": ch.fallback})
            if ch.fallback is not None:
                s.vlm_fallbacks += 1
                s.vlm_reasons[ch.fallback] += 1
            if ch.index is None:
                s.mode, s.goal = "none", None
                left.append(req.slot)
                if not np.isfinite(req.info.dist_m).any():  # boxed in: forget the collision marks
                    self.states[req.slot] = _clear_collisions(self.states[req.slot])
                    self.counters["collisions_cleared"] += 1
                continue
            goal = tuple(float(v) for v in req.info.points[ch.index])
            s.mode, s.goal, s.since_select = "explore", goal, 0
            s.goals.append(list(goal))
            goals[req.slot] = goal
        heres = self._each(lambda i: self._plan_slot(i, pose[i], GOAL_POINT, goals[i]), list(goals))
        for i, here in heres.items():
            s = self.slots[i]
            s.best, s.no_progress = here, 0
            if not math.isfinite(here):
                s.blacklist.append(goals[i])
        return left

    def _target_replan_reason(self, s: _Slot, collided: bool) -> str | None:
        """Why a slot whose target is mapped plans (again) to it, or None."""
        cfg = self.cfg.agent
        if s.mode != "target":
            return "seen"
        if collided:
            return "collision"
        if s.no_progress >= cfg.stuck_steps:
            s.target_stuck += 1
            return "stuck"
        if s.since_select >= cfg.reselect_every_steps:
            return "refresh"
        return None

    def _plan_target(self, slot: int, s: _Slot, pose: np.ndarray) -> bool:
        """Plan to the mapped target cells; False (and explore for reselect_every_steps) when
        they cannot be reached or the agent got stuck on the way three times."""
        here = self._plan_slot(slot, pose, GOAL_TARGET, None)
        if math.isfinite(here) and s.target_stuck < 3:
            s.mode, s.best, s.no_progress, s.since_select = "target", here, 0, 0
            return True
        self.counters["target_unreachable"] += 1
        s.mode, s.goal, s.target_stuck = "none", None, 0
        s.target_retry = s.step + self.cfg.agent.reselect_every_steps
        return False

    def _reselect_reason(self, s: _Slot, here: float, goal_explored: bool) -> str | None:
        """Why an exploring slot picks a new frontier now, or None."""
        cfg = self.cfg.agent
        if s.mode == "none" or s.goal is None:
            return "no_goal" if s.no_path % 4 == 0 else None
        if not math.isfinite(here):
            return "unreachable"
        if here <= cfg.goal_reached_m:
            return "reached"
        if goal_explored and s.since_select >= MIN_SELECT_STEPS:
            return "explored"
        if s.no_progress >= cfg.stuck_steps:
            return "stuck"
        if s.since_select >= cfg.reselect_every_steps:
            return "timeout"
        return None

    def act(self, obs: Observation, collided: np.ndarray) -> np.ndarray:
        """One decision for every slot: int32 [B] actions (sim.types order)."""
        pose = np.asarray(obs.pose, np.float32)
        collided = np.asarray(collided, bool)
        sem = self._semantics(obs)
        scores = (
            self._update_scores(obs, sem) if self.with_value else np.zeros(self.num_envs, np.float32)
        )
        seen = np.zeros(self.num_envs, bool)
        goal_explored = np.zeros(self.num_envs, bool)
        here_now = np.full(self.num_envs, np.inf, np.float32)
        decay = np.float32(self.cfg.map.value_decay)

        def perceive(i):
            self.states[i], out = _perceive(
                self.spec, self.nav, self.planner, self.value_mode, self.states[i], obs.depth[i], sem[i], pose[i],
                collided[i], scores[i], decay,
            )
            return out

        # the batching choice: a loop of slot calls (on the host threads)
        flags = self._each(perceive, [i for i, st in enumerate(self.states) if st is not None])
        for i, (f_seen, f_explored, f_here) in flags.items():
            seen[i], goal_explored[i], here_now[i] = bool(f_seen), bool(f_explored), float(f_here) * self.coarse_res
            self._box[i] = np.asarray(self.states[i].explored_box)

        reselect = []
        for i, s in enumerate(self.slots):
            if s is None:
                continue
            s.since_select += 1
            if seen[i] and s.step >= s.target_retry:
                why = self._target_replan_reason(s, collided[i])
                if why:
                    self.counters["plan_target_" + why] += 1
                    if self._plan_target(i, s, pose[i]):
                        continue
            if s.mode == "target" or self.selector is None:
                continue
            why = self._reselect_reason(s, here_now[i], goal_explored[i])
            if why:
                self.counters["reselect_" + why] += 1
                if why in ("stuck", "unreachable"):
                    s.blacklist.append(s.goal)
                reselect.append(i)
            elif collided[i] and s.mode == "explore":
                self.counters["plan_collision"] += 1
                s.best = self._plan_slot(i, pose[i], GOAL_POINT, s.goal)
        self._select(reselect, pose)

        acted = self._each(
            lambda i: _act(self.spec, self.nav, self.states[i].field, self.states[i].field_origin, pose[i]),
            [i for i, st in enumerate(self.states) if st is not None],
        )
        actions = np.zeros(self.num_envs, np.int32)
        here = np.full(self.num_envs, np.inf, np.float32)
        for i, (a_i, h_i) in acted.items():
            actions[i], here[i] = int(a_i), float(h_i) * self.coarse_res
        out = np.full(self.num_envs, ACTION_STOP, np.int32)
        for i, s in enumerate(self.slots):
            if s is not None:
                out[i] = self._final_action(s, int(actions[i]), float(here[i]))
                s.step += 1
        self._tick += 1
        return out

    def _final_action(self, s: _Slot, action: int, here: float) -> int:
        """The slot's action: STOP near the mapped target, random for Random Walking, a turn
        when nothing is reachable (STOP, giving up, after reselect_every_steps of that)."""
        cfg = self.cfg.agent
        if here < s.best - 0.5 * self.coarse_res:
            s.best, s.no_progress = here, 0
        else:
            s.no_progress += 1
        if s.mode == "target" and here + self.target_pad_m <= cfg.stop_distance_m:
            return ACTION_STOP
        if self.selector is None:  # Random Walking: a random action policy
            return int(s.rng.choice((ACTION_MOVE_FORWARD, ACTION_TURN_LEFT, ACTION_TURN_RIGHT)))
        if s.mode == "none":
            s.no_path += 1
            if s.no_path >= cfg.reselect_every_steps:
                s.gave_up = True
                return ACTION_STOP
            return ACTION_TURN_LEFT
        s.no_path = 0
        return ACTION_TURN_LEFT if action == ACTION_STOP else action  # STOP on a frontier: reselect
