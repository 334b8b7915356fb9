"""The oracle selector's frames and distances, against the procedural simulator itself."""

from __future__ import annotations

import numpy as np
import pytest

from objnav_jax.agent.selectors.oracle import LOOKUP_RADIUS_M, OracleSelector, map_cells_to_world
from objnav_jax.agent.selectors import FrontierInfo, SelectRequest
from objnav_jax.agent.map_config import map_spec
from objnav_jax.maps import pose_to_cell
from objnav_jax.sim import load_episodes
from objnav_jax.sim.procedural.env import ProceduralEnv
from objnav_jax.sim.types import ACTION_MOVE_FORWARD, ACTION_TURN_LEFT, ACTION_TURN_RIGHT
from tests.agent.small import small_config


@pytest.fixture(scope="module")
def walked():
    """A procedural env whose two slots took 25 random actions: (cfg, env, episodes)."""
    cfg = small_config("oracle")
    episodes = load_episodes(cfg)[:2]
    env = ProceduralEnv(cfg, 2)
    env.reset_slots([0, 1], episodes)
    rng = np.random.default_rng(0)
    for _ in range(25):
        env.step(rng.choice([ACTION_MOVE_FORWARD, ACTION_MOVE_FORWARD, ACTION_TURN_LEFT, ACTION_TURN_RIGHT], size=2))
    yield cfg, env, episodes
    env.close()


def test_map_cells_go_back_to_the_simulator_position(walked):
    cfg, env, episodes = walked
    spec = map_spec(cfg)
    cells = np.asarray(pose_to_cell(spec, env.observe().pose))
    for i, ep in enumerate(episodes):
        xz = map_cells_to_world(spec, ep, cells[i : i + 1])[0]
        np.testing.assert_allclose(xz, env.agent_positions()[i, [0, 2]], atol=1e-4)
    assert not np.allclose(env.agent_positions()[:, [0, 2]], [[e.start_position[0], e.start_position[2]] for e in episodes])


def test_goal_distance_of_the_agent_cell_is_the_metric_field(walked):
    cfg, env, episodes = walked
    spec = map_spec(cfg)
    cells = np.asarray(pose_to_cell(spec, env.observe().pose))
    truth = [env.ground_truth(i).distance_field for i in range(2)]
    oracle = OracleSelector(spec, lambda i: truth[i])
    true = env.distances_to_goal()
    for i in range(2):
        d = oracle.to_goal_m(episodes[i], truth[i], cells[i : i + 1])[0]
        # the least value within LOOKUP_RADIUS_M: at most the true one, and not much less
        assert true[i] - LOOKUP_RADIUS_M * np.sqrt(2) - 0.05 <= d <= true[i] + 1e-5


def test_oracle_takes_the_frontier_of_least_total_path(walked):
    cfg, env, episodes = walked
    spec = map_spec(cfg)
    here = np.asarray(pose_to_cell(spec, env.observe().pose))[0]
    truth = env.ground_truth(0).distance_field
    oracle = OracleSelector(spec, lambda i: truth)
    offsets = np.array([[0, 20], [0, -20], [20, 0], [-20, 0]], np.float32)  # 1 m each way
    points = here + offsets
    to_goal = oracle.to_goal_m(episodes[0], truth, points)
    dist = np.array([1.0, 1.0, 1.0, 9.0], np.float32)
    valid = np.ones(4, bool)
    info = FrontierInfo(points, valid, dist, np.zeros(4, np.float32), np.zeros((4, 16), bool))
    (choice,) = oracle.choose([SelectRequest(0, episodes[0].object_category, info, episode=episodes[0])])
    assert choice.index == int(np.argmin(dist + to_goal))
    none = oracle.choose([SelectRequest(0, "bed", info._replace(valid=np.zeros(4, bool)), episode=episodes[0])])
    assert none[0].index is None
