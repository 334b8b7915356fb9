"""The BatchedEnv contract that every backend passes (docs/CONTRACTS.md, sim/types.py).

Runs on the built-in procedural simulator, and on the real habitat-sim over the same home
exported as a Habitat scene (``export-habitat``, configs/habitat_procedural.yaml). The habitat
half skips only where habitat-sim cannot be imported; CI installs it and fails such a skip
(tests/conftest.py, OBJNAV_REQUIRE_HABITAT).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from objnav_jax.categories import NUM_CATEGORIES
from objnav_jax.config import Config, load_config
from objnav_jax.eval.metrics import EpisodeMetrics
from objnav_jax.sim.episodes import read_episodes
from objnav_jax.sim.types import (
    ACTION_MOVE_FORWARD,
    ACTION_STOP,
    ACTION_TURN_LEFT,
    ACTION_TURN_RIGHT,
    Episode,
)

REPO = Path(__file__).resolve().parents[2]
NUM_ENVS = 2
SMALL = ["sim.width=64", "sim.height=48", f"sim.num_envs={NUM_ENVS}"]


def _procedural(tmp: Path) -> tuple[Config, list[Episode]]:
    pytest.importorskip("objnav_jax.sim.procedural.env", reason="the procedural simulator has not landed yet")
    from objnav_jax.sim.procedural.dataset import generate_dataset

    cfg = load_config(REPO / "configs" / "procedural.yaml", [*SMALL, f"sim.scenes_dir={tmp / 'scenes'}"])
    path = generate_dataset(cfg, 1, NUM_ENVS + 1, 7, tmp / "episodes.json.gz")
    return cfg, read_episodes(path)


def _habitat(tmp: Path) -> tuple[Config, list[Episode]]:
    pytest.importorskip("habitat_sim", reason="habitat-sim is not importable (make install-habitat HABITAT_WHEEL=...)")
    from objnav_jax.sim.habitat.export import export_habitat_dataset

    base = load_config(REPO / "configs" / "procedural.yaml")
    path = export_habitat_dataset(base, 1, NUM_ENVS + 1, 7, tmp / "homes", progress=False)
    cfg = load_config(REPO / "configs" / "habitat_procedural.yaml", [*SMALL, f"dataset.path={path}"])
    return cfg, read_episodes(path)


@pytest.fixture(scope="module", params=["procedural", "habitat"])
def backend(request, tmp_path_factory):
    tmp = tmp_path_factory.mktemp(request.param)
    cfg, episodes = (_procedural if request.param == "procedural" else _habitat)(tmp)
    from objnav_jax.sim import make_env

    env = make_env(cfg, NUM_ENVS)
    yield cfg, env, episodes
    env.close()


def _reset(env, episodes):
    env.reset_slots(list(range(NUM_ENVS)), episodes[:NUM_ENVS])


def _yaw(q: np.ndarray) -> float:
    """Heading about +y of a world [x, y, z, w] quaternion (0: looking along -z)."""
    x, y, z, w = (float(v) for v in q)
    return math.atan2(2 * (w * y + x * z), 1 - 2 * (y * y + x * x))


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def test_observation_shapes_dtypes_and_ranges(backend) -> None:
    cfg, env, episodes = backend
    _reset(env, episodes)
    obs = env.observe()
    h, w = cfg.sim.height, cfg.sim.width
    assert env.num_envs == NUM_ENVS
    assert obs.rgb.shape == (NUM_ENVS, h, w, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (NUM_ENVS, h, w) and obs.depth.dtype == np.float32
    assert obs.semantic.shape == (NUM_ENVS, h, w) and obs.semantic.dtype == np.int32
    assert obs.instance.shape == (NUM_ENVS, h, w) and obs.instance.dtype == np.int32
    assert obs.pose.shape == (NUM_ENVS, 3) and obs.pose.dtype == np.float32
    read = obs.depth[obs.depth != 0]  # 0: no reading (a hole in a habitat mesh)
    assert read.min() >= cfg.sim.min_depth_m and obs.depth.max() <= cfg.sim.max_depth_m
    assert obs.semantic.min() >= 0 and obs.semantic.max() <= NUM_CATEGORIES
    assert obs.instance.min() >= 0
    assert np.ptp(obs.depth) > 0  # the scene is rendered, not a constant image
    np.testing.assert_allclose(obs.pose, 0.0, atol=1e-4)


def test_reset_places_agent_at_the_start(backend) -> None:
    _, env, episodes = backend
    _reset(env, episodes)
    pos, rot = env.agent_positions(), env.agent_rotations()
    assert pos.shape == (NUM_ENVS, 3) and pos.dtype == np.float32
    assert rot.shape == (NUM_ENVS, 4) and rot.dtype == np.float32
    for i, ep in enumerate(episodes[:NUM_ENVS]):
        np.testing.assert_allclose(pos[i, [0, 2]], np.asarray(ep.start_position)[[0, 2]], atol=1e-3)
        assert abs(_wrap(_yaw(rot[i]) - _yaw(np.asarray(ep.start_rotation)))) < 1e-3
        assert np.linalg.norm(rot[i]) == pytest.approx(1.0, abs=1e-4)


def test_turns_rotate_in_place(backend) -> None:
    cfg, env, episodes = backend
    _reset(env, episodes)
    before = env.agent_positions()
    result = env.step(np.array([ACTION_TURN_LEFT, ACTION_TURN_RIGHT], np.int32))
    turn = math.radians(cfg.sim.turn_angle_deg)
    np.testing.assert_allclose(_wrap(result.observation.pose[:, 2] - [turn, -turn]), 0.0, atol=1e-4)
    after = env.agent_positions()
    np.testing.assert_allclose(after[:, [0, 2]], before[:, [0, 2]], atol=1e-4)
    # habitat-sim puts the agent on the navmesh at its first action: up to one voxel above the floor
    np.testing.assert_allclose(after[:, 1], before[:, 1], atol=cfg.sim.navmesh_cell_height_m + 1e-4)
    assert result.collided.dtype == np.bool_ and not result.collided.any()


def test_stop_changes_nothing(backend) -> None:
    _, env, episodes = backend
    _reset(env, episodes)
    before_obs, before_pos = env.observe(), env.agent_positions()
    result = env.step(np.full(NUM_ENVS, ACTION_STOP, np.int32))
    np.testing.assert_allclose(env.agent_positions(), before_pos, atol=1e-6)
    np.testing.assert_allclose(result.observation.depth, before_obs.depth, atol=1e-4)
    assert not result.collided.any()


def test_forward_moves_one_step_or_collides(backend) -> None:
    """No sliding: a free move_forward goes forward_step_m along the heading; a collision
    moves the agent less than that (habitat-sim stops at the wall, the built-in sim stays)."""
    cfg, env, episodes = backend
    _reset(env, episodes)
    step = cfg.sim.forward_step_m
    collisions = np.zeros(NUM_ENVS, np.int64)
    for _ in range(90):
        before, yaw = env.agent_positions().astype(np.float64), np.array([_yaw(q) for q in env.agent_rotations()])
        result = env.step(np.full(NUM_ENVS, ACTION_MOVE_FORWARD, np.int32))
        moved = env.agent_positions().astype(np.float64) - before
        horizontal = np.hypot(moved[:, 0], moved[:, 2])
        for i in range(NUM_ENVS):
            if result.collided[i]:
                collisions[i] += 1
                assert horizontal[i] < step - 1e-3
            else:
                assert horizontal[i] == pytest.approx(step, abs=1e-3)
                heading = np.array([-math.sin(yaw[i]), -math.cos(yaw[i])])  # (x, z) of -z rotated
                np.testing.assert_allclose(moved[i, [0, 2]] / step, heading, atol=1e-2)
        if (collisions > 0).all():
            break
    assert (collisions > 0).all(), "walking straight for 22 m never hit a wall"


def test_pose_follows_the_episode_frame(backend) -> None:
    _, env, episodes = backend
    _reset(env, episodes)
    for action in (ACTION_TURN_LEFT, ACTION_MOVE_FORWARD, ACTION_MOVE_FORWARD):
        env.step(np.full(NUM_ENVS, action, np.int32))
    pose, pos = env.observe().pose, env.agent_positions()
    for i, ep in enumerate(episodes[:NUM_ENVS]):
        d = pos[i] - np.asarray(ep.start_position)
        yaw0 = _yaw(np.asarray(ep.start_rotation))
        # episode x is the start's forward (-z rotated by yaw0), y its left
        fwd = np.array([-math.sin(yaw0), -math.cos(yaw0)])
        left = np.array([-math.cos(yaw0), math.sin(yaw0)])
        assert pose[i, 0] == pytest.approx(float(fwd @ d[[0, 2]]), abs=1e-3)
        assert pose[i, 1] == pytest.approx(float(left @ d[[0, 2]]), abs=1e-3)


def test_distances_and_metric_ranges(backend) -> None:
    cfg, env, episodes = backend
    _reset(env, episodes)
    d0, obj0 = env.distances_to_goal(), env.distances_to_objects()
    assert d0.shape == obj0.shape == (NUM_ENVS,) and d0.dtype == obj0.dtype == np.float32
    for i, ep in enumerate(episodes[:NUM_ENVS]):
        assert d0[i] == pytest.approx(ep.geodesic_distance, rel=0.1, abs=0.3)
        assert 0.0 <= obj0[i] < np.inf
    rng = np.random.default_rng(0)
    metrics = [EpisodeMetrics(30) for _ in range(NUM_ENVS)]
    for i, m in enumerate(metrics):
        m.reset(env.agent_positions()[i], float(d0[i]), float(obj0[i]))
    while not all(m.done for m in metrics):
        actions = rng.choice([ACTION_MOVE_FORWARD, ACTION_TURN_LEFT, ACTION_TURN_RIGHT], NUM_ENVS).astype(np.int32)
        env.step(actions)
        pos, d, obj = env.agent_positions(), env.distances_to_goal(), env.distances_to_objects()
        assert (d >= 0).all() and (obj >= 0).all()
        for i, m in enumerate(metrics):
            m.update(pos[i], float(d[i]), float(obj[i]), int(actions[i]))
    for m in metrics:
        r = m.result(cfg.eval.success_rule, cfg.eval.success_distance_m, cfg.eval.paper_success_distance_m)
        assert r["success"] == 0.0 and r["num_steps"] == 30  # never stopped
        assert 0.0 <= r["soft_spl"] <= 1.0 and r["path_length"] <= 30 * cfg.sim.forward_step_m + 1e-3


def test_resetting_one_slot_leaves_the_others(backend) -> None:
    _, env, episodes = backend
    _reset(env, episodes)
    env.step(np.array([ACTION_TURN_LEFT, ACTION_TURN_LEFT], np.int32))
    pose0, pos0 = env.observe().pose[0].copy(), env.agent_positions()[0].copy()
    env.reset_slots([1], [episodes[NUM_ENVS]])  # a third episode into slot 1
    np.testing.assert_allclose(env.observe().pose[0], pose0, atol=1e-5)
    np.testing.assert_allclose(env.agent_positions()[0], pos0, atol=1e-5)
    np.testing.assert_allclose(env.observe().pose[1], 0.0, atol=1e-4)
    start = np.asarray(episodes[NUM_ENVS].start_position)
    np.testing.assert_allclose(env.agent_positions()[1, [0, 2]], start[[0, 2]], atol=1e-3)


def test_slots_without_an_episode_ignore_actions(backend) -> None:
    cfg, _, episodes = backend
    from objnav_jax.sim import make_env

    env = make_env(cfg, NUM_ENVS)
    try:
        env.reset_slots([0], episodes[:1])
        result = env.step(np.array([ACTION_TURN_LEFT, ACTION_MOVE_FORWARD], np.int32))
        assert result.observation.rgb.shape[0] == NUM_ENVS and not result.collided[1]
        assert result.observation.pose[0, 2] == pytest.approx(math.radians(cfg.sim.turn_angle_deg), abs=1e-4)
    finally:
        env.close()
