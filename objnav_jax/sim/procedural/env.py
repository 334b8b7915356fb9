"""``ProceduralEnv``: the built-in simulator as a :class:`~objnav_jax.sim.types.BatchedEnv`.

B slots share one jit-compiled step (dynamics + rendering of all three images, vmapped over
slots). Each slot holds its scene's lookup tables on the device; scenes are read from
``cfg.sim.scenes_dir / episode.scene_id`` (scene_io; for a dataset that ``export-habitat``
wrote, the ``.npz`` beside the scene's ``.glb``, see :func:`procedural_scene_file`) and cached. Ground truth for metrics
(geodesic field from the goal's view points, skfmm at the agent radius) is computed at reset
and cached per (scene, category, goals).
"""

from __future__ import annotations

import math
from collections import OrderedDict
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
from objnav_jax.sim.procedural.dynamics import AgentState, DynamicsSpec, step_agent, wrap_angle
from objnav_jax.sim.procedural.render import Records, RenderSpec, Views, column_records, pack_scene, shade_pixels
from objnav_jax.sim.procedural.scene_types import GRID_CELLS, Scene, SceneObject, world_to_cell
from objnav_jax.sim.procedural.scene_io import load_scene
from objnav_jax.sim.scene_paths import locate_scene
from objnav_jax.sim.types import ACTION_STOP, Episode, EpisodeError, Observation, StepResult
from objnav_jax.user_cache import cache_dir

__all__ = ["ProceduralEnv", "SlotTruth", "episode_pose", "procedural_scene_file", "render_spec", "dynamics_spec", "yaw_from_quaternion", "yaw_quaternion"]

_CACHE_SIZE = 256  # scenes and distance fields kept in memory


@dataclass(frozen=True)
class SlotTruth:
    """Ground truth of one slot's episode: its scene, the geodesic field f32 [N, M] (metres
    to the nearest view point, inf where unreachable) and the goal objects."""

    scene: Scene
    distance_field: np.ndarray
    goal_objects: tuple[SceneObject, ...]


def procedural_scene_file(scene_id: str, cfg: Config) -> Path:
    """The scene file of ``scene_id``: under ``sim.scenes_dir`` or the dataset root
    (sim.scene_paths); a scene id naming another file (an exported ``.glb``) means the
    ``.npz`` of the same name beside it."""
    path = Path(locate_scene(scene_id, cfg.sim.scenes_dir, cfg.dataset.path))
    return path if path.suffix == ".npz" else path.with_suffix(".npz")


def render_spec(cfg: Config) -> RenderSpec:
    s = cfg.sim
    return RenderSpec(s.width, s.height, s.hfov_deg, s.camera_height_m, s.min_depth_m, s.max_depth_m,
                      GRID_CELLS, GRID_CELLS)


def dynamics_spec(cfg: Config) -> DynamicsSpec:
    s = cfg.sim
    return DynamicsSpec(s.forward_step_m, math.radians(s.turn_angle_deg), s.agent_radius_m, GRID_CELLS, GRID_CELLS)


def yaw_quaternion(yaw: np.ndarray) -> np.ndarray:
    """float32 [..., 4] quaternions [x, y, z, w] of a rotation by ``yaw`` (rad) about +y."""
    yaw = np.asarray(yaw, dtype=np.float64)
    z = np.zeros_like(yaw)
    return np.stack([z, np.sin(yaw / 2), z, np.cos(yaw / 2)], axis=-1).astype(np.float32)


def yaw_from_quaternion(q: Sequence[float]) -> float:
    """Heading (rad, CCW about +y, 0 looking along -z) of a quaternion [x, y, z, w]: the
    direction the rotated -z axis points to, projected on the floor."""
    x, y, z, w = (float(v) for v in q)
    # rotated (0, 0, -1): -(third column of the rotation matrix)
    fx = -(2 * (x * z + w * y))
    fz = -(1 - 2 * (x * x + y * y))
    return math.atan2(-fx, -fz)


def episode_pose(state: AgentState, start: jax.Array) -> jax.Array:
    """f32 [B, 3] (x forward, y left, theta CCW) relative to start f32 [B, 3] (x, z, yaw)."""
    dx, dz, ys = state.x - start[:, 0], state.z - start[:, 1], start[:, 2]
    px = -dx * jnp.sin(ys) - dz * jnp.cos(ys)
    py = -dx * jnp.cos(ys) + dz * jnp.sin(ys)
    return jnp.stack([px, py, wrap_angle(state.yaw - ys)], axis=1).astype(jnp.float32)


@partial(jax.jit, static_argnums=(0,))
def _records_batch(rspec: RenderSpec, tables: jax.Array, state: AgentState, start: jax.Array):
    records = jax.vmap(partial(column_records, rspec))(tables, state.x, state.z, state.yaw)
    return records, episode_pose(state, start)


@partial(jax.jit, static_argnums=(0, 1))
def _step_records(rspec: RenderSpec, dspec: DynamicsSpec, tables: jax.Array, blocked: jax.Array,
                  state: AgentState, actions: jax.Array, start: jax.Array):
    state, collided = jax.vmap(partial(step_agent, dspec))(blocked, state, actions)
    records, pose = _records_batch(rspec, tables, state, start)
    return state, collided, records, pose


# the renderer's second stage is jitted on its own: fused with the first, XLA on a CPU
# recomputes work per pixel (render.render_view); apart, a step is 1.6x faster
@partial(jax.jit, static_argnums=(0,))
def _pixels_batch(rspec: RenderSpec, records: Records) -> Views:
    return jax.vmap(partial(shade_pixels, rspec))(records)


def _observation(views: Views, pose: jax.Array) -> Observation:
    """The images stay on the device (the agent's kernels read them there); the pose comes to
    the host (the agent's crops and the records need it)."""
    return Observation(views.rgb, views.depth, views.semantic, views.instance, np.asarray(pose))


class ProceduralEnv:
    """``num_envs`` slots of the built-in simulator (implements BatchedEnv)."""

    def __init__(self, cfg: Config, num_envs: int):
        if num_envs < 1:
            raise ValueError(f"num_envs must be positive, got {num_envs}")
        self._cfg = cfg
        self._b = int(num_envs)
        self._rspec = render_spec(cfg)
        self._dspec = dynamics_spec(cfg)
        cells = GRID_CELLS * GRID_CELLS
        self._host_tables = np.zeros((self._b, cells), np.int32)  # pack_scene per slot
        self._host_blocked = np.zeros((self._b, cells), bool)
        self._upload_scenes()
        zeros = jnp.zeros((self._b,), jnp.float32)
        self._state = AgentState(zeros, zeros, zeros)
        self._start = np.zeros((self._b, 3), np.float32)  # world x, z, yaw at the episode start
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

    def _upload_scenes(self) -> None:
        self._tables = jnp.asarray(self._host_tables)
        self._blocked = jnp.asarray(self._host_blocked)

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
        x, z, yaw = (np.array(a) for a in self._state)
        for slot, ep in zip(slots, episodes):
            tables, blocked, start, truth = self.episode_arrays(ep)
            self._host_tables[slot] = tables
            self._host_blocked[slot] = blocked
            x[slot], z[slot], yaw[slot] = start
            self._start[slot] = start
            self._active[slot] = True
            self._truth[slot] = truth
        self._upload_scenes()
        self._state = AgentState(*(jnp.asarray(a, jnp.float32) for a in (x, z, yaw)))
        self._obs = None

    def observe(self) -> Observation:
        if self._obs is None:
            records, pose = _records_batch(self._rspec, self._tables, self._state, jnp.asarray(self._start))
            self._obs = _observation(_pixels_batch(self._rspec, records), pose)
        return self._obs

    def step(self, actions: np.ndarray) -> StepResult:
        actions = np.asarray(actions, dtype=np.int32).reshape(self._b)
        actions = np.where(self._active, actions, ACTION_STOP).astype(np.int32)
        self._state, collided, records, pose = _step_records(self._rspec, self._dspec, self._tables, self._blocked,
                                                             self._state, jnp.asarray(actions), jnp.asarray(self._start))
        self._obs = _observation(_pixels_batch(self._rspec, records), pose)
        return StepResult(self._obs, np.asarray(collided))

    def agent_positions(self) -> np.ndarray:
        x, z = np.asarray(self._state.x), np.asarray(self._state.z)
        return np.stack([x, np.zeros_like(x), z], axis=1).astype(np.float32)

    def agent_rotations(self) -> np.ndarray:
        return yaw_quaternion(np.asarray(self._state.yaw))

    def distances_to_goal(self) -> np.ndarray:
        x, z = np.asarray(self._state.x), np.asarray(self._state.z)
        out = np.full((self._b,), np.inf, np.float32)
        for i, truth in enumerate(self._truth):
            if truth is not None:
                out[i] = gt.lookup_distance(truth.distance_field, x[i : i + 1], z[i : i + 1])[0]
        return out

    def distances_to_objects(self) -> np.ndarray:
        x, z = np.asarray(self._state.x), np.asarray(self._state.z)
        out = np.full((self._b,), np.inf, np.float32)
        for i, truth in enumerate(self._truth):
            if truth is not None:
                out[i] = gt.object_distance(list(truth.goal_objects), float(x[i]), float(z[i]))
        return out

    def close(self) -> None:
        self._scenes.clear()
        self._fields.clear()
        self._obs = None
