"""objnav_jax.agent.navigation: the coarse, cropped planning grid and following its field.

Each op is checked against an independent reference: the planning grid and goal masks of
``plan_field`` rebuilt with NumPy / SciPy on the whole (zero-padded) fine map and cropped, the
field against scikit-fmm (scripts/reference_planning.py, SemExp's FMMPlanner set-up), the
field lookup against a brute-force window minimum, the pose frame of ``follow`` against
``maps.pose_to_cell``; and behaviour: following a field through a synthetic apartment reaches
the goal without touching a wall, and the edge cases (goal unreachable, agent at the goal,
agent wedged against a wall, crops at the map border).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import ndimage

from objnav_jax.agent.map_config import map_spec
from objnav_jax.agent.navigation import (
    AGENT_FREE_CELLS,
    GOAL_AGENT,
    GOAL_POINT,
    GOAL_TARGET,
    NavParams,
    field_at,
    follow,
    plan_field,
)
from objnav_jax.config import load_config
from objnav_jax.maps import MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT, cell_to_pose_xy, pose_to_cell
from tests.maps.synthetic_maps import apartment

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
from reference_planning import geodesic_skfmm

CFG = load_config(None, ["map.size_cells=160"])  # 8 m x 8 m of 5 cm cells: coarse 80 x 80, crops 64 and 80
SPEC = map_spec(CFG)
NAV = NavParams.from_config(CFG)
N = SPEC.rows
S = NAV.scale

_plan = jax.jit(plan_field, static_argnums=(0, 1))
_field_at = jax.jit(field_at, static_argnums=(0, 4))
_follow = jax.jit(follow, static_argnums=(0, 4))


def _disk(r: int) -> np.ndarray:
    """skimage.morphology.disk(r): the offsets with dr^2 + dc^2 <= r^2."""
    d = np.arange(-r, r + 1)
    return d[:, None] ** 2 + d[None, :] ** 2 <= r * r


def reference_grid(nav, size, obstacle, current, target, origin, kind, goal, agent_cell):
    """(traversible, goal mask) bool [size, size] of the crop, built on the whole fine map with
    a zero border (outside the map counts as free, as plan_field's padded crops) and cropped:
    obstacles dilated by the disk of ``dilation_cells``, the agent's cells free; a coarse cell
    is traversible when all its fine cells are, or when its centre is within AGENT_FREE_CELLS
    (each axis) of the agent; goal: the goal_radius disk around ``goal`` (GOAL_POINT), the
    target cells grown by dilation + 1 4-neighbour steps through non-obstacle cells and pooled
    with any (GOAL_TARGET), or the agent's free square (GOAL_AGENT)."""
    s, d = nav.scale, nav.dilation_cells
    p = d + 8
    obstacle, current, target = (np.pad(np.asarray(x, bool), p) for x in (obstacle, current, target))
    free = ~ndimage.binary_dilation(obstacle, structure=_disk(d)) | current
    grown = ndimage.binary_dilation(target, structure=ndimage.generate_binary_structure(2, 1), iterations=d + 1,
                                    mask=~obstacle | target)
    r0, c0 = (np.asarray(origin) * s + p).tolist()
    side = size * s

    def pooled(x, how):
        return how(x[r0:r0 + side, c0:c0 + side].reshape(size, s, size, s), axis=(1, 3))

    centre = np.arange(size) + 0.5
    a = np.asarray(agent_cell, np.float64) / s - np.asarray(origin)
    near = (np.abs(centre[:, None] - a[0]) <= AGENT_FREE_CELLS) & (np.abs(centre[None, :] - a[1]) <= AGENT_FREE_CELLS)
    trav = pooled(free, np.all) | near
    g = np.asarray(goal, np.float64) / s - np.asarray(origin)
    disk = (centre[:, None] - g[0]) ** 2 + (centre[None, :] - g[1]) ** 2 <= nav.goal_radius**2
    goal_mask = {GOAL_POINT: disk, GOAL_TARGET: pooled(grown, np.any), GOAL_AGENT: near}[kind]
    return trav, goal_mask


def plan(obstacle, target, agent_cell, goal, kind, size=None, origin=None, current=None):
    """plan_field on the crop the agent would choose (or the given one) -> (field, size, origin)."""
    agent_cell = np.asarray(agent_cell, np.float32)
    goal = np.asarray(goal, np.float32)
    if current is None:  # the CURRENT channel: the agent's cells
        current = np.zeros((N, N), bool)
        r, c = np.floor(agent_cell).astype(int)
        current[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2] = True
    lo = np.floor(np.minimum(agent_cell, goal) / S).astype(int)
    hi = np.floor(np.maximum(agent_cell, goal) / S).astype(int)
    size = NAV.choose_size(lo, hi) if size is None else size
    origin = np.asarray(NAV.crop_origin(lo, hi, size) if origin is None else origin, np.int32)
    field = _plan(NAV, size, jnp.asarray(obstacle), jnp.asarray(current), jnp.asarray(target), jnp.asarray(origin),
                  jnp.int32(kind), jnp.asarray(goal), jnp.asarray(agent_cell))
    return np.asarray(field), size, origin, current


def assert_field_matches_reference(field, size, origin, current, obstacle, target, agent_cell, goal, kind):
    trav, goal_mask = reference_grid(NAV, size, obstacle, current, target, origin, kind, goal, agent_cell)
    assert field.shape == (NAV.max_size, NAV.max_size)
    assert np.all(np.isinf(field[size:, :])) and np.all(np.isinf(field[:, size:]))  # padding beyond the crop
    ours = field[:size, :size]
    ref = geodesic_skfmm(trav, goal_mask)
    reach = np.isfinite(ref)
    np.testing.assert_array_equal(np.isfinite(ours), reach)
    np.testing.assert_array_equal(ours == 0.0, goal_mask)
    np.testing.assert_allclose(ours[reach], ref[reach], rtol=1e-3, atol=1e-4)
    return trav, goal_mask


def free_cell(rng, free, away_from=None, min_dist=0.0):
    cells = np.argwhere(free)
    if away_from is not None:
        cells = cells[np.hypot(*(cells - np.asarray(away_from)).T) >= min_dist]
    return cells[int(rng.integers(len(cells)))].astype(np.float32) + 0.5


def home(seed: int) -> np.ndarray:
    """bool [N, N] obstacle map of a small synthetic apartment."""
    rng = np.random.default_rng(seed)
    return ~apartment(rng, N, N, min_room=44, wall=3, door=16, furniture=5)


def roomy(obstacle: np.ndarray, radius: int = 5) -> np.ndarray:
    return ~ndimage.binary_dilation(obstacle, structure=_disk(radius), border_value=1)


# ----------------------------------------------------------------------------- static sizes


def test_params_from_config():
    """The documented derivations (docs/agent-eval.md): 10 cm coarse cells, the dilation
    floored to whole fine cells, crop sizes below the map then the whole coarse map."""
    full = NavParams.from_config(load_config(None, []))
    assert (full.scale, full.coarse_shape, full.sizes) == (2, (300, 300), (64, 96, 128, 192, 300))
    assert full.dilation_cells == 4  # 0.2 m
    assert NavParams.from_config(load_config(None, ["agent.planner_dilation_m=0.18"])).dilation_cells == 3
    assert full.planner.resolution_m == pytest.approx(0.1)
    assert full.planner.step_cells == 3  # ceil(0.25 m / 0.1 m)
    assert full.planner.stop_radius_cells == 0.0  # STOP is the agent's decision
    assert full.goal_radius == max(1, round(0.5 / 0.1 / 2))
    assert NAV.sizes == (64, 80) and NAV.max_size == 80


@pytest.mark.parametrize(
    "lo, hi, size",
    [((10, 10), (20, 20), 64), ((0, 0), (55, 3), 64), ((0, 0), (56, 3), 80), ((5, 70), (6, 79), 64),
     ((0, 0), (79, 79), 80), ((40, 40), (40, 40), 64)],
)
def test_crop_covers_the_box_inside_the_map(lo, hi, size):
    """The smallest size holding [lo, hi] plus 8 cells; the crop holds the box and lies in the map."""
    assert NAV.choose_size(lo, hi) == size
    o = NAV.crop_origin(lo, hi, size)
    for k in range(2):
        assert 0 <= o[k] <= NAV.coarse_shape[k] - size
        assert o[k] <= lo[k] and hi[k] < o[k] + size


def test_crop_is_centred_away_from_the_border():
    rng = np.random.default_rng(0)
    nav = NavParams.from_config(load_config(None, []))
    for _ in range(200):
        lo = rng.integers(0, 280, size=2)
        hi = lo + rng.integers(0, 150, size=2)
        hi = np.minimum(hi, 299)
        size = nav.choose_size(lo, hi)
        need = max(hi - lo) + 1 + 8
        assert size == min([x for x in nav.sizes if x >= need], default=300)
        o = np.asarray(nav.crop_origin(lo, hi, size))
        assert np.all(o >= 0) and np.all(o + size <= 300)
        assert np.all(o <= lo) and np.all(hi < o + size)
        centre = (lo + hi) // 2
        interior = (centre - size // 2 >= 0) & (centre - size // 2 + size <= 300)
        np.testing.assert_array_equal(o[interior], (centre - size // 2)[interior])


# ----------------------------------------------------------------------------- plan_field


@pytest.mark.parametrize("seed", [1, 3])  # homes whose rooms all connect on the coarse grid (not 0 or 2)
def test_point_goal_field_equals_reference(seed):
    obstacle = home(seed)
    rng = np.random.default_rng(seed)
    ok = roomy(obstacle)
    agent = free_cell(rng, ok)
    goal = free_cell(rng, ok, away_from=agent, min_dist=60)
    field, size, origin, current = plan(obstacle, np.zeros_like(obstacle), agent, goal, GOAL_POINT)
    trav, _ = assert_field_matches_reference(field, size, origin, current, obstacle, np.zeros_like(obstacle), agent,
                                             goal, GOAL_POINT)
    assert not trav.all() and np.isfinite(_field_at(NAV, field, origin, agent, 0))


def test_target_goal_grows_through_free_space_only():
    """A target standing against a wall: its goal zone reaches the free floor around it, never
    the other side of the wall (the agent would stop behind it)."""
    obstacle = np.zeros((N, N), bool)
    obstacle[:, 100:102] = True  # a wall, 0.1 m thick, with a door near the bottom
    obstacle[140:158, 100:102] = False
    target = np.zeros((N, N), bool)
    target[60:70, 92:100] = True  # a cabinet flush against the wall's left side
    obstacle |= target
    agent = np.array([40.5, 130.5], np.float32)  # beyond the wall
    field, size, origin, current = plan(obstacle, target, agent, agent, GOAL_TARGET, size=80, origin=(0, 0))
    _, goal_mask = assert_field_matches_reference(field, size, origin, current, obstacle, target, agent, agent,
                                                  GOAL_TARGET)
    zone = np.argwhere(goal_mask)
    assert zone[:, 1].max() < 100 // S  # only left of the wall ...
    assert zone[:, 1].min() <= 92 // S - NAV.dilation_cells // S  # ... and out onto the floor in front of it
    right = field[30:40, 54:58]  # beyond the wall's dilation
    assert np.all(np.isfinite(right)) and right.min() > 20  # around through the door, 2 m and more


def test_agent_field_and_crop_at_the_map_border():
    """The crop clipped into the map's corner: obstacles just outside the crop still dilate into
    it, outside the map counts as free, and the GOAL_AGENT field is the distance from the agent."""
    obstacle = home(2)
    rng = np.random.default_rng(2)
    ok = roomy(obstacle)
    ok[:, :100] = False
    ok[:100, :] = False
    agent = free_cell(rng, ok)  # near the bottom right corner
    obstacle[:, 2 * 16 - 2] = True  # a wall two fine cells outside the crop's left edge
    lo = hi = np.floor(agent / S).astype(int)
    origin = NAV.crop_origin(lo, hi, 64)
    assert origin == (16, 16)
    field, size, origin, current = plan(obstacle, np.zeros_like(obstacle), agent, agent, GOAL_AGENT, size=64,
                                        origin=origin)
    trav, _ = assert_field_matches_reference(field, size, origin, current, obstacle, np.zeros_like(obstacle),
                                             agent, agent, GOAL_AGENT)
    assert not trav[:, 0].any()  # the wall outside the crop, dilated by 4 fine cells, covers its first column
    assert _field_at(NAV, field, np.asarray(origin), agent, 0) == 0.0
    # the whole map as one crop: the map's edge is free (a zero border), like any unexplored cell
    open_floor = np.zeros((N, N), bool)
    field, size, origin, current = plan(open_floor, open_floor, agent, (0.5, 0.5), GOAL_POINT, size=80, origin=(0, 0))
    trav, _ = assert_field_matches_reference(field, size, origin, current, open_floor, open_floor, agent, (0.5, 0.5),
                                             GOAL_POINT)
    assert trav.all() and field[0, 0] == 0.0


def test_unreachable_goal():
    """A goal walled in: +inf at the agent, and follow turns in place (no way on)."""
    obstacle = np.zeros((N, N), bool)
    obstacle[20:60, 20:60] = True
    obstacle[26:54, 26:54] = False  # a closed box, walls 0.3 m thick
    agent = np.array([120.5, 120.5], np.float32)
    goal = np.array([40.5, 40.5], np.float32)
    field, size, origin, current = plan(obstacle, np.zeros_like(obstacle), agent, goal, GOAL_POINT)
    assert_field_matches_reference(field, size, origin, current, obstacle, np.zeros_like(obstacle), agent, goal,
                                   GOAL_POINT)
    assert np.isinf(_field_at(NAV, field, origin, agent, 0))
    assert np.isfinite(field[32 // S - origin[0], 32 // S - origin[1]])  # the goal's own room is reachable
    pose = jnp.asarray([*np.asarray(cell_to_pose_xy(SPEC, agent)), 0.3], jnp.float32)
    assert int(_follow(NAV, field, origin, pose, (N, N))) == TURN_LEFT


def test_agent_at_goal_stops():
    obstacle = home(1)
    agent = free_cell(np.random.default_rng(5), roomy(obstacle))
    field, _, origin, _ = plan(obstacle, np.zeros_like(obstacle), agent, agent, GOAL_POINT)
    assert _field_at(NAV, field, origin, agent, 0) == 0.0
    for yaw in (0.0, 2.0, -2.5):
        pose = jnp.asarray([*np.asarray(cell_to_pose_xy(SPEC, agent)), yaw], jnp.float32)
        assert int(_follow(NAV, field, origin, pose, (N, N))) == STOP


def test_agent_wedged_against_a_wall_can_leave():
    """The agent's cell inside the dilated obstacles (after a collision, in a tight spot): its
    neighbourhood stays traversible, so the field reaches it and leads out."""
    obstacle = np.zeros((N, N), bool)
    obstacle[:, 80:83] = True  # a wall; the agent stands 0.15 m left of it
    agent = np.array([81.0, 77.0], np.float32)  # a coarse cell's centre: the free square's edges fall on cell centres
    goal = np.array([80.5, 30.5], np.float32)
    current = np.zeros((N, N), bool)  # CURRENT not set: only the AGENT_FREE_CELLS rule frees it
    field, size, origin, _ = plan(obstacle, np.zeros_like(obstacle), agent, goal, GOAL_POINT, current=current)
    assert_field_matches_reference(field, size, origin, current, obstacle, np.zeros_like(obstacle), agent, goal,
                                   GOAL_POINT)
    assert np.isfinite(_field_at(NAV, field, origin, agent, 0))
    pose = jnp.asarray([*np.asarray(cell_to_pose_xy(SPEC, agent)), math.pi], jnp.float32)  # facing away from the wall
    assert int(_follow(NAV, field, origin, pose, (N, N))) == MOVE_FORWARD


def test_current_cells_are_traversible():
    """The CURRENT cells (the agent's own) are free even inside the dilated obstacles."""
    obstacle = np.zeros((N, N), bool)
    obstacle[:, 80:83] = True
    current = np.zeros((N, N), bool)
    current[40:48, 70:80] = True  # reaching into the wall's dilation, away from the agent
    agent = np.array([120.5, 40.5], np.float32)
    field, size, origin, _ = plan(obstacle, np.zeros_like(obstacle), agent, agent, GOAL_AGENT, size=80, origin=(0, 0),
                                  current=current)
    trav, _ = assert_field_matches_reference(field, size, origin, current, obstacle, np.zeros_like(obstacle), agent,
                                             agent, GOAL_AGENT)
    assert trav[20:24, 38:40].all() and not trav[30, 38:40].any()


# ----------------------------------------------------------------------------- field_at


def test_field_at_is_the_window_minimum():
    rng = np.random.default_rng(3)
    m = NAV.max_size
    field = rng.uniform(0.0, 50.0, size=(m, m)).astype(np.float32)
    field[rng.random((m, m)) < 0.3] = np.inf
    origin = np.array([7, 3], np.int32)
    for radius in (0, 1, 2):
        for _ in range(60):
            cell = rng.uniform(-10.0, (m + 10) * S + 20.0, size=2).astype(np.float32)  # fine (row, col)
            c = np.floor(cell / S).astype(int) - origin
            rows = [r for r in range(c[0] - radius, c[0] + radius + 1) if 0 <= r < m]
            cols = [k for k in range(c[1] - radius, c[1] + radius + 1) if 0 <= k < m]
            ref = field[np.ix_(rows, cols)].min() if rows and cols else np.inf
            got = float(_field_at(NAV, jnp.asarray(field), jnp.asarray(origin), jnp.asarray(cell), radius))
            assert got == ref, (radius, cell, c)


# ----------------------------------------------------------------------------- follow


def test_follow_reads_the_field_at_the_agents_cell():
    """follow's crop frame against maps.pose_to_cell: a field that is 0 only at the coarse cell
    holding the agent gives STOP (any pose in the crop); with the agent at a cell centre and
    heading along an axis or a diagonal, 0 two cells ahead gives MOVE_FORWARD, to its left
    TURN_LEFT, to its right TURN_RIGHT."""
    rng = np.random.default_rng(4)
    m = NAV.max_size
    rows, cols = np.ogrid[:m, :m]

    def action(origin, pose, zero_at):
        field = np.where((rows == zero_at[0]) & (cols == zero_at[1]), 0.0, 3.0).astype(np.float32)
        return int(_follow(NAV, jnp.asarray(field), jnp.asarray(origin, jnp.int32), jnp.asarray(pose), (N, N)))

    for k in range(48):
        origin = rng.integers(0, NAV.coarse_shape[0] - 64 + 1, size=2)
        cell = origin * S + rng.uniform(8, 64 * S - 8, size=2)  # fine (row, col), inside the crop
        if k % 2:  # a coarse cell's centre, heading a multiple of 45 degrees
            cell = (np.floor(cell / S) + 0.5) * S
            yaw = math.pi / 4 * int(rng.integers(8)) - math.pi
        else:
            yaw = float(rng.uniform(-math.pi, math.pi))
        pose = np.array([*np.asarray(cell_to_pose_xy(SPEC, cell.astype(np.float32))), yaw], np.float32)
        coarse = np.floor(np.asarray(pose_to_cell(SPEC, pose)) / S).astype(int) - origin
        assert action(origin, pose, coarse) == STOP
        if k % 2:
            forward = np.array([-math.sin(yaw), math.cos(yaw)])  # (d_row, d_col) of the heading
            ahead = np.round(2 * forward / np.abs(forward).max()).astype(int)
            left = np.array([-ahead[1], ahead[0]])  # 90 degrees counter-clockwise seen from above
            assert action(origin, pose, coarse + ahead) == MOVE_FORWARD
            assert action(origin, pose, coarse + left) == TURN_LEFT
            assert action(origin, pose, coarse - left) == TURN_RIGHT


@pytest.mark.parametrize("seed", [1, 3])
def test_following_the_field_reaches_the_goal_without_touching_walls(seed):
    """Closed loop on a synthetic apartment: the simulator's actions (0.25 m forward, 30° turns,
    a blocked forward stays in place), one field planned at the start, as the agent does."""
    obstacle = home(seed)
    rng = np.random.default_rng(seed + 10)
    ok = roomy(obstacle)
    agent = free_cell(rng, ok)
    goal = free_cell(rng, ok, away_from=agent, min_dist=70)
    field, _, origin, _ = plan(obstacle, np.zeros_like(obstacle), agent, goal, GOAL_POINT)
    start_dist = float(_field_at(NAV, field, origin, agent, 0))
    assert np.isfinite(start_dist)
    body = ndimage.binary_dilation(obstacle, structure=_disk(3))  # the agent's 0.18 m disc against the walls
    pose = np.array([*np.asarray(cell_to_pose_xy(SPEC, agent)), float(rng.uniform(-math.pi, math.pi))], np.float64)
    step, turn = CFG.sim.forward_step_m, math.radians(CFG.sim.turn_angle_deg)
    budget = int(3 * start_dist * NAV.planner.resolution_m / step) + 40
    collisions, actions = 0, []
    for _ in range(budget):
        a = int(_follow(NAV, field, origin, jnp.asarray(pose, jnp.float32), (N, N)))
        actions.append(a)
        if a == STOP:
            break
        if a == TURN_LEFT:
            pose[2] += turn
        elif a == TURN_RIGHT:
            pose[2] -= turn
        else:
            new = pose[:2] + step * np.array([math.cos(pose[2]), math.sin(pose[2])])
            path = np.linspace(pose[:2], new, 12)
            cells = np.floor(np.asarray(pose_to_cell(SPEC, np.c_[path, np.zeros(12)]))).astype(int)
            if body[cells[:, 0], cells[:, 1]].any():
                collisions += 1
            else:
                pose[:2] = new
    assert actions[-1] == STOP, f"no STOP within {budget} actions"
    end = np.asarray(pose_to_cell(SPEC, pose.astype(np.float32)))
    assert np.hypot(*(end / S - goal / S)) <= NAV.goal_radius + 1.0  # inside the goal disk, coarse cells
    assert collisions == 0
    assert actions.count(MOVE_FORWARD) * step >= 0.9 * np.hypot(*(goal - agent)) * SPEC.resolution_m
