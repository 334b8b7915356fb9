"""The habitat backend on the real habitat-sim: one test per fault the first run revealed.

Each runs on homes exported by ``export-habitat`` (the same homes the built-in simulator
loads), with configs/habitat_procedural.yaml. Faults that end the process (an abort in
``close``, habitat-sim's exit on a missing CUDA device) are tested in a child process.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("habitat_sim", reason="habitat-sim is not importable (make install-habitat HABITAT_WHEEL=...)")

from objnav_jax.config import load_config
from objnav_jax.sim import make_env
from objnav_jax.sim.episodes import read_episodes, write_split
from objnav_jax.sim.habitat.export import export_habitat_dataset, write_home
from objnav_jax.sim.habitat.gltf import srgb_to_linear, write_glb
from objnav_jax.sim.habitat.scene_mesh import OVERLAP_M, scene_mesh
from objnav_jax.sim.habitat.settings import renderer_device_id
from objnav_jax.sim.procedural.env import yaw_from_quaternion, yaw_quaternion
from objnav_jax.sim.procedural.scene_io import load_scene
from objnav_jax.sim.types import ACTION_MOVE_FORWARD, ACTION_TURN_LEFT

REPO = Path(__file__).resolve().parents[2]
SMALL = ["sim.width=64", "sim.height=48", "sim.num_envs=1"]


@pytest.fixture(scope="module")
def homes(tmp_path_factory) -> Path:
    """One exported home with four episodes: the episode file."""
    base = load_config(REPO / "configs" / "procedural.yaml")
    return export_habitat_dataset(base, 1, 4, 5, tmp_path_factory.mktemp("homes"), progress=False)


def _cfg(episodes: Path, *extra: str):
    return load_config(REPO / "configs" / "habitat_procedural.yaml", [*SMALL, f"dataset.path={episodes}", *extra])


def _run_child(code: str, timeout: int = 240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout, check=False)


def test_scene_without_semantic_annotations_loads(tmp_path, homes) -> None:
    """Was: AttributeError ('NoneType' has no 'objects') when the scene has no semantic
    annotations. A home exported without its semantic files loads, renders, and labels nothing."""
    home = load_scene(next(homes.parents[2].glob("scenes/*/*.npz")))
    folder = tmp_path / "bare" / "scenes" / "bare"
    write_home(folder, "bare", home)
    for name in ("bare.semantic.glb", "bare.semantic.txt"):
        (folder / name).unlink()
    stage = json.loads((folder / "bare.stage_config.json").read_text())
    for key in ("semantic_asset", "semantic_descriptor_filename"):
        del stage[key]
    (folder / "bare.stage_config.json").write_text(json.dumps(stage))
    (tmp_path / "bare" / "bare.scene_dataset_config.json").write_text(
        json.dumps({"stages": {"paths": {".json": ["scenes/*/*.stage_config.json"]}}}))
    ep = replace(read_episodes(homes)[0], scene_id="scenes/bare/bare.glb")
    path = write_split(tmp_path / "bare" / "objectnav" / "val" / "val.json.gz", [ep])
    env = make_env(_cfg(path), 1)
    try:
        env.reset_slots([0], read_episodes(path))
        obs = env.observe()
        scene = env._slots[0].sim.semantic_scene
        assert scene is None or not [o for o in scene.objects if o is not None and o.semantic_id > 0]
        assert not obs.semantic.any() and not obs.instance.any()
        assert np.ptp(obs.depth) > 1.0 and (obs.depth > 0).all()
        start = np.asarray(ep.start_position)
        to_centres = min(math.hypot(g.position[0] - start[0], g.position[2] - start[2]) for g in ep.goals)
        assert env.distances_to_objects()[0] == pytest.approx(to_centres, abs=1e-3)  # no boxes: the goals' positions
    finally:
        env.close()


def test_two_slots_close_and_reopen_in_one_process(homes) -> None:
    """Was: SIGABRT (GL::Context::current(): no current context) closing the older of two
    simulators first. Also: a new environment after close works, and gpu_device_id 0 (the
    config's value) does not end the process on a machine without an NVIDIA GPU."""
    child = _run_child(f"""
        import numpy as np
        from objnav_jax.config import load_config
        from objnav_jax.sim import make_env
        from objnav_jax.sim.episodes import read_episodes
        cfg = load_config("configs/habitat_procedural.yaml", ["sim.width=32", "sim.height=24",
                          "dataset.path={homes}", "sim.gpu_device_id=0"])
        eps = read_episodes(cfg.dataset.path)
        for round in range(2):
            env = make_env(cfg, 2)
            env.reset_slots([0, 1], eps[:2])
            env.step(np.array([1, 2], np.int32))
            env.close()
        print("closed twice")
    """)
    assert child.returncode == 0, child.stderr[-2000:]
    assert "closed twice" in child.stdout


def test_renderer_device_id_falls_back_without_a_gpu(tmp_path) -> None:
    """habitat-sim exits (no exception) when asked for CUDA device 0 without one: -1 instead."""
    assert renderer_device_id(0, str(tmp_path / "nvidia[0-9]*")) == -1
    (tmp_path / "nvidia0").touch()
    assert renderer_device_id(0, str(tmp_path / "nvidia[0-9]*")) == 0
    assert renderer_device_id(-1, str(tmp_path / "nvidia[0-9]*")) == -1


def test_object_boxes_match_the_built_in_footprints(homes) -> None:
    """Was: boxes from obj.aabb, which habitat-sim 0.3.3 stretches to the world origin; the
    distance to the goal object (the paper's success rule) now agrees with the built-in sim."""
    episodes = read_episodes(homes)
    hab = make_env(_cfg(homes), 1)
    ref = make_env(load_config(REPO / "configs" / "procedural.yaml", [*SMALL, f"dataset.path={homes}"]), 1)
    try:
        scene = load_scene(next(homes.parents[2].glob("scenes/*/*.npz")))
        for ep in episodes:
            hab.reset_slots([0], [ep])
            ref.reset_slots([0], [ep])
            assert hab.distances_to_objects()[0] == pytest.approx(ref.distances_to_objects()[0], abs=0.02)
        boxes = hab._slots[0].boxes
        for obj in scene.objects:
            center, half = boxes[str(obj.instance_id)]
            x0, x1, z0, z1 = obj.footprint_xz()
            np.testing.assert_allclose([center[0] - half[0], center[0] + half[0], center[2] - half[2], center[2] + half[2]],
                                       [x0, x1, z0, z1], atol=OVERLAP_M + 2e-4)  # semantic quads grow 1 mm
    finally:
        hab.close()
        ref.close()


def test_semantic_ids_map_to_the_scene_categories(homes) -> None:
    """The semantic sensor's instance ids are the home's instance ids, and each maps to its category."""
    env = make_env(_cfg(homes, "sim.width=160", "sim.height=120"), 1)
    try:
        scene = load_scene(next(homes.parents[2].glob("scenes/*/*.npz")))
        category_of = {o.instance_id: o.category for o in scene.objects}
        from objnav_jax.categories import CATEGORY_TO_ID

        seen = set()
        for ep in read_episodes(homes):
            for k in range(12):  # look around each start
                env.reset_slots([0], [replace(ep, start_rotation=tuple(yaw_quaternion(k * math.pi / 6)))])
                obs = env.observe()
                for inst in np.unique(obs.instance[0]):
                    if inst == 0:
                        continue
                    cats = np.unique(obs.semantic[0][obs.instance[0] == inst])
                    assert cats.tolist() == [CATEGORY_TO_ID[category_of[int(inst)]]]
                    seen.add(int(inst))
                assert not obs.semantic[0][obs.instance[0] == 0].any()  # walls, floor: no category
        assert len(seen) >= 5
    finally:
        env.close()


def test_a_step_away_from_the_wall_is_never_blocked(homes) -> None:
    """Was: after a forward step stopped at a wall, habitat-sim's try_step_no_sliding left the
    agent on the navmesh edge, from where most headings were blocked (the agent stayed there
    for the rest of the episode). Now a step away from the wall moves the full 0.25 m."""
    env = make_env(_cfg(homes), 1)
    try:
        stuck_free = 0
        for ep in read_episodes(homes):
            for k in range(4):
                env.reset_slots([0], [replace(ep, start_rotation=tuple(yaw_quaternion(k * math.pi / 2)))])
                for _ in range(80):  # walk until the wall stops the agent part way
                    if env.step(np.array([ACTION_MOVE_FORWARD], np.int32)).collided[0]:
                        break
                else:
                    continue
                for _ in range(6):  # turn around
                    env.step(np.array([ACTION_TURN_LEFT], np.int32))
                before = env.agent_positions()[0]
                result = env.step(np.array([ACTION_MOVE_FORWARD], np.int32))
                moved = env.agent_positions()[0] - before
                assert not result.collided[0]
                assert math.hypot(moved[0], moved[2]) == pytest.approx(0.25, abs=1e-3)
                stuck_free += 1
        assert stuck_free >= 8
    finally:
        env.close()


def test_multi_floor_from_the_real_navmesh(tmp_path, homes) -> None:
    """A home with a copy of itself 3 m above (no stairs): an episode whose view points are
    upstairs is multi-floor from the navmesh heights, unreachable; the others are not."""
    scene = load_scene(next(homes.parents[2].glob("scenes/*/*.npz")))
    folder = tmp_path / "two" / "scenes" / "two"
    write_home(folder, "two", scene)
    mesh = scene_mesh(scene)
    up = mesh.positions + np.array([0.0, 3.0, 0.0], np.float32)
    write_glb(folder / "two.glb", np.concatenate([mesh.positions, up]),
              np.concatenate([mesh.render_rgb, mesh.render_rgb]) / 255.0,
              np.concatenate([mesh.indices, mesh.indices + len(mesh.positions)]))
    write_glb(folder / "two.semantic.glb", np.concatenate([mesh.positions, up]),
              srgb_to_linear(np.concatenate([mesh.semantic_rgb, mesh.semantic_rgb])),
              np.concatenate([mesh.indices, mesh.indices + len(mesh.positions)]))
    (tmp_path / "two" / "two.scene_dataset_config.json").write_text(
        json.dumps({"stages": {"paths": {".json": ["scenes/*/*.stage_config.json"]}}}))
    ep = replace(read_episodes(homes)[0], scene_id="scenes/two/two.glb")
    upstairs = replace(ep, episode_id="up", goals=tuple(
        replace(g, view_points=tuple((x, y + 3.0, z) for x, y, z in g.view_points)) for g in ep.goals))
    path = write_split(tmp_path / "two" / "objectnav" / "val" / "val.json.gz", [ep])  # (upstairs: same goals key)
    env = make_env(_cfg(path), 1)
    try:
        env.reset_slots([0], read_episodes(path))
        assert not env.multi_floor()[0] and np.isfinite(env.distances_to_goal()[0])
        env.reset_slots([0], [upstairs])
        assert env.multi_floor()[0] and np.isinf(env.distances_to_goal()[0])
    finally:
        env.close()


def test_reset_places_the_agent_with_the_episode_yaw(homes) -> None:
    """set_state with the episode's quaternion: the simulator's heading is the episode's."""
    env = make_env(_cfg(homes), 1)
    try:
        for ep in read_episodes(homes):
            env.reset_slots([0], [ep])
            got = yaw_from_quaternion(env.agent_rotations()[0])
            want = yaw_from_quaternion(ep.start_rotation)
            assert abs((got - want + math.pi) % (2 * math.pi) - math.pi) < 1e-4
    finally:
        env.close()


def test_exported_homes_render_without_holes(homes) -> None:
    """Was: merged quads met at T-junctions whose sub-pixel cracks rendered depth 0 (14 of 240
    views of four homes had such pixels, each a false obstacle 0.5 m ahead after habitat-lab's
    clipping); quads now overlap by 1 mm."""
    env = make_env(_cfg(homes, "sim.width=160", "sim.height=120"), 1)
    try:
        holes = 0
        for ep in read_episodes(homes):
            for k in range(12):
                env.reset_slots([0], [replace(ep, start_rotation=tuple(yaw_quaternion(k * math.pi / 6)))])
                holes += int((np.asarray(env._slots[0].obs["depth"]) <= 0).sum())
        assert holes == 0
    finally:
        env.close()


@pytest.fixture(scope="module")
def cushion_home(tmp_path_factory) -> Path:
    """One exported home that also holds floor cushions (``dataset.extra_categories=cushion``):
    its ``.semantic.txt`` names them ``cushion``, as MP3D's mpcat40 does; 3 of its 8 episodes
    ask for one."""
    base = load_config(REPO / "configs" / "procedural.yaml", ["dataset.extra_categories=cushion"])
    return export_habitat_dataset(base, 1, 8, 5, tmp_path_factory.mktemp("cushions"), progress=False)


def _cushion_labels(env, episode) -> np.ndarray:
    """The semantic labels of the first goal cushion's pixels, looking around from its first view point."""
    labels = []
    goal = episode.goals[0]
    for k in range(8):
        env.reset_slots([0], [replace(episode, start_position=goal.view_points[0],
                                      start_rotation=tuple(yaw_quaternion(k * math.pi / 4)))])
        obs = env.observe()
        labels.append(obs.semantic[0][obs.instance[0] == int(goal.object_id)])
    return np.concatenate(labels)


def test_an_mp3d_goal_category_is_labelled_with_its_id_on_the_real_simulator(cushion_home) -> None:
    """MP3D's ``cushion`` (category id 18): with ``map.num_channels: auto`` (4 + 18 from the
    episode file's goal categories) habitat-sim's cushion pixels read 18; with 20 channels,
    as HM3D runs keep, they read 0 as before the category existed."""
    episode = next(e for e in read_episodes(cushion_home) if e.object_category == "cushion")
    from objnav_jax.sim import dataset_num_channels

    wide_cfg = _cfg(cushion_home, "sim.width=160", "sim.height=120")
    assert wide_cfg.map.num_channels == "auto" and dataset_num_channels(wide_cfg) == 22
    for cfg, want in ((wide_cfg, 18), (_cfg(cushion_home, "sim.width=160", "sim.height=120", "map.num_channels=20"), 0)):
        env = make_env(cfg, 1)
        try:
            labels = _cushion_labels(env, episode)
        finally:
            env.close()
        assert labels.size > 50 and set(np.unique(labels).tolist()) == {want}, (want, np.unique(labels))
