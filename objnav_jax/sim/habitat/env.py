"""``HabitatEnv``: BatchedEnv on habitat-sim, one ``habitat_sim.Simulator`` per slot.

Follows habitat-lab's ``HabitatSim`` (``habitat/sims/habitat_simulator/habitat_simulator.py``)
and ObjectNav task: settings from ``settings.habitat_settings``; a slot reconfigures its
simulator only when the scene changes; the agent is placed with ``set_state`` at the
episode's start; STOP does not step the simulator (habitat-lab's StopAction); a collision is
``observations["collided"]`` of ``Simulator.step`` (habitat-lab's ``previous_step_collided``),
the move itself filtered by ``stepping.no_sliding_step`` (habitat-sim's own no-sliding filter
traps an agent on a wall edge in the build CI uses); the distance to goal is ``pathfinder.find_path(MultiGoalShortestPath)`` from the agent to all
view points (DistanceToGoal, ``distance_to: VIEW_POINTS``); the semantic sensor's ids map to
our categories through ``semantic_scene`` (objects' ``semantic_id`` and ``category.name()``,
or, for HSSD-style scenes without objects, the categories' ``index()`` and ``name()``: the
lexicon's classes, which the placed objects' ``semantic_id`` name; a scene without annotations
maps everything to 0). Goal objects are boxed by their semantic object (HM3D, MP3D: the goal's
``object_id``) or by the rigid object a scene instance placed (HSSD: the goal's
``object_name``, habitat-sim's handle); the navmesh bakes in a scene instance's STATIC objects
(``NavMeshSettings.include_static_objects``, habitat-lab's ``navmesh_include_static_objects``).

Simulators of one process share one GL context: ``close`` closes them newest first, and two
``HabitatEnv`` in one process must be closed newest first too (else habitat-sim aborts).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from objnav_jax.sim.episodes import heights_on_other_floor
from objnav_jax.sim.habitat import require_habitat_sim
from objnav_jax.sim.habitat.convert import (
    convert_depth,
    convert_rgb,
    convert_semantic,
    distance_to_footprints,
    episode_pose,
    quat_rotate,
)
from objnav_jax.sim.habitat.semantics import category_lookup
from objnav_jax.sim.habitat.settings import HabitatSettings, habitat_settings
from objnav_jax.sim.habitat.stepping import no_sliding_step
from objnav_jax.sim.scene_paths import locate_scene, missing_scene
from objnav_jax.sim.types import ACTION_STOP, Episode, EpisodeError, Observation, StepResult

if TYPE_CHECKING:
    from objnav_jax.config import Config

__all__ = ["HabitatEnv"]


class _Slot:
    """One simulator and the episode it runs (host-side state)."""

    def __init__(self) -> None:
        self.sim: Any = None
        self.scene: str | None = None
        self.episode: Episode | None = None
        self.lookup = np.zeros(1, dtype=np.int32)
        self.boxes: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # semantic id -> (center, half size)
        self.path: Any = None  # MultiGoalShortestPath to the view points
        self.obs: dict = {}
        self.goal_centers = np.zeros((0, 3), dtype=np.float64)
        self.goal_halves = np.zeros((0, 3), dtype=np.float64)


class HabitatEnv:
    """B slots of habitat-sim with habitat-lab's objectnav agent; see ``BatchedEnv``.

    Raises UserError (install hint) at construction when habitat-sim is missing, and
    EpisodeError when a scene cannot be loaded.
    """

    def __init__(self, cfg: Config, num_envs: int) -> None:
        self._hs = require_habitat_sim()
        import magnum
        from habitat_sim.utils import common as hs_common  # quat_from_coeffs / quat_to_coeffs

        self._mn = magnum
        self._quat = hs_common
        self._settings: HabitatSettings = habitat_settings(cfg)
        self._floor_gap_m = float(cfg.dataset.floor_height_m)
        from objnav_jax.sim import dataset_num_channels

        # the semantic frames label only the categories the run's map has channels for (ids
        # 1..C-4, C - 4 after the map's 4 other channels: the sixteen for HM3D / HSSD, as before
        # the MP3D categories existed)
        self._max_category = dataset_num_channels(cfg) - 4
        self._slots = [_Slot() for _ in range(int(num_envs))]
        self._collided = np.zeros(len(self._slots), dtype=np.bool_)

    @property
    def num_envs(self) -> int:
        return len(self._slots)

    # ------------------------------------------------------------------ configuration

    def _configuration(self, scene_path: str) -> Any:
        hs, s = self._hs, self._settings
        sim_cfg = hs.SimulatorConfiguration()
        sim_cfg.scene_id = scene_path
        sim_cfg.scene_dataset_config_file = s.scene_dataset_config_file
        sim_cfg.gpu_device_id = s.gpu_device_id
        sim_cfg.allow_sliding = s.allow_sliding
        sim_cfg.enable_physics = s.enable_physics
        nav = hs.nav.NavMeshSettings()
        nav.set_defaults()
        nav.agent_radius = s.navmesh.agent_radius
        nav.agent_height = s.navmesh.agent_height
        nav.agent_max_climb = s.navmesh.agent_max_climb
        nav.agent_max_slope = s.navmesh.agent_max_slope
        nav.include_static_objects = s.navmesh.include_static_objects
        nav.cell_height = s.navmesh.cell_height
        nav.cell_size = s.navmesh.cell_size
        sim_cfg.navmesh_settings = nav
        agent_cfg = hs.agent.AgentConfiguration()
        agent_cfg.height = s.agent_height
        agent_cfg.radius = s.agent_radius
        specs = []
        for sensor in s.sensors:
            spec = hs.CameraSensorSpec()
            spec.uuid = sensor.uuid
            spec.sensor_type = getattr(hs.SensorType, sensor.sensor_type)
            spec.sensor_subtype = getattr(hs.SensorSubType, sensor.sensor_subtype)
            spec.resolution = self._mn.Vector2i(*sensor.resolution)
            spec.position = self._mn.Vector3(*sensor.position)  # a list is refused (pybind11 wants Vector3)
            spec.hfov = self._mn.Deg(sensor.hfov_deg)
            specs.append(spec)
        agent_cfg.sensor_specifications = specs
        agent_cfg.action_space = {
            a.action_id: hs.ActionSpec(a.name, hs.ActuationSpec(amount=a.amount)) for a in s.actions
        }
        return hs.Configuration(sim_cfg, [agent_cfg])

    def _load_scene(self, slot: _Slot, scene_id: str) -> None:
        path = locate_scene(scene_id, self._settings.scenes_dir, self._settings.dataset_path)
        if missing_scene("habitat", scene_id, self._settings.scenes_dir, self._settings.dataset_path):
            raise EpisodeError(f"{path}: scene file not found (episode scene_id {scene_id!r}, sim.scenes_dir)")
        conf = self._configuration(path)
        try:
            if slot.sim is None:
                slot.sim = self._hs.Simulator(conf)
            else:  # as habitat-lab: the same Simulator, another scene (shaders stay compiled)
                slot.sim.reconfigure(conf)
        except (RuntimeError, AssertionError, ValueError) as err:  # what habitat-sim raises on bad scenes
            raise EpisodeError(f"{path}: habitat-sim cannot load the scene ({type(err).__name__}: {err})") from None
        # (re)configuring resets the agent's step filter to habitat-sim's no-sliding one (stepping.py)
        slot.sim.get_agent(0).controls.move_filter_fn = partial(self._filter_step, slot.sim.pathfinder)
        slot.scene = scene_id
        slot.lookup, slot.boxes = _semantic_tables(slot.sim.semantic_scene)
        slot.lookup = np.where(slot.lookup <= self._max_category, slot.lookup, 0).astype(np.int32)
        slot.boxes.update(_rigid_object_boxes(slot.sim))

    # ------------------------------------------------------------------ BatchedEnv

    def reset_slots(self, slots: Sequence[int], episodes: Sequence[Episode]) -> None:
        for i, ep in zip(slots, episodes, strict=True):
            slot = self._slots[i]
            if slot.scene != ep.scene_id:
                self._load_scene(slot, ep.scene_id)
            agent = slot.sim.get_agent(0)
            state = self._hs.AgentState()
            state.position = np.asarray(ep.start_position, dtype=np.float32)
            state.rotation = self._quat.quat_from_coeffs(np.asarray(ep.start_rotation, np.float64))
            agent.set_state(state, reset_sensors=True)
            path = self._hs.MultiGoalShortestPath()
            path.requested_ends = np.asarray([p for g in ep.goals for p in g.view_points], dtype=np.float32).reshape(-1, 3)
            slot.path = path
            centers, halves = [], []
            for g in ep.goals:
                # HM3D/MP3D goals name their object by semantic id, HSSD's by object handle
                box = slot.boxes.get(g.object_name) if g.object_name in slot.boxes else slot.boxes.get(g.object_id)
                center, half = box if box is not None else (np.asarray(g.position, np.float64), np.zeros(3))
                centers.append(center)
                halves.append(half)
            slot.goal_centers = np.asarray(centers, np.float64).reshape(-1, 3)
            slot.goal_halves = np.asarray(halves, np.float64).reshape(-1, 3)
            slot.episode = ep
            slot.obs = slot.sim.get_sensor_observations()
            self._collided[i] = False

    def observe(self) -> Observation:
        s = self._settings
        h, w = s.sensors[0].resolution
        b = self.num_envs
        rgb = np.zeros((b, h, w, 3), np.uint8)
        depth = np.full((b, h, w), s.max_depth_m, np.float32)
        semantic = np.zeros((b, h, w), np.int32)
        instance = np.zeros((b, h, w), np.int32)
        pose = np.zeros((b, 3), np.float32)
        for i, slot in enumerate(self._slots):
            if slot.episode is None:
                continue
            rgb[i] = convert_rgb(slot.obs["rgb"])
            depth[i] = convert_depth(slot.obs["depth"], s.min_depth_m, s.max_depth_m)
            semantic[i], instance[i] = convert_semantic(slot.obs["semantic"], slot.lookup)
            ep = slot.episode
            pose[i] = episode_pose(self._position(slot), self._rotation(slot), ep.start_position, ep.start_rotation)
        return Observation(rgb, depth, semantic, instance, pose)

    def step(self, actions: np.ndarray) -> StepResult:
        actions = np.asarray(actions, dtype=np.int32).reshape(self.num_envs)
        self._collided[:] = False
        for i, slot in enumerate(self._slots):
            if slot.episode is None or int(actions[i]) == ACTION_STOP:
                continue
            slot.obs = slot.sim.step(int(actions[i]))
            self._collided[i] = bool(slot.obs.get("collided", False))
        return StepResult(self.observe(), self._collided.copy())

    def agent_positions(self) -> np.ndarray:
        out = np.zeros((self.num_envs, 3), np.float32)
        for i, slot in enumerate(self._slots):
            if slot.episode is not None:
                out[i] = self._position(slot)
        return out

    def agent_rotations(self) -> np.ndarray:
        out = np.tile(np.array([0.0, 0.0, 0.0, 1.0], np.float32), (self.num_envs, 1))
        for i, slot in enumerate(self._slots):
            if slot.episode is not None:
                out[i] = self._rotation(slot)
        return out

    def distances_to_goal(self) -> np.ndarray:
        out = np.full(self.num_envs, np.inf, np.float32)
        for i, slot in enumerate(self._slots):
            if slot.episode is None:
                continue
            slot.path.requested_start = self._position(slot).astype(np.float32)
            if slot.sim.pathfinder.find_path(slot.path):
                out[i] = slot.path.geodesic_distance
        return out

    def distances_to_objects(self) -> np.ndarray:
        out = np.full(self.num_envs, np.inf, np.float32)
        for i, slot in enumerate(self._slots):
            if slot.episode is not None:
                out[i] = distance_to_footprints(self._position(slot), slot.goal_centers, slot.goal_halves)
        return out

    def multi_floor(self) -> np.ndarray:
        """bool [B]: the slot's goals are all on another floor than its start, from the
        navmesh heights of the snapped start and view points (``dataset.floor_height_m``)."""
        out = np.zeros(self.num_envs, np.bool_)
        for i, slot in enumerate(self._slots):
            ep = slot.episode
            if ep is None:
                continue
            snap = slot.sim.pathfinder.snap_point
            start_y = float(np.asarray(snap(np.asarray(ep.start_position, np.float32)))[1])
            ys = [float(np.asarray(snap(np.asarray(p, np.float32)))[1]) for g in ep.goals for p in g.view_points]
            ys = [y for y in ys if np.isfinite(y)]
            out[i] = np.isfinite(start_y) and heights_on_other_floor(start_y, np.asarray(ys), self._floor_gap_m)
        return out

    def close(self) -> None:
        """Close every simulator, the newest first: simulators in one process share one GL
        context, and closing an older one while a newer one lives aborts the process."""
        for slot in reversed(self._slots):
            if slot.sim is not None:
                slot.sim.close()
                slot.sim = None
            slot.scene = slot.episode = None
            slot.path = None
            slot.obs = {}

    # ------------------------------------------------------------------ helpers

    def _filter_step(self, pathfinder: Any, start: Any, end: Any) -> Any:
        """The agent's move filter: stepping.no_sliding_step as the magnum Vector3 habitat-sim wants."""
        return self._mn.Vector3(*no_sliding_step(pathfinder, start, end))

    @staticmethod
    def _position(slot: _Slot) -> np.ndarray:
        return np.asarray(slot.sim.get_agent(0).get_state().position, dtype=np.float64)

    def _rotation(self, slot: _Slot) -> np.ndarray:
        q = slot.sim.get_agent(0).get_state().rotation
        return np.asarray(self._quat.quat_to_coeffs(q), dtype=np.float64)


def _semantic_tables(scene: Any) -> tuple[np.ndarray, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """(semantic id -> category lookup, semantic id -> (centre, half size) world boxes) of a
    ``habitat_sim`` semantic scene; an empty table when the scene has no annotations
    (``sim.semantic_scene`` is None, or has no objects and no categories)."""
    if scene is None:
        return category_lookup(()), {}
    pairs, boxes = [], {}
    for obj in scene.objects or ():
        if obj is None or obj.category is None:
            continue
        pairs.append((int(obj.semantic_id), obj.category.name()))
        boxes[str(obj.semantic_id)] = _box(obj.obb)
    if not pairs:
        pairs = [(int(c.index()), c.name()) for c in scene.categories or () if c is not None]
    return category_lookup(pairs), boxes


def _rigid_object_boxes(sim: Any) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """object handle -> (centre, half size) world axis-aligned box of every rigid object a scene
    instance placed (HSSD's furniture; none in an HM3D or MP3D scene): the corners of the
    object's local box (``obj.aabb``, about its centre of mass) through its transformation."""
    import magnum as mn

    manager = sim.get_rigid_object_manager()
    out = {}
    for handle in manager.get_object_handles():
        obj = manager.get_object_by_handle(handle)
        box, transform = obj.aabb, obj.transformation
        lo, hi = np.asarray(box.min, np.float64), np.asarray(box.max, np.float64)
        corners = np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]]
                            for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        world = np.array([np.asarray(transform.transform_point(mn.Vector3(*c)), np.float64) for c in corners])
        out[handle] = ((world.min(0) + world.max(0)) / 2, (world.max(0) - world.min(0)) / 2)
    return out


def _box(obb: Any) -> tuple[np.ndarray, np.ndarray]:
    """(centre, half size) float64 [3] of the world axis-aligned box around an object's
    oriented box (``|R| @ half_extents``). Not ``obj.aabb`` nor ``obb.to_aabb()``: in
    habitat-sim 0.3.3 both always contain the world origin (a sofa over x 4.4..6.35 m of an
    exported home had aabb x 0..6.35), while the oriented box itself is right."""
    q = np.asarray(obb.rotation, np.float64)  # [x, y, z, w] (a magnum Vector4)
    rotation = np.stack([quat_rotate(q, e) for e in np.eye(3)], axis=1)  # columns: rotated axes
    half = np.abs(rotation) @ np.asarray(obb.half_extents, np.float64)
    return np.asarray(obb.center, np.float64), half
