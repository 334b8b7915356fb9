"""ProceduralEnv: reset, determinism, collisions (no sliding), turns, step length, pose frame,
ground-truth distances."""

from __future__ import annotations

import dataclasses
import math
import numpy as np
import pytest

from objnav_jax.config import load_config
from objnav_jax.sim import make_env
from objnav_jax.sim.episodes import read_episodes
from objnav_jax.sim.procedural import ground_truth as gt
from objnav_jax.sim.procedural.dataset import generate_dataset
from objnav_jax.sim.procedural.env import ProceduralEnv, yaw_from_quaternion, yaw_quaternion
from objnav_jax.sim.procedural.scene import CELL_M, cell_to_world, world_to_cell
from objnav_jax.sim.types import (
    ACTION_MOVE_FORWARD as F, ACTION_STOP as S, ACTION_TURN_LEFT as L, ACTION_TURN_RIGHT as R, EpisodeError)

B = 4


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("env")
    cfg = load_config(None, [f"sim.scenes_dir={root / 'scenes'}", "sim.width=64", "sim.height=48"])
    episodes = read_episodes(generate_dataset(cfg, 2, 4, 3, root / "episodes.json.gz"))
    return cfg, episodes


@pytest.fixture()
def env(setup):
    cfg, episodes = setup
    e = make_env(cfg, B)
    assert isinstance(e, ProceduralEnv)
    e.reset_slots(list(range(B)), episodes[:B])
    yield e
    e.close()


def test_reset_places_agent_at_start(setup, env):
    _, episodes = setup
    obs = env.observe()
    assert obs.rgb.shape == (B, 48, 64, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.dtype == np.float32 and obs.semantic.dtype == np.int32 and obs.instance.dtype == np.int32
    np.testing.assert_allclose(obs.pose, 0.0, atol=1e-6)
    for i, ep in enumerate(episodes[:B]):
        np.testing.assert_allclose(env.agent_positions()[i], ep.start_position, atol=1e-5)
        q = env.agent_rotations()[i]
        assert abs(abs(np.dot(q, ep.start_rotation)) - 1) < 1e-5  # same rotation (q or -q)
        # ground truth at the start: the episode's geodesic distance
        assert env.distances_to_goal()[i] == pytest.approx(ep.geodesic_distance, abs=1e-3)
        assert env.distances_to_objects()[i] <= ep.euclidean_distance + 1.0 + 1e-3


def test_same_actions_same_observations(setup):
    cfg, episodes = setup
    rng = np.random.default_rng(0)
    actions = rng.integers(1, 4, size=(12, B))
    runs = []
    for _ in range(2):
        env = ProceduralEnv(cfg, B)
        env.reset_slots(list(range(B)), episodes[:B])
        for a in actions:
            res = env.step(a)
        runs.append((res.observation, env.agent_positions()))
    for a, b in zip(runs[0][0], runs[1][0]):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_turns_forward_and_pose_frame(env):
    p0 = env.agent_positions().copy()
    yaw0 = np.array([yaw_from_quaternion(q) for q in env.agent_rotations()])
    res = env.step(np.array([L, R, S, L]))
    np.testing.assert_allclose(res.observation.pose[:, 2], [math.radians(30), -math.radians(30), 0, math.radians(30)], atol=1e-5)
    np.testing.assert_allclose(env.agent_positions(), p0, atol=1e-6)  # turns and stop do not move
    yaw1 = np.array([yaw_from_quaternion(q) for q in env.agent_rotations()])
    np.testing.assert_allclose(np.angle(np.exp(1j * (yaw1 - yaw0))), [math.radians(30), -math.radians(30), 0, math.radians(30)], atol=1e-5)
    for _ in range(6):
        before = env.agent_positions().copy()
        res = env.step(np.full(B, F))
        step = np.linalg.norm(env.agent_positions() - before, axis=1)
        np.testing.assert_allclose(step, np.where(res.collided, 0.0, 0.25), atol=1e-5)
        # world displacement is along the heading: (-sin yaw, -cos yaw) in (x, z)
        moved = ~res.collided
        d = (env.agent_positions() - before)[moved]
        np.testing.assert_allclose(d[:, 0], -0.25 * np.sin(yaw1[moved]), atol=1e-5)
        np.testing.assert_allclose(d[:, 2], -0.25 * np.cos(yaw1[moved]), atol=1e-5)
    # episode frame: x forward at the start, y left, so a 30 deg left turn then k forward steps
    # gives (k 0.25 cos 30, k 0.25 sin 30)
    pose = res.observation.pose
    world = env.agent_positions() - p0
    r = np.hypot(world[:, 0], world[:, 2])
    np.testing.assert_allclose(np.hypot(pose[:, 0], pose[:, 1]), r, atol=1e-4)
    for i in (0, 3):
        if r[i] > 0:
            assert math.atan2(pose[i, 1], pose[i, 0]) == pytest.approx(math.radians(30), abs=1e-4)
    if r[1] > 0:
        assert math.atan2(pose[1, 1], pose[1, 0]) == pytest.approx(-math.radians(30), abs=1e-4)


def _disc_hits(scene, x, z, radius):
    """Brute force: does a disc at (x, z) overlap an obstacle cell square?"""
    obst = gt.obstacles(scene)
    rows, cols = np.nonzero(obst)
    x0, z0 = cell_to_world(rows, cols)
    dx = np.maximum(np.maximum(x0 - x, x - (x0 + CELL_M)), 0)
    dz = np.maximum(np.maximum(z0 - z, z - (z0 + CELL_M)), 0)
    return bool(np.any(dx**2 + dz**2 < radius**2))


def test_collisions_block_without_sliding(setup, env):
    scene = env.ground_truth(0).scene
    collided_once = False
    for k in range(60):  # walk straight: eventually hits something
        before = env.agent_positions()[0].copy()
        heading = yaw_from_quaternion(env.agent_rotations()[0])
        res = env.step(np.array([F, S, S, S]))
        target = (before[0] - 0.25 * math.sin(heading), before[2] - 0.25 * math.cos(heading))
        blocked = _disc_hits(scene, *target, 0.18)
        assert bool(res.collided[0]) == blocked
        if blocked:
            collided_once = True
            np.testing.assert_array_equal(env.agent_positions()[0], before)  # no sliding
            env.step(np.array([L, S, S, S]))
        assert not res.collided[1:].any()
    assert collided_once
    # an agent never overlaps an obstacle
    p = env.agent_positions()[0]
    assert not _disc_hits(scene, p[0], p[2], 0.18)


def test_distances_follow_ground_truth(setup, env):
    rng = np.random.default_rng(1)
    for _ in range(25):
        env.step(rng.integers(1, 4, size=B))
    pos = env.agent_positions()
    dist = env.distances_to_goal()
    dobj = env.distances_to_objects()
    for i in range(B):
        truth = env.ground_truth(i)
        row, col = world_to_cell(pos[i, 0], pos[i, 2])
        cell_value = truth.distance_field[int(row), int(col)]
        assert abs(dist[i] - cell_value) <= 1.5 * CELL_M + 1e-4
        # brute force over the goal objects' cells
        cells = np.argwhere(np.isin(truth.scene.instance, [o.instance_id for o in truth.goal_objects]))
        x0, z0 = cell_to_world(cells[:, 0], cells[:, 1])
        dx = np.maximum(np.maximum(x0 - pos[i, 0], pos[i, 0] - (x0 + CELL_M)), 0)
        dz = np.maximum(np.maximum(z0 - pos[i, 2], pos[i, 2] - (z0 + CELL_M)), 0)
        assert dobj[i] == pytest.approx(np.sqrt(dx**2 + dz**2).min(), abs=1e-4)
        assert dist[i] >= dobj[i] - 1.0 - 0.1  # view points lie within 1 m of the object


def test_empty_slots_ignore_actions(setup):
    cfg, episodes = setup
    env = ProceduralEnv(cfg, 3)
    env.reset_slots([1], episodes[:1])
    res = env.step(np.array([F, F, F]))
    assert not res.collided[[0, 2]].any()
    np.testing.assert_array_equal(env.agent_positions()[[0, 2]], 0.0)
    assert np.isinf(env.distances_to_goal()[[0, 2]]).all()


def test_missing_scene_file_is_a_clear_error(setup, tmp_path):
    cfg, episodes = setup
    ep = dataclasses.replace(episodes[0], scene_id="seed3/no_such_scene.npz")
    env = ProceduralEnv(cfg, 1)
    with pytest.raises(EpisodeError, match=r"no_such_scene\.npz: scene file not found"):
        env.reset_slots([0], [ep])


def test_quaternion_helpers():
    for yaw in np.linspace(-3, 3, 7):
        assert yaw_from_quaternion(yaw_quaternion(yaw)) == pytest.approx(yaw, abs=1e-6)
    # identity looks along -z; a quarter turn left (CCW about +y) looks along -x
    assert yaw_from_quaternion([0, 0, 0, 1]) == 0.0
    assert yaw_from_quaternion([0, math.sin(math.pi / 4), 0, math.cos(math.pi / 4)]) == pytest.approx(math.pi / 2)
