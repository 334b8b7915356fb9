"""The batched agent of the host loop (paper Fig. 2): observation -> semantic map -> value map ->
frontiers -> frontier choice -> geodesic field -> action, for B environment slots at once.

Per step (``BatchAgent.act``):

1. semantics for all slots: the simulator's labels, noisy labels (one jit, vmap over B) or a
   detector model (one batched ``models.detect`` call for the slots that detect this step), and
   their quality against the ground truth (``detection_quality.frame_stats``, one jit over B; K
   ints per slot come to the host);
2. value scores (``CaptionScores``, for the selectors that read the value map): every
   ``agent.caption_frames`` steps all slots are captioned from their last frames and scored
   cos_sim(T_image, T_target) on a model thread;
3. per slot, the compiled step of :mod:`objnav_jax.agent.step` (the one the jitted rollout
   loops): for a selector that chooses on the device (``nearest``, ``oracle``) and for Random
   Walking, one call (``device_step``); for a host selector (``value``, ``lm``, ``vlm``),
   ``pre_select``, then one batched ``choose`` for the slots that reselect, then ``post_select``.

Batching (docs/agent-eval.md, "Batching"): each slot's carry lives in its own device buffers and
its step is one jitted call with the carry donated, spread over ``agent.host_threads`` threads
(``BatchAgent._each``): XLA:CPU runs each small call on one core, so two threads use both.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from objnav_jax.agent import kernels
from objnav_jax.agent.caption_scores import CaptionScores
from objnav_jax.agent.detection import NoiseParams, detects_at, noisy_labels
from objnav_jax.agent.detection_quality import DetectionTally, frame_stats
from objnav_jax.agent.params import episode_salt, our_category, step_params, target_channel
from objnav_jax.agent.scoring import TextScorer
from objnav_jax.agent.selectors import Choice, FrontierInfo, MapCrop, SelectRequest, make_selector, selector_info
from objnav_jax.agent.selectors.oracle import OracleInputs
from objnav_jax.agent.step import SlotCarry, device_step, init_carry, post_select, pre_select
from objnav_jax.categories import category_id
from objnav_jax.config import Config
from objnav_jax.maps import CATEGORY_OFFSET
from objnav_jax.sim.types import ACTION_MOVE_FORWARD, ACTION_STOP, ACTION_TURN_LEFT, ACTION_TURN_RIGHT, Episode, Observation

__all__ = ["BatchAgent"]

MAP_CROP_MARGIN_CELLS = 10  # map crops for selectors: the explored area and candidates plus this
_WALK_ACTIONS = (ACTION_MOVE_FORWARD, ACTION_TURN_LEFT, ACTION_TURN_RIGHT)

_device_step = partial(jax.jit, static_argnums=(0, 1), donate_argnums=2)(device_step)
_pre_select = partial(jax.jit, static_argnums=0, donate_argnums=1)(pre_select)
_post_select = partial(jax.jit, static_argnums=0, donate_argnums=1)(post_select)
_init_carry = partial(jax.jit, static_argnums=0)(init_carry)


@dataclass
class _Episode:
    """Host record of one slot's episode: what the record and the pictures report."""

    episode: Episode
    category: str  # the goal category in our names (the models speak them)
    salt: int
    rng: np.random.Generator  # Random Walking's actions
    steps: int = 0  # actions taken
    goals: list = field(default_factory=list)  # chosen frontier goals, fine (row, col)
    vlm_calls: int = 0
    vlm_fallbacks: int = 0
    vlm_reasons: Counter = field(default_factory=Counter)
    vlm_log: list = field(default_factory=list)
    tally: DetectionTally = field(default_factory=DetectionTally)  # detection vs the ground truth


class BatchAgent:
    """B slots' agent. ``reset_slots`` starts episodes, ``act(obs, collided)`` returns int32 [B]
    actions (STOP ends the episode; slots without an episode get STOP and are ignored).

    models: the ModelClient (the value map, the lm / vlm selectors and ``detection.mode=model``;
    ``nearest``, ``random`` and ``oracle`` with gt / noisy labels run without one).
    truth_grid: where the simulator's ground-truth fields lie (sim.types.TruthGrid), for the
    ``oracle`` selector, whose fields ``reset_slots`` takes.
    """

    def __init__(self, cfg: Config, num_envs: int, models=None, truth_grid=None):
        self.cfg = cfg
        self.num_envs = int(num_envs)
        self.info = selector_info(cfg.agent.selector)
        self.params = step_params(cfg, self.info)
        self.spec = self.params.spec
        needs = self.info.needs
        if needs.models and models is None:
            raise ValueError(f"agent.selector={self.info.name} needs a ModelClient (objnav_jax.models.build_models)")
        if cfg.detection.mode == "model" and models is None:
            raise ValueError("detection.mode=model needs a ModelClient (objnav_jax.models.build_models)")
        self.models = models
        scorer, self.scores = None, None
        if models is not None:
            from objnav_jax.models.prompts import load_prompts

            prompts = load_prompts(cfg.vlm.prompts_file)
            scorer = TextScorer(models, prompts.describe_target)
            if needs.value_map:
                self.scores = CaptionScores(self.num_envs, cfg.agent.caption_frames, models, scorer, prompts.caption)
        self.selector = make_selector(cfg, models, scorer, self.spec, truth_grid)
        self.on_device = self.info.on_device or not self.info.explores  # one compiled call per slot-step
        self.walks = not self.info.explores
        self.detection = cfg.detection.mode
        self.noise = NoiseParams.from_config(cfg.detection, self.spec.focal_px)
        self.seed = np.uint32(cfg.agent.seed)
        self.carries: list[SlotCarry | None] = [None] * self.num_envs
        self.slots: list[_Episode | None] = [None] * self.num_envs
        self.inputs: list = [None] * self.num_envs  # per-slot device inputs of the selector (the oracle's truth)
        self._tick = 0  # act() calls
        self._threads = min(cfg.agent.host_threads, self.num_envs)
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
            jax.block_until_ready(list(out.values()))
            return out

        merged: dict = {}
        for part in self._pool.map(run, [slots[k::n] for k in range(n)]):
            merged.update(part)
        return merged

    # ------------------------------------------------------------------ episodes

    def reset_slots(self, slots: Sequence[int], episodes: Sequence[Episode], truths: Sequence[OracleInputs] | None = None) -> None:
        """Start ``episodes[j]`` in slot ``slots[j]`` (after the env's reset_slots); ``truths``:
        their ground truth, for a selector that needs it (OracleInputs of host arrays)."""
        if self.info.needs.ground_truth and truths is None:
            raise ValueError(f"agent.selector={self.info.name} needs each episode's ground truth")
        for j, (slot, ep) in enumerate(zip(slots, episodes)):
            salt, category = episode_salt(ep), our_category(ep.object_category)
            self.carries[slot] = _init_carry(self.params, jnp.int32(target_channel(category, self.spec.num_channels)))
            self.slots[slot] = _Episode(ep, category, salt, np.random.default_rng([self.cfg.agent.seed, salt]))
            if truths is not None:
                self.inputs[slot] = jax.tree.map(jnp.asarray, truths[j])
            if self.scores is not None:
                self.scores.start(slot, category)

    def release(self, slot: int) -> dict:
        """End the slot's episode; returns its agent log (model calls, goals, give-up)."""
        s, carry = self.slots[slot], self.carries[slot]
        self.slots[slot] = self.carries[slot] = self.inputs[slot] = None
        if self.scores is not None:
            self.scores.stop(slot)
        if s is None:
            return {}
        try:
            frontiers, gave_up = self._frontiers(carry), bool(carry.prog.gave_up)
        except RuntimeError:  # a step that raised had donated the carry: the episode failed anyway
            frontiers, gave_up = [], False
        return {
            "vlm_calls": s.vlm_calls,
            "vlm_fallbacks": s.vlm_fallbacks,
            "vlm_fallback_reasons": dict(s.vlm_reasons),
            "vlm_log": s.vlm_log,
            "goals": s.goals,
            "frontiers": frontiers,
            "gave_up": gave_up,
            "detection": s.tally.result(),
        }

    @staticmethod
    def _frontiers(carry: SlotCarry) -> list:
        """The last candidates' valid points (fine cells), as the pictures draw them."""
        return np.asarray(carry.last_points)[np.asarray(carry.last_valid)].tolist()

    def picture_inputs(self, slot: int) -> tuple[np.ndarray, np.ndarray, list, list]:
        """(grid u8 [C, N, M], value f32 [N, M], last frontier cells, chosen goal cells) of a
        running slot, host copies (for pictures)."""
        carry = self.carries[slot]
        maps = carry.agent.maps
        return np.asarray(maps.grid), np.asarray(maps.value), self._frontiers(carry), self.slots[slot].goals

    def warm_up(self) -> None:
        """Compile the step (every crop size is a branch of it) and the batch's slicing on a dummy
        slot, so that timed runs do not compile (benchmarks call this outside their timed region)."""
        sp, b = self.spec, self.num_envs
        depths = kernels.unstack(jnp.full((b, sp.height, sp.width), sp.max_depth_m, jnp.float32))
        sems = kernels.unstack(jnp.zeros((b, sp.height, sp.width), jnp.int32))
        carry = _init_carry(self.params, jnp.int32(CATEGORY_OFFSET))
        pose, walk = np.zeros(3, np.float32), (np.int32(ACTION_TURN_LEFT) if self.walks else None)
        if self.on_device:
            inputs = None
            if self.info.needs.ground_truth:
                g = self.selector.grid
                inputs = OracleInputs(jnp.zeros((g.rows, g.cols), jnp.float32), jnp.zeros(3, jnp.float32))
            out = _device_step(self.params, self.selector, carry, depths[0], sems[0], pose, np.bool_(False),
                               np.float32(0.0), inputs, walk)
        else:
            carry, needs, cands = _pre_select(self.params, carry, depths[0], sems[0], pose, np.bool_(False), np.float32(0.0))
            out = _post_select(self.params, carry, needs, cands, np.int32(-1), pose, walk)
        jax.block_until_ready(out)

    # ------------------------------------------------------------------ one step

    def _semantics(self, obs: Observation):
        """i32 [B, H, W] labels, on the device when the observation's images are."""
        if self.detection == "gt":
            return obs.semantic
        if self.detection == "noisy":
            steps = np.array([s.steps if s else 0 for s in self.slots], np.int32)
            salts = np.array([s.salt if s else 0 for s in self.slots], np.uint32)
            return noisy_labels(self.noise, self.seed, steps, obs.semantic, obs.instance, obs.depth, salts)
        return self._detected(obs)

    def _detected(self, obs: Observation) -> np.ndarray:
        """detection.mode=model: i32 [B, H, W] labels; the slots at a detection step
        (``detects_at``) go to the model server in one batched call, the others (and slots whose
        reply timed out) get no labels this step (0: the map keeps what it fused before)."""
        b, h, w = np.shape(obs.depth)
        out = np.zeros((b, h, w), np.int32)
        every = self.cfg.detection.every_steps
        due = [i for i, s in enumerate(self.slots) if s is not None and detects_at(s.steps, every)]
        if due:
            rgb = np.asarray(obs.rgb)
            depths = None  # only the box -> mask rule needs depth (it would cross Ray for nothing)
            if self.cfg.detection.backend == "owlv2":
                depth = np.asarray(obs.depth, np.float32)
                depths = [depth[i] for i in due]
            for i, labels in zip(due, self.models.detect([rgb[i] for i in due], depths)):
                if labels is not None:
                    out[i] = labels
        return out

    def _map_crop(self, slot: int, info: FrontierInfo) -> MapCrop:
        """The slot's maps around its explored box and valid candidates (plus a margin)."""
        maps, box = self.carries[slot].agent.maps, np.asarray(self.carries[slot].agent.explored_box)
        pts = info.points[info.valid]
        lo = np.floor(np.minimum(box[:2], pts.min(0) if len(pts) else box[:2])).astype(int) - MAP_CROP_MARGIN_CELLS
        hi = np.ceil(np.maximum(box[2:], pts.max(0) if len(pts) else box[2:])).astype(int) + MAP_CROP_MARGIN_CELLS + 1
        r0, c0 = max(lo[0], 0), max(lo[1], 0)
        r1, c1 = min(hi[0], self.spec.rows), min(hi[1], self.spec.cols)
        grid = np.asarray(maps.grid[:, r0:r1, c0:c1])
        return MapCrop(grid, np.asarray(maps.value[r0:r1, c0:c1]), np.array([r0, c0], np.int32))

    def _host_choices(self, needing: list[int], cands: dict) -> dict[int, int]:
        """The host selector's choice (index, -1: none) for every slot that reselects; its model
        calls and fallbacks go into the slots' logs."""
        requests = []
        for i in needing:
            c = jax.device_get(cands[i])
            info = FrontierInfo(c.points, c.valid, c.dist_m, c.value, c.near, c.sizes)
            crop = self._map_crop(i, info) if self.info.needs.map_crop else None
            s = self.slots[i]
            requests.append(SelectRequest(i, s.category, info, crop, s.episode))
        picked: list[Choice] = self.selector.choose(requests) if requests else []
        out = {}
        for req, ch in zip(requests, picked):
            s = self.slots[req.slot]
            if ch.called:
                s.vlm_calls += 1
                s.vlm_log.append({"step": s.steps, "reply": ch.reply, "fallback": ch.fallback})
            if ch.fallback is not None:
                s.vlm_fallbacks += 1
                s.vlm_reasons[ch.fallback] += 1
            out[req.slot] = -1 if ch.index is None else int(ch.index)
        return out

    def act(self, obs: Observation, collided: np.ndarray) -> np.ndarray:
        """One decision for every slot: int32 [B] actions (sim.types order)."""
        pose = np.asarray(obs.pose, np.float32)
        collided = np.asarray(collided, bool)
        sem = self._semantics(obs)
        goal = np.array([category_id(s.category) if s else 0 for s in self.slots], np.int32)
        quality = frame_stats(goal, obs.semantic, obs.instance, sem)  # dispatched; read at the end
        scores = self.scores.update(self._tick, obs.rgb, sem) if self.scores else np.zeros(self.num_envs, np.float32)
        depths, sems = kernels.unstack(obs.depth), kernels.unstack(jnp.asarray(sem, jnp.int32))  # one call each
        active = [i for i, c in enumerate(self.carries) if c is not None]
        walk = {i: np.int32(self.slots[i].rng.choice(_WALK_ACTIONS)) if self.walks else None for i in active}
        p = self.params

        if self.on_device:
            def step(i):
                out = _device_step(p, self.selector, self.carries[i], depths[i], sems[i], pose[i], collided[i],
                                   scores[i], self.inputs[i], walk[i])
                self.carries[i] = out[0]
                return out[1:]

            results = self._each(step, active)
        else:
            def pre(i):
                self.carries[i], needs, cands = _pre_select(p, self.carries[i], depths[i], sems[i], pose[i],
                                                            collided[i], scores[i])
                return needs, cands

            pres = self._each(pre, active)
            needing = [i for i in active if bool(pres[i][0])]
            choice = self._host_choices(needing, {i: pres[i][1] for i in needing})

            def post(i):
                needs, cands = pres[i]
                out = _post_select(p, self.carries[i], needs, cands, np.int32(choice.get(i, -1)), pose[i], walk[i])
                self.carries[i] = out[0]
                return out[1:]

            results = self._each(post, active)

        actions = np.full(self.num_envs, ACTION_STOP, np.int32)
        for i, (action, chosen) in results.items():
            s = self.slots[i]
            actions[i] = int(action)
            chosen = np.asarray(chosen)
            if not np.isnan(chosen[0]):
                s.goals.append(chosen.tolist())
            s.steps += 1
        quality = jax.device_get(quality)
        for i in results:
            self.slots[i].tally.add(*(a[i] for a in quality))
        self._tick += 1
        return actions
