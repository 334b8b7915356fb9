"""objnav_jax.maps._planning against scikit-fmm (SemExp's FMMPlanner set-up) and OpenCV."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import chex
import cv2
import jax
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from objnav_jax.agent.map_config import planner_params
from objnav_jax.config import Config
from objnav_jax.maps import (
    MapInputError,
    PlannerParams,
    batched_geodesic_distance,
    dilate,
    geodesic_distance,
    mark_collision,
    next_action,
    traversible_from_masks,
)
from objnav_jax.maps._planning import disk_offsets  # the kernel, checked against skimage's disk
from objnav_jax.sim.types import ACTION_MOVE_FORWARD, ACTION_STOP, ACTION_TURN_LEFT, ACTION_TURN_RIGHT
from tests.maps.synthetic_maps import apartment, maze, open_map, random_goal

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
from reference_planning import geodesic_skfmm

_geo = jax.jit(geodesic_distance, static_argnames=("max_rounds", "unroll"))
_SHAPE = (150, 170)  # not square: both skew layouts differ


def assert_matches_skfmm(trav, goal):
    """Equal to scikit-fmm order=1 within 1e-3 relative, the same reachable set as order=1 and 2.

    (The first-order field is not within 2% + 1 cell of order=2 everywhere: it overestimates
    distances along diagonals near point goals by up to ~5%; docs/maps-planning.md.)"""
    ours = np.asarray(_geo(trav, goal))
    ref1 = geodesic_skfmm(trav, goal, order=1)
    ref2 = geodesic_skfmm(trav, goal, order=2)
    reach = np.isfinite(ref1)
    np.testing.assert_array_equal(np.isfinite(ours), reach)
    np.testing.assert_array_equal(np.isfinite(ref2), reach)
    np.testing.assert_allclose(ours[reach], ref1[reach], rtol=1e-3, atol=1e-4)
    assert np.all(ours[goal] == 0.0)
    return ours


@pytest.mark.parametrize("kind", ["apartment", "maze", "open"])
@pytest.mark.parametrize("seed", [0, 1])
def test_geodesic_equals_skfmm_on_synthetic_maps(kind, seed):
    rng = np.random.default_rng(seed)
    n, m = _SHAPE
    trav = {"apartment": lambda: apartment(rng, n, m, min_room=30, door=10, furniture=6),
            "maze": lambda: maze(rng, n, m, corridor=8, wall=3),
            "open": lambda: open_map(rng, n, m, obstacles=15)}[kind]()
    goal = random_goal(rng, trav, radius=int(rng.integers(0, 3)))
    ours = assert_matches_skfmm(trav, goal)
    assert np.isfinite(ours).sum() > 0.3 * trav.sum()


def test_geodesic_full_size_apartment():
    rng = np.random.default_rng(3)
    trav = apartment(rng)
    assert_matches_skfmm(trav, random_goal(rng, trav, radius=2))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), density=st.floats(0.0, 0.45), goals=st.integers(1, 4))
def test_geodesic_random_grids_equal_skfmm(seed, density, goals):
    """Random obstacles, goals anywhere (also on obstacles: they are sources all the same)."""
    rng = np.random.default_rng(seed)
    trav = rng.random((40, 33)) >= density
    goal = np.zeros_like(trav)
    goal[rng.integers(0, 40, goals), rng.integers(0, 33, goals)] = True
    assert_matches_skfmm(trav, goal)


def test_geodesic_no_goal_and_walled_off_goal():
    trav = np.ones((40, 33), bool)
    assert np.isinf(np.asarray(_geo(trav, np.zeros_like(trav)))).all()
    trav[10:13, 10:13] = False
    goal = np.zeros_like(trav)
    goal[11, 11] = True  # an obstacle cell enclosed by obstacles: only itself
    ours = np.asarray(_geo(trav, goal))
    assert ours[11, 11] == 0.0 and np.isinf(np.delete(ours.reshape(-1), 11 * 33 + 11)).all()


def test_geodesic_round_cap_gives_upper_bound():
    rng = np.random.default_rng(5)
    trav = maze(rng, *_SHAPE, corridor=8, wall=3)
    goal = random_goal(rng, trav)
    exact = np.asarray(_geo(trav, goal))
    capped = np.asarray(_geo(trav, goal, max_rounds=1))
    assert np.all(capped >= exact) and np.any(capped > exact)


def test_geodesic_jit_eager_vmap_loop_no_retrace():
    rng = np.random.default_rng(2)
    trav = np.stack([open_map(rng, 40, 33, obstacles=6) for _ in range(3)])
    goal = np.stack([random_goal(rng, t) for t in trav])
    eager = geodesic_distance(trav[0], goal[0])
    np.testing.assert_array_equal(np.asarray(eager), np.asarray(_geo(trav[0], goal[0])))
    counted = jax.jit(chex.assert_max_traces(geodesic_distance, n=1))
    batched = np.asarray(jax.jit(jax.vmap(geodesic_distance))(trav, goal))
    for b in range(3):
        np.testing.assert_array_equal(batched[b], np.asarray(counted(trav[b], goal[b])))
    np.testing.assert_array_equal(np.asarray(jax.jit(batched_geodesic_distance)(trav, goal)), batched)
    with pytest.raises(MapInputError):
        geodesic_distance(trav[0], goal[0][:-1])


@pytest.mark.parametrize("radius", [0, 1, 2, 4, 7])
def test_dilate_equals_cv2(radius):
    mask = np.random.default_rng(radius).random((45, 38)) > 0.97
    kernel = np.zeros((2 * radius + 1, 2 * radius + 1), np.uint8)
    for dr, dc in disk_offsets(radius):
        kernel[dr + radius, dc + radius] = 1
    ref = cv2.dilate(mask.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    np.testing.assert_array_equal(np.asarray(dilate(mask, radius_cells=radius)), ref.astype(bool))


def test_traversible_flags():
    obstacle = np.zeros((20, 20), bool)
    obstacle[10, 10] = True
    explored = np.zeros_like(obstacle)
    explored[:, :12] = True
    agent = np.zeros_like(obstacle)
    agent[10, 9] = True  # inside the dilated obstacle: still traversible
    t = np.asarray(traversible_from_masks(obstacle, explored, agent, dilation_cells=2))
    assert t[10, 9] and not t[10, 11] and not t[8, 10] and t[7, 10] and t[0, 19]
    t = np.asarray(traversible_from_masks(obstacle, explored, agent, dilation_cells=2, unexplored_traversible=False))
    assert not t[0, 19] and t[0, 0] and t[10, 9]


def pose_of_cell(row, col, theta, shape, res):
    """Episode-frame pose of the float cell (row, col)."""
    n, m = shape
    return np.array([(col - m // 2) * res, (n // 2 - row) * res, theta], np.float32)


def test_next_action_turns_towards_goal_and_stops():
    params = PlannerParams(resolution_m=0.05, step_cells=5, turn_angle_deg=30.0, stop_radius_cells=2.0)
    trav = np.ones((60, 60), bool)
    goal = np.zeros_like(trav)
    goal[30, 55] = True  # to the right of the agent: +x
    dist = _geo(trav, goal)
    act = jax.jit(next_action, static_argnames="params")
    cases = {0.0: ACTION_MOVE_FORWARD, math.pi / 2: ACTION_TURN_RIGHT, -math.pi / 2: ACTION_TURN_LEFT,
             math.radians(14): ACTION_MOVE_FORWARD, math.radians(-20): ACTION_TURN_LEFT}
    for theta, want in cases.items():
        assert int(act(dist, pose_of_cell(30.5, 30.5, theta, (60, 60), 0.05), params=params)) == want, theta
    assert int(act(dist, pose_of_cell(30.5, 54.5, 1.0, (60, 60), 0.05), params=params)) == ACTION_STOP


def simulate(trav_true, goal, start, theta, params, steps=400):
    """Drive next_action on a grid world: forward moves step_cells along the heading unless the
    target cell is blocked (then mark_collision); returns the final (row, col) and action."""
    n, m = trav_true.shape
    blocked = np.zeros_like(trav_true)
    row, col = start
    act_fn = jax.jit(next_action, static_argnames="params")
    mark_fn = jax.jit(mark_collision, static_argnames="params")
    for _ in range(steps):
        dist = _geo(trav_true & ~blocked, goal)
        pose = pose_of_cell(row, col, theta, (n, m), params.resolution_m)
        action = int(act_fn(dist, pose, params=params))
        if action == ACTION_STOP:
            return (row, col), action
        if action == ACTION_TURN_LEFT:
            theta += math.radians(params.turn_angle_deg)
        elif action == ACTION_TURN_RIGHT:
            theta -= math.radians(params.turn_angle_deg)
        else:
            nr = row - params.step_cells * math.sin(theta)
            nc = col + params.step_cells * math.cos(theta)
            path = [(row + (nr - row) * t, col + (nc - col) * t) for t in np.linspace(0, 1, 12)]
            if all(0 <= r < n and 0 <= c < m and trav_true[int(r), int(c)] for r, c in path):
                row, col = nr, nc
            else:
                blocked = np.asarray(mark_fn(blocked, pose, params=params))
    return (row, col), action


def test_agent_reaches_goal_through_doors():
    rng = np.random.default_rng(11)
    trav = apartment(rng, *_SHAPE, min_room=30, door=12, furniture=0)
    free = np.asarray(traversible_from_masks(~trav, trav, np.zeros_like(trav), dilation_cells=2))
    cells = np.argwhere(free)
    start = cells[0] + 0.5
    goal = np.zeros_like(trav)
    goal[tuple(cells[-1])] = True
    params = PlannerParams(step_cells=5, stop_radius_cells=4.0)
    (row, col), action = simulate(free, goal, tuple(start), 0.0, params)
    assert action == ACTION_STOP
    assert math.hypot(row - cells[-1][0], col - cells[-1][1]) <= 4.0 + 5


def test_mark_collision_patch_in_front():
    params = PlannerParams(collision_ahead_cells=3, collision_length_cells=2, collision_width_cells=3)
    assert planner_params(Config()).collision_length_cells == 5
    blocked = np.zeros((20, 20), bool)
    up = np.asarray(mark_collision(blocked, pose_of_cell(10.5, 10.5, math.pi / 2, (20, 20), 0.05), params=params))
    np.testing.assert_array_equal(np.argwhere(up), [[6, 9], [6, 10], [6, 11], [7, 9], [7, 10], [7, 11]])
    edge = np.asarray(mark_collision(blocked, pose_of_cell(0.5, 0.5, math.pi / 2, (20, 20), 0.05), params=params))
    assert not edge.any()  # all in front lies outside the map


def test_geodesic_within_1e3_cells_of_skfmm_order1_on_apartments():
    """The fixed-point sweeps (issue 28) keep the rounding of hundreds of updates along a path
    below 1e-3 cells on 600 x 600 apartments (float32 sweeps reached 2-3e-3): the maps of
    scripts/bench_maps.py's geodesic_apartment op at batch 8 (seed 8)."""
    rng = np.random.default_rng(8)
    trav = [apartment(rng) for _ in range(8)]
    goal = [random_goal(rng, t, radius=2) for t in trav]
    worst = 0.0
    for t, g in zip(trav, goal, strict=True):
        ours = np.asarray(_geo(t, g))
        ref = geodesic_skfmm(t, g, order=1)
        reach = np.isfinite(ref)
        np.testing.assert_array_equal(np.isfinite(ours), reach)
        worst = max(worst, float(np.abs(ours[reach] - ref[reach]).max()))
    assert worst <= 1e-3, worst


def test_geodesic_long_path_falls_back_to_float32():
    """A serpentine corridor longer than the fixed point's range (16384 cells): solved again in
    float32, still equal to scikit-fmm (and finite to its far end)."""
    trav = np.ones((201, 201), bool)
    trav[1::2, :] = False  # walls on odd rows, with a gap at alternating ends
    trav[1::4, -1] = True
    trav[3::4, 0] = True
    goal = np.zeros_like(trav)
    goal[0, 0] = True
    ours = assert_matches_skfmm(trav, goal)
    assert ours[-1, -1] > 16384 and np.isfinite(ours).sum() == trav.sum()
    # in a batch (one map after another on a CPU) the fallback is the whole batch's: the other
    # map comes in float32 too
    short = np.ones_like(trav)
    batched = np.asarray(jax.jit(batched_geodesic_distance)(np.stack([short, trav]), np.stack([goal, goal])))
    np.testing.assert_array_equal(batched[1], ours)
    np.testing.assert_allclose(batched[0], np.asarray(_geo(short, goal)), rtol=0, atol=1e-3)


def test_geodesic_fixed_point_update_matches_float():
    """The fixed-point row update against the float64 formula: within one unit (2^-16 cells),
    a one-sided update (neighbours a cell or more apart) adds exactly one cell, walls (-1) stay
    and read as +inf to their neighbours."""
    from objnav_jax.maps._geodesic import _BIG_FIXED, _FIXED_ONE, _relax_fixed

    rng = np.random.default_rng(0)
    n = 4096
    ax = rng.integers(0, 20000 * _FIXED_ONE, n)
    ay = (ax + rng.integers(-2 * _FIXED_ONE, 2 * _FIXED_ONE, n)).clip(0)
    ax[:64], ay[:64] = -1, 5 * _FIXED_ONE  # one neighbour a wall: 6 cells
    # even lanes i see ax[i] at prev[i + 1] and ay[i] at nxt[i + 2]; the rest are walls (-1)
    win = np.full((1, 3, n + 2), -1, np.int64)
    even = np.arange(0, n, 2)
    win[0, 0, even + 1] = ax[even]
    win[0, 2, even + 2] = ay[even]
    win[0, 1, 1:-1] = _BIG_FIXED
    win[0, 1, 1::64] = -1  # walls stay
    got = np.asarray(_relax_fixed(win.astype(np.int32)))[0].astype(np.int64)
    walls = np.zeros(n, bool)
    walls[::64] = True
    assert np.all(got[walls] == -1)
    a = np.minimum(np.where(ax < 0, 2**32, ax), ay).astype(np.float64)
    b = np.maximum(np.where(ax < 0, 2**32, ax), ay).astype(np.float64)
    d = np.minimum(b - a, _FIXED_ONE) / _FIXED_ONE
    want = a + 0.5 * (d + np.sqrt(2.0 - d * d)) * _FIXED_ONE
    check = np.zeros(n, bool)
    check[even] = True
    check &= ~walls
    assert np.abs(got[check] - want[check]).max() <= 1.0
    far = check & ((b - a) >= _FIXED_ONE)
    np.testing.assert_array_equal(got[far], a[far].astype(np.int64) + _FIXED_ONE)
    assert np.all(got[check][:20] >= 0) and np.all(got[even[:32]][~walls[even[:32]]] == 6 * _FIXED_ONE)


def test_geodesic_non_square_and_thin_maps_equal_skfmm():
    """Shapes where the padded column and both layouts matter (formerly checked bit for bit
    against the solver before issue 28, tests/maps/before_kernels.py, whose float32 rounding
    this solver no longer shares)."""
    rng = np.random.default_rng(28)
    for shape in [(150, 170), (170, 150), (64, 40), (3, 40), (40, 3), (2, 2), (1, 7)]:
        trav = rng.random(shape) > 0.2
        goal = random_goal(rng, trav, radius=int(rng.integers(0, 3)))
        assert_matches_skfmm(trav, goal)
