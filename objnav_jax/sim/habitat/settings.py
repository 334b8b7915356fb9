"""Config -> habitat-sim settings, as plain data (no habitat_sim import).

Mirrors what habitat-lab's ``HabitatSim.create_sim_config`` builds for
``benchmark/nav/objectnav/objectnav_hm3d.yaml`` (and the hssd-hab / mp3d variants):

* ``SimulatorConfiguration``: ``scene_id``, ``scene_dataset_config_file``, ``gpu_device_id``,
  ``allow_sliding = False``, ``enable_physics = False``, and ``navmesh_settings`` recomputed
  for the agent (``default_agent_navmesh: true``: radius, height, ``max_climb`` 0.2 m,
  ``max_slope`` 45 deg). ``include_static_objects`` is always True: habitat-lab sets it for
  HSSD (``navmesh_include_static_objects: True``) and HM3D/MP3D scenes have no static objects,
  so it changes nothing there.
* ``AgentConfiguration``: ``height``, ``radius``, three sensors at ``[0, camera_height, 0]``
  (RGB, depth, semantic; ``CameraSensorSpec`` with ``resolution = [height, width]``, ``hfov``,
  ``PINHOLE``), and the action space ``1: move_forward(0.25 m)``, ``2: turn_left(30 deg)``,
  ``3: turn_right(30 deg)``. STOP (0) never reaches habitat-sim: habitat-lab's StopAction only
  sets ``is_stop_called``.
* Depth is clipped to ``[min_depth_m, max_depth_m]`` after rendering, as habitat-lab's
  ``HabitatSimDepthSensor`` does (``normalize_depth: false``).
"""

from __future__ import annotations

import glob
import logging
from dataclasses import dataclass
from typing import Literal

from objnav_jax.config import Config
from objnav_jax.sim.scene_paths import resolve_scene_path, root_scene_dataset_config
from objnav_jax.sim.types import ACTION_MOVE_FORWARD, ACTION_TURN_LEFT, ACTION_TURN_RIGHT

__all__ = [
    "ActionSetting",
    "HabitatSettings",
    "NavMeshSetting",
    "SensorSetting",
    "habitat_settings",
    "renderer_device_id",
    "resolve_scene_path",
]

_log = logging.getLogger(__name__)
_WARNED: set[int] = set()  # gpu_device_id values already warned about (once per process)


@dataclass(frozen=True)
class SensorSetting:
    """One ``habitat_sim.CameraSensorSpec``."""

    uuid: str
    sensor_type: Literal["COLOR", "DEPTH", "SEMANTIC"]  # habitat_sim.SensorType member
    resolution: tuple[int, int]  # (height, width) pixels, habitat-sim's order
    position: tuple[float, float, float]  # metres, agent frame (y up)
    hfov_deg: float
    sensor_subtype: str = "PINHOLE"  # habitat_sim.SensorSubType member


@dataclass(frozen=True)
class ActionSetting:
    """One ``habitat_sim.ActionSpec(name, ActuationSpec(amount))`` under key ``action_id``."""

    action_id: int  # our action id (sim.types), also the action-space key
    name: Literal["move_forward", "turn_left", "turn_right"]
    amount: float  # metres for move_forward, degrees for turns


@dataclass(frozen=True)
class NavMeshSetting:
    """``habitat_sim.nav.NavMeshSettings`` fields set after ``set_defaults()``."""

    agent_radius: float  # metres
    agent_height: float  # metres
    agent_max_climb: float = 0.2  # metres (habitat-lab AgentConfig.max_climb)
    agent_max_slope: float = 45.0  # degrees (habitat-lab AgentConfig.max_slope)
    cell_height: float = 0.2  # metres (habitat-sim's default)
    cell_size: float = 0.05  # metres (habitat-sim's default)
    include_static_objects: bool = True


@dataclass(frozen=True)
class HabitatSettings:
    """Everything HabitatEnv passes to habitat-sim, independent of the scene."""

    scene_dataset_config_file: str  # "default" when the config leaves it empty
    gpu_device_id: int
    allow_sliding: bool
    enable_physics: bool
    agent_height: float  # metres
    agent_radius: float  # metres
    sensors: tuple[SensorSetting, ...]
    actions: tuple[ActionSetting, ...]
    navmesh: NavMeshSetting
    min_depth_m: float
    max_depth_m: float
    scenes_dir: str
    dataset_path: str  # the episode file: its dataset root is the second place to look for scenes


def habitat_settings(cfg: Config) -> HabitatSettings:
    """The habitat-sim settings for ``cfg.sim`` (objectnav_hm3d.yaml values by default)."""
    s = cfg.sim
    position = (0.0, float(s.camera_height_m), 0.0)
    resolution = (int(s.height), int(s.width))
    sensors = tuple(
        SensorSetting(uuid, kind, resolution, position, float(s.hfov_deg))  # type: ignore[arg-type]
        for uuid, kind in (("rgb", "COLOR"), ("depth", "DEPTH"), ("semantic", "SEMANTIC"))
    )
    actions = (
        ActionSetting(ACTION_MOVE_FORWARD, "move_forward", float(s.forward_step_m)),
        ActionSetting(ACTION_TURN_LEFT, "turn_left", float(s.turn_angle_deg)),
        ActionSetting(ACTION_TURN_RIGHT, "turn_right", float(s.turn_angle_deg)),
    )
    return HabitatSettings(
        scene_dataset_config_file=s.scene_dataset_config or root_scene_dataset_config(cfg.dataset.path) or "default",
        gpu_device_id=renderer_device_id(int(s.gpu_device_id)),
        allow_sliding=False,
        enable_physics=False,
        agent_height=float(s.agent_height_m),
        agent_radius=float(s.agent_radius_m),
        sensors=sensors,
        actions=actions,
        navmesh=NavMeshSetting(agent_radius=float(s.agent_radius_m), agent_height=float(s.agent_height_m),
                               cell_height=float(s.navmesh_cell_height_m), cell_size=float(s.navmesh_cell_size_m)),
        min_depth_m=float(s.min_depth_m),
        max_depth_m=float(s.max_depth_m),
        scenes_dir=s.scenes_dir,
        dataset_path=cfg.dataset.path,
    )


def renderer_device_id(requested: int, device_nodes: str = "/dev/nvidia[0-9]*") -> int:
    """The ``gpu_device_id`` to give habitat-sim: ``requested``, or -1 (the first EGL device,
    e.g. Mesa's llvmpipe) when no NVIDIA device node exists. habitat-sim ends the process
    (an exit, not an exception) when asked for a CUDA device that is not there, so a CPU-only
    machine must never pass it 0."""
    if requested >= 0 and not glob.glob(device_nodes):
        if requested not in _WARNED:
            _WARNED.add(requested)
            _log.warning("sim.gpu_device_id=%d but no NVIDIA GPU here: rendering on EGL device 0 (-1)", requested)
        return -1
    return requested
