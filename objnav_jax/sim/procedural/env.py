"""``ProceduralEnv``: the built-in simulator as a :class:`~objnav_jax.sim.types.BatchedEnv`.

B slots share one jit-compiled step (dynamics + rendering of all three images, vmapped over
slots). Each slot holds its scene's lookup tables on the device; scenes are read from
``cfg.sim.scenes_dir / episode.scene_id`` (scene_io; for a dataset that ``export-habitat``
wrote, the ``.npz`` beside the scene's ``.glb``, see :func:`procedural_scene_file`) and cached. Ground truth for metrics
(geodesic field from the goal's view points, skfmm at the agent radius) is computed at reset
and cached per (scene, category, goals).
"""

from __future__ import annotations

import time

from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from objnav_jax.config import Config
from objnav_jax.sim.procedural import ground_truth as gt
from objnav_jax.sim.procedural.field_cache import FieldCache
from objnav_jax.sim.procedural import core
from objnav_jax.sim.procedural.core import SimParams, SimState
from objnav_jax.sim.procedural.dynamics import AgentState
from objnav_jax.sim.procedural.render import Records, Views, pack_scene
from objnav_jax.sim.procedural.scene_types import CELL_M, GRID_CELLS, X_MIN, Z_MIN, Scene, SceneObject, world_to_cell
from objnav_jax.sim.procedural.scene_io import load_scene
from objnav_jax.sim import scene_paths
from objnav_jax.sim.types import (  # noqa: F401 - the yaw helpers are re-exported (tests, scripts)
    ACTION_STOP,
    Episode,
    EpisodeError,
    Observation,
    StepResult,
    TruthGrid,
    yaw_from_quaternion,
    yaw_quaternion,
)
from objnav_jax.user_cache import cache_dir

__all__ = ["TRUTH_GRID", "ProceduralEnv", "SlotTruth", "procedural_scene_file", "yaw_from_quaternion", "yaw_quaternion"]

_CACHE_SIZE = 256  # scenes and distance fields kept in memory


@dataclass(frozen=True)
class SlotTruth:
    """Ground truth of one slot's episode: its scene, the geodesic field f32 [N, M] (metres
    to the nearest view point, inf where unreachable) and the goal objects."""

    scene: Scene
    distance_field: np.ndarray
    goal_objects: tuple[SceneObject, ...]


def procedural_scene_file(scene_id: str, cfg: Config) -> Path:
    """The scene file of ``scene_id`` (sim.scene_paths.procedural_scene_file)."""
    return scene_paths.procedural_scene_file(scene_id, cfg.sim.scenes_dir, cfg.dataset.path)


@partial(jax.jit, static_argnums=0)
def _records_batch(params: SimParams, state: SimState):
    return jax.vmap(partial(core.records, params))(state), jax.vmap(core.pose)(state)


@partial(jax.jit, static_argnums=0)
def _step_records(params: SimParams, state: SimState, actions: jax.Array):
    state, collided = jax.vmap(partial(core.step, params))(state, actions)
    recs, pose = _records_batch(params, state)
    return state, collided, recs, pose


# the renderer's second stage is jitted on its own: fused with the first, XLA on a CPU
# recomputes work per pixel (render.render_view); apart, a step is 1.6x faster
@partial(jax.jit, static_argnums=0)
def _pixels_batch(params: SimParams, recs: Records) -> Views:
    return jax.vmap(partial(core.pixels, params))(recs)


@jax.jit
def _concat(parts):
    """The chunks' outputs joined along the slot axis (one call)."""
    return jax.tree.map(lambda *xs: jnp.concatenate(xs), *parts)


def _observation(views: Views, pose: jax.Array) -> Observation:
    """The images stay on the device (the agent's kernels read them there); the pose comes to
    the host (the agent's crops and the records need it)."""
    return Observation(views.rgb, views.depth, views.semantic, views.instance, np.asarray(pose))


TRUTH_GRID = TruthGrid(X_MIN, Z_MIN, CELL_M, GRID_CELLS, GRID_CELLS)  # where SlotTruth.distance_field lies


class ProceduralEnv:
    """``num_envs`` slots of the built-in simulator (implements BatchedEnv). ``truth_grid``: where
    the ground truth's fields lie in the world (the oracle selector reads them).

    The slots are split into ``sim.threads`` contiguous chunks, each stepped by one vmapped call
    on a thread of its own (XLA:CPU runs a call on one core; two chunks of 8 ran 1.6x a batch of
    16 on the 2-core CPU), then joined."""

    truth_grid = TRUTH_GRID

    def __init__(self, cfg: Config, num_envs: int):
        if num_envs < 1:
            raise ValueError(f"num_envs must be positive, got {num_envs}")
        self._cfg = cfg
        self._b = int(num_envs)
        self._params = core.sim_params(cfg)
        cells = GRID_CELLS * GRID_CELLS
        self._host_tables = np.zeros((self._b, cells), np.int32)  # pack_scene per slot
        self._host_blocked = np.zeros((self._b, cells), bool)
        self._start = np.zeros((self._b, 3), np.float32)  # world x, z, yaw at the episode start
        n = max(1, min(cfg.sim.threads, self._b))
        self._chunks = [slice(k * self._b // n, (k + 1) * self._b // n) for k in range(n)]
        self._pool = ThreadPoolExecutor(n, thread_name_prefix="objnav-sim") if n > 1 else None
        zeros = np.zeros((self._b,), np.float32)
        self._states = self._chunk_states(zeros, zeros, zeros)
        self._active = np.zeros((self._b,), bool)
        self._truth: list[SlotTruth | None] = [None] * self._b
        self._scenes: OrderedDict[str, tuple[Scene, np.ndarray, np.ndarray]] = OrderedDict()
        self._fields: OrderedDict[tuple, np.ndarray] = OrderedDict()
        self._field_cache = FieldCache(cache_dir(cfg.sim.ground_truth_cache, "ground_truth"))
        self._obs: Observation | None = None

    @property
    def num_envs(self) -> int:
        return self._b

    # ------------------------------------------------------------------ scenes and truth

    def _chunk_states(self, x: np.ndarray, z: np.ndarray, yaw: np.ndarray) -> list[SimState]:
        """Each chunk's SimState [n] from the host's scene arrays and the agents' world pose [B]."""
        return [SimState(jnp.asarray(self._host_tables[c]), jnp.asarray(self._host_blocked[c]),
                         jnp.asarray(self._start[c]), AgentState(*(jnp.asarray(a[c], jnp.float32) for a in (x, z, yaw))))
                for c in self._chunks]

    def _each_chunk(self, fn) -> list:
        """[fn(k) for each chunk k], the chunks on their threads (each waits for its results)."""
        def run(k):
            return jax.block_until_ready(fn(k))

        if self._pool is None:
            return [fn(0)]
        return list(self._pool.map(run, range(len(self._chunks))))

    def _joined(self, parts: list):
        return parts[0] if len(parts) == 1 else _concat(parts)

    def _agents(self) -> AgentState:
        """The agents' world pose [B], host arrays."""
        return AgentState(*(np.concatenate([np.asarray(getattr(s.agent, f)) for s in self._states])
                            for f in AgentState._fields))

    def _scene(self, scene_id: str):
        if scene_id not in self._scenes:
            scene = load_scene(procedural_scene_file(scene_id, self._cfg))
            self._scenes[scene_id] = (scene, pack_scene(scene), gt.obstacles(scene).reshape(-1))
            if len(self._scenes) > _CACHE_SIZE:
                self._scenes.popitem(last=False)
        self._scenes.move_to_end(scene_id)
        return self._scenes[scene_id]

    def _field(self, ep: Episode, scene: Scene) -> np.ndarray:
        key = (ep.scene_id, ep.object_category, hash(ep.goals))
        if key not in self._fields:
            pts = np.array([p for g in ep.goals for p in g.view_points], dtype=np.float64).reshape(-1, 3)
            row, col = world_to_cell(pts[:, 0], pts[:, 2])
            cells = np.stack([row, col], axis=1).astype(np.int64)
            ok = np.all((cells >= 0) & (cells < GRID_CELLS), axis=1)
            self._fields[key] = self._field_cache.field(gt.obstacles(scene), self._cfg.sim.agent_radius_m, cells[ok])
            if len(self._fields) > _CACHE_SIZE:
                self._fields.popitem(last=False)
        return self._fields[key]

    @staticmethod
    def _goal_objects(ep: Episode, scene: Scene) -> tuple[SceneObject, ...]:
        objs = []
        for g in ep.goals:
            try:
                objs.append(scene.object_by_instance(int(g.object_id)))
            except (KeyError, ValueError):
                raise EpisodeError(f"episode {ep.episode_id!r}: goal object {g.object_id!r} is not in scene "
                                   f"{ep.scene_id!r}") from None
        return tuple(objs)

    def ground_truth(self, slot: int) -> SlotTruth:
        """Scene grid, geodesic field and goal objects of the episode in ``slot``."""
        truth = self._truth[slot]
        if truth is None:
            raise ValueError(f"slot {slot} holds no episode")
        return truth

    # ------------------------------------------------------------------ BatchedEnv

    def episode_arrays(self, ep: Episode) -> tuple[np.ndarray, np.ndarray, np.ndarray, SlotTruth]:
        """What a slot needs to run ``ep``: scene tables i32 [G*G] (render.pack_scene), blocked
        bool [G*G] (ground_truth.obstacles), start f32 [3] (world x, z, yaw) and the ground
        truth; EpisodeError for a start outside the scene or a goal object not in it."""
        scene, tables, blocked = self._scene(ep.scene_id)
        sx, sz = float(ep.start_position[0]), float(ep.start_position[2])
        row, col = world_to_cell(sx, sz)
        if not (0 <= row < GRID_CELLS and 0 <= col < GRID_CELLS):
            raise EpisodeError(f"episode {ep.episode_id!r}: start position {ep.start_position} is outside "
                               f"scene {ep.scene_id!r}")
        start = np.array([sx, sz, yaw_from_quaternion(ep.start_rotation)], np.float32)
        return tables, blocked, start, SlotTruth(scene, self._field(ep, scene), self._goal_objects(ep, scene))

    def reset_slots(self, slots: Sequence[int], episodes: Sequence[Episode]) -> None:
        if len(slots) != len(episodes):
            raise ValueError("reset_slots: slots and episodes differ in length")
        x, z, yaw = (np.array(a) for a in self._agents())
        for slot, ep in zip(slots, episodes):
            tables, blocked, start, truth = self.episode_arrays(ep)
            self._host_tables[slot] = tables
            self._host_blocked[slot] = blocked
            x[slot], z[slot], yaw[slot] = start
            self._start[slot] = start
            self._active[slot] = True
            self._truth[slot] = truth
        self._states = self._chunk_states(x, z, yaw)
        self._obs = None

    def observe(self) -> Observation:
        if self._obs is None:
            def view(k):
                recs, pose = _records_batch(self._params, self._states[k])
                return _pixels_batch(self._params, recs), pose

            self._obs = _observation(*self._joined(self._each_chunk(view)))
        return self._obs

    def step(self, actions: np.ndarray) -> StepResult:
        actions = np.asarray(actions, dtype=np.int32).reshape(self._b)
        actions = np.where(self._active, actions, ACTION_STOP).astype(np.int32)
        def move(k):
            self._states[k], collided, recs, pose = _step_records(self._params, self._states[k],
                                                                  jnp.asarray(actions[self._chunks[k]]))
            return _pixels_batch(self._params, recs), pose, collided

        views, pose, collided = self._joined(self._each_chunk(move))
        self._obs = _observation(views, pose)
        if self._cfg.sim.render_sleep_ms > 0:  # a simulated GPU renderer's time (bench_scale)
            time.sleep(self._cfg.sim.render_sleep_ms / 1000.0 * int(self._active.sum()))
        return StepResult(self._obs, np.asarray(collided))

    def agent_positions(self) -> np.ndarray:
        x, z = self._agents()[:2]
        return np.stack([x, np.zeros_like(x), z], axis=1).astype(np.float32)

    def agent_rotations(self) -> np.ndarray:
        return yaw_quaternion(self._agents().yaw)

    def distances_to_goal(self) -> np.ndarray:
        x, z = self._agents()[:2]
        out = np.full((self._b,), np.inf, np.float32)
        for i, truth in enumerate(self._truth):
            if truth is not None:
                out[i] = gt.lookup_distance(truth.distance_field, x[i : i + 1], z[i : i + 1])[0]
        return out

    def distances_to_objects(self) -> np.ndarray:
        x, z = self._agents()[:2]
        out = np.full((self._b,), np.inf, np.float32)
        for i, truth in enumerate(self._truth):
            if truth is not None:
                out[i] = gt.object_distance(list(truth.goal_objects), float(x[i]), float(z[i]))
        return out

    def close(self) -> None:
        self._scenes.clear()
        self._fields.clear()
        self._obs = None
        if self._pool is not None:
            self._pool.shutdown(wait=False)
