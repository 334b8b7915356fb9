"""The batched agent (paper Fig. 2): observation -> semantic map -> value map -> frontiers ->
frontier choice -> geodesic field -> action, for B environment slots at once.

Per step (``BatchAgent.act``):

1. semantics: the simulator's labels, noisy labels (one jit, vmap over B) or a detector;
2. value scores (``CaptionScores``): every ``agent.caption_frames`` steps all slots are
   captioned from their last frames and scored cos_sim(T_image, T_target);
3. ``kernels.perceive`` per slot: map fusion, value update, collision marks, explored box,
   "target mapped", distance left along the current field, "goal explored";
4. the decision rules of :mod:`objnav_jax.agent.decide` on those small host facts: plan to the
   target, reselect a frontier, replan after a collision;
5. for the slots that need it: ``kernels.frontier_info``, the selector (one batched call for
   all slots), ``kernels.plan`` (the new goal's field, written into the slot's state);
6. ``kernels.act`` per slot, then ``decide.final_action``.

Batching (docs/agent-eval.md, "Batching"): the map kernels run as a loop of single-slot jitted
calls with each slot's state donated, spread over ``agent.host_threads`` threads
(``BatchAgent._each``), since XLA:CPU runs one small call on one core.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import jax
import jax.numpy as jnp
import numpy as np

from objnav_jax.agent import decide, kernels
from objnav_jax.agent.caption_scores import CaptionScores
from objnav_jax.agent.decide import Mode, Progress
from objnav_jax.agent.detection import Detector, NoiseParams, noisy_labels, resolve_detector
from objnav_jax.agent.map_config import map_spec, planner_params
from objnav_jax.agent.navigation import GOAL_POINT, GOAL_TARGET, NavParams
from objnav_jax.agent.params import BLACKLIST_RADIUS_M, decision_rules, episode_salt, frontier_params, target_channel
from objnav_jax.agent.scoring import TextScorer
from objnav_jax.agent.selectors import Choice, FrontierInfo, MapCrop, SelectRequest, make_selector
from objnav_jax.agent.state import AgentState, init_state
from objnav_jax.config import Config
from objnav_jax.maps import CATEGORY_OFFSET, pose_to_cell
from objnav_jax.sim.types import ACTION_STOP, Episode, Observation

__all__ = ["BatchAgent"]

MAP_CROP_MARGIN_CELLS = 10  # map crops for selectors: the explored area and candidates plus this


@dataclass
class _Episode:
    """Host record of one slot's episode: its decision state and what the record reports."""

    episode: Episode
    salt: int
    rng: np.random.Generator
    progress: Progress = field(default_factory=Progress)
    goals: list = field(default_factory=list)  # chosen frontier goals, fine (row, col)
    blacklist: list = field(default_factory=list)  # goals given up on
    last_frontiers: list = field(default_factory=list)
    vlm_calls: int = 0
    vlm_fallbacks: int = 0
    vlm_reasons: Counter = field(default_factory=Counter)
    vlm_log: list = field(default_factory=list)

    def current_goal(self) -> tuple[float, float] | None:
        return tuple(self.goals[-1]) if self.progress.mode is Mode.EXPLORE else None


class BatchAgent:
    """B slots' agent. ``reset_slots`` starts episodes, ``act(obs, collided)`` returns int32 [B]
    actions (STOP ends the episode; slots without an episode get STOP and are ignored).

    models: the ModelClient (needed by the value map and the lm / vlm selectors; ``nearest``
    and ``random`` run without one). detector: the ``detection.mode=detector`` backend.
    ground_truth: ``slot -> f32 [N, M]`` geodesic field of the slot's episode, for the
    ``oracle`` selector only.
    """

    def __init__(self, cfg: Config, num_envs: int, models=None, detector: Detector | None = None,
                 ground_truth: Callable[[int], np.ndarray] | None = None):
        self.cfg = cfg
        self.num_envs = int(num_envs)
        self.spec = map_spec(cfg)
        self.nav = NavParams.from_config(cfg)
        self.planner = planner_params(cfg)
        a = cfg.agent
        self.fparams = frontier_params(cfg, self.spec)
        with_value = a.selector in ("value", "lm", "vlm")
        self.value_mode = cfg.map.value_fusion if with_value else None
        if with_value and models is None:
            raise ValueError(f"agent.selector={a.selector} needs a ModelClient (objnav_jax.models.build_models)")
        scorer, self.scores = None, None
        if models is not None:
            from objnav_jax.models.prompts import load_prompts

            prompts = load_prompts(cfg.vlm.prompts_file)
            scorer = TextScorer(models, prompts.describe_target)
            if with_value:
                self.scores = CaptionScores(self.num_envs, a.caption_frames, models, scorer, prompts.caption)
        self.selector = make_selector(cfg, models, scorer, self.spec, ground_truth)
        self.detector = resolve_detector(cfg, detector)
        self.noise = NoiseParams.from_config(cfg.detection, self.spec.focal_px)
        self.coarse_res = self.nav.planner.resolution_m
        self.rules = decision_rules(cfg, self.spec, self.nav)
        self.states: list[AgentState | None] = [None] * self.num_envs
        self.slots: list[_Episode | None] = [None] * self.num_envs
        self.counters: Counter = Counter()  # decisions by reason, over the agent's life
        self._tick = 0  # act() calls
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
            channel, salt = target_channel(ep.object_category), episode_salt(ep)
            self.states[slot] = init_state(self.spec, self.nav, jnp.int32(channel))
            self.slots[slot] = _Episode(ep, salt, np.random.default_rng([self.cfg.agent.seed, salt]))
            if self.scores is not None:
                self.scores.start(slot, ep.object_category)

    def release(self, slot: int) -> dict:
        """End the slot's episode; returns its agent log (model calls, goals, give-up)."""
        s = self.slots[slot]
        self.slots[slot] = None
        self.states[slot] = None
        if self.scores is not None:
            self.scores.stop(slot)
        if s is None:
            return {}
        return {
            "vlm_calls": s.vlm_calls,
            "vlm_fallbacks": s.vlm_fallbacks,
            "vlm_fallback_reasons": dict(s.vlm_reasons),
            "vlm_log": s.vlm_log,
            "goals": s.goals,
            "frontiers": s.last_frontiers,
            "gave_up": s.progress.gave_up,
        }

    def picture_inputs(self, slot: int) -> tuple[np.ndarray, np.ndarray, list, list]:
        """(grid u8 [C, N, M], value f32 [N, M], last frontier cells, chosen goal cells) of a
        running slot, host copies (for pictures)."""
        st, s = self.states[slot], self.slots[slot]
        return np.asarray(st.maps.grid), np.asarray(st.maps.value), s.last_frontiers, s.goals

    def warm_up(self) -> None:
        """Compile every jitted shape (each planning crop size) on a dummy slot, so that
        timed runs do not compile (benchmarks call this outside their timed region)."""
        sp = self.spec
        st = init_state(sp, self.nav, jnp.int32(CATEGORY_OFFSET))
        # device slices, as act passes them (a numpy input is another entry of jit's cache)
        (depth,), (sem,) = kernels.unstack(jnp.full((1, sp.height, sp.width), sp.max_depth_m, jnp.float32)), \
            kernels.unstack(jnp.zeros((1, sp.height, sp.width), jnp.int32))
        pose = np.zeros(3, np.float32)
        st, _ = kernels.perceive(
            sp, self.nav, self.planner, self.value_mode, st, depth, sem, pose, np.bool_(False), np.float32(0.0),
            np.float32(self.cfg.map.value_decay),
        )
        kernels.act(sp, self.nav, st.field, st.field_origin, pose)
        for size in self.nav.sizes:
            origin = np.zeros(2, np.int32)
            kernels.frontier_info(sp, self.nav, self.fparams, size, st, origin, pose)
            st, _ = kernels.plan(sp, self.nav, size, st, origin, jnp.int32(GOAL_POINT), np.zeros(2, np.float32), pose)
        jax.block_until_ready(st)

    # ------------------------------------------------------------------ one step

    def _semantics(self, obs: Observation):
        """i32 [B, H, W] labels, on the device when the observation's images are."""
        mode = self.cfg.detection.mode
        if mode == "gt":
            return obs.semantic
        if mode == "noisy":
            steps = np.array([s.progress.step if s else 0 for s in self.slots], np.int32)
            salts = np.array([s.salt if s else 0 for s in self.slots], np.uint32)
            return noisy_labels(
                self.noise, np.uint32(self.cfg.agent.seed), steps, obs.semantic, obs.instance, obs.depth, salts
            )
        return np.asarray(self.detector(np.asarray(obs.rgb)), np.int32)

    def _crop(self, slot: int, pose: np.ndarray, goal: tuple[float, float] | None) -> tuple[int, np.ndarray]:
        """(size, coarse origin i32 [2]) of a crop holding the explored box, agent and goal."""
        box = np.asarray(self.states[slot].explored_box)
        agent = np.asarray(pose_to_cell(self.spec, pose))
        pts = [box[:2], box[2:], agent] + ([np.asarray(goal)] if goal is not None else [])
        lo = np.floor(np.min(pts, axis=0) / self.nav.scale).astype(int)
        hi = np.floor(np.max(pts, axis=0) / self.nav.scale).astype(int)
        size = self.nav.choose_size(lo, hi)
        return size, np.asarray(self.nav.crop_origin(lo, hi, size), np.int32)

    def _plan(self, slot: int, pose: np.ndarray, kind: int, goal: tuple[float, float] | None) -> float:
        """Compute the slot's field; returns the distance left at the agent in metres."""
        size, origin = self._crop(slot, pose, goal)
        g = np.asarray(goal if goal is not None else pose_to_cell(self.spec, pose), np.float32)
        self.states[slot], here = kernels.plan(
            self.spec, self.nav, size, self.states[slot], origin, jnp.int32(kind), g, pose
        )
        return float(here) * self.coarse_res

    def _frontier_arrays(self, slot: int, pose: np.ndarray) -> tuple[np.ndarray, ...]:
        """kernels.frontier_info of one slot as host arrays (thread-safe: touches only its slot)."""
        size, origin = self._crop(slot, pose, None)
        arrays = kernels.frontier_info(self.spec, self.nav, self.fparams, size, self.states[slot], origin, pose)
        return tuple(np.asarray(x) for x in arrays)

    def _frontiers(self, slot: int, arrays: tuple[np.ndarray, ...]) -> FrontierInfo:
        """The slot's candidates: reachable, not "reached" at once, not given up on."""
        pts, valid, dist, value, near = arrays
        s = self.slots[slot]
        radius = BLACKLIST_RADIUS_M / self.spec.resolution_m
        valid, cleared = decide.allowed_frontiers(pts, valid, dist, s.blacklist, self.rules, radius)
        if cleared:  # every candidate was given up on once: try again
            s.blacklist.clear()
            self.counters["blacklist_cleared"] += 1
        s.last_frontiers = pts[valid].tolist()
        return FrontierInfo(pts, valid, dist, value, near)

    def _map_crop(self, slot: int, info: FrontierInfo) -> MapCrop:
        """The slot's maps around its explored box and valid candidates (plus a margin)."""
        st = self.states[slot]
        box = np.asarray(st.explored_box)
        pts = info.points[info.valid]
        lo = np.floor(np.minimum(box[:2], pts.min(0) if len(pts) else box[:2])).astype(int) - MAP_CROP_MARGIN_CELLS
        hi = np.ceil(np.maximum(box[2:], pts.max(0) if len(pts) else box[2:])).astype(int) + MAP_CROP_MARGIN_CELLS + 1
        r0, c0 = max(lo[0], 0), max(lo[1], 0)
        r1, c1 = min(hi[0], self.spec.rows), min(hi[1], self.spec.cols)
        grid = np.asarray(st.maps.grid[:, r0:r1, c0:c1])
        return MapCrop(grid, np.asarray(st.maps.value[r0:r1, c0:c1]), np.array([r0, c0], np.int32))

    def _select(self, slots: list[int], pose: np.ndarray) -> None:
        """Choose and plan new frontier goals for ``slots``."""
        if not slots:
            return
        arrays = self._each(lambda i: self._frontier_arrays(i, pose[i]), slots)
        requests = []
        for i in slots:
            info = self._frontiers(i, arrays[i])
            crop = self._map_crop(i, info) if self.selector.needs_maps else None
            s = self.slots[i]
            requests.append(SelectRequest(i, s.episode.object_category, info, crop, s.episode))
        choices: list[Choice] = self.selector.choose(requests)
        goals = {}
        for req, ch in zip(requests, choices):
            s = self.slots[req.slot]
            if ch.called:
                s.vlm_calls += 1
                s.vlm_log.append({"step": s.progress.step, "reply": ch.reply, "fallback": ch.fallback})
            if ch.fallback is not None:
                s.vlm_fallbacks += 1
                s.vlm_reasons[ch.fallback] += 1
            if ch.index is None:
                s.progress = decide.after_select(s.progress, None)
                if not np.isfinite(req.info.dist_m).any():  # boxed in: forget the collision marks
                    self.states[req.slot] = kernels.clear_collisions(self.states[req.slot])
                    self.counters["collisions_cleared"] += 1
                continue
            goal = tuple(float(v) for v in req.info.points[ch.index])
            s.goals.append(list(goal))
            goals[req.slot] = goal
        heres = self._each(lambda i: self._plan(i, pose[i], GOAL_POINT, goals[i]), list(goals))
        for i, here in heres.items():
            s = self.slots[i]
            s.progress = decide.after_select(s.progress, here)
            if not np.isfinite(here):
                s.blacklist.append(goals[i])

    def act(self, obs: Observation, collided: np.ndarray) -> np.ndarray:
        """One decision for every slot: int32 [B] actions (sim.types order)."""
        pose = np.asarray(obs.pose, np.float32)
        collided = np.asarray(collided, bool)
        sem = self._semantics(obs)
        scores = self.scores.update(self._tick, obs.rgb, sem) if self.scores else np.zeros(self.num_envs, np.float32)
        decay = np.float32(self.cfg.map.value_decay)
        depths, sems = kernels.unstack(obs.depth), kernels.unstack(jnp.asarray(sem, jnp.int32))  # one call each

        def perceive(i):
            self.states[i], out = kernels.perceive(
                self.spec, self.nav, self.planner, self.value_mode, self.states[i], depths[i], sems[i], pose[i],
                collided[i], scores[i], decay,
            )
            return out

        facts = self._each(perceive, [i for i, st in enumerate(self.states) if st is not None])
        reselect = []
        for i in sorted(facts):  # slot order: the selector's requests are in it
            seen, goal_explored, here = facts[i]
            s = self.slots[i]
            s.progress = decide.begin_step(s.progress)
            why = decide.target_plan_reason(s.progress, bool(seen), bool(collided[i]), self.rules)
            if why:
                self.counters["plan_target_" + why] += 1
                s.progress = decide.after_target_plan(s.progress, why, self._plan(i, pose[i], GOAL_TARGET, None), self.rules)
                if s.progress.mode is Mode.TARGET:
                    continue
                self.counters["target_unreachable"] += 1
            if s.progress.mode is Mode.TARGET or self.selector is None:
                continue
            why = decide.reselect_reason(s.progress, float(here) * self.coarse_res, bool(goal_explored), self.rules)
            if why:
                self.counters["reselect_" + why] += 1
                if why in ("stuck", "unreachable"):
                    s.blacklist.append(s.current_goal())
                reselect.append(i)
            elif collided[i] and s.progress.mode is Mode.EXPLORE:
                self.counters["plan_collision"] += 1
                best = self._plan(i, pose[i], GOAL_POINT, s.current_goal())
                s.progress = replace(s.progress, best=best)
        self._select(reselect, pose)

        acted = self._each(
            lambda i: kernels.act(self.spec, self.nav, self.states[i].field, self.states[i].field_origin, pose[i]),
            list(facts),
        )
        out = np.full(self.num_envs, ACTION_STOP, np.int32)
        for i, (action, here) in acted.items():
            s = self.slots[i]
            rng = s.rng if self.selector is None else None  # Random Walking: a random action policy
            s.progress, out[i] = decide.final_action(s.progress, int(action), float(here) * self.coarse_res, self.rules, rng)
        self._tick += 1
        return out
