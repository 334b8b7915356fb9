"""The public surface of ``objnav_jax.maps``: every name and signature pinned, the library
importing nothing of the app, and bad input rejected with one MapInputError line per op.

A change to a pinned name or signature is an API change: update ``PUBLIC`` on purpose, and
docs/maps-api.md with it.
"""

from __future__ import annotations

import inspect
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import objnav_jax.maps as maps
from objnav_jax.maps import MapInputError, MapSpec, PlannerParams

# name -> parameters (names, kinds, defaults; annotations left out) or constant value
PUBLIC = {
    "Frontiers": ("points", "sizes", "valid", "num_cells"),
    "MapInputError": "ValueError",
    "MapSpec": "(rows=600, cols=600, resolution_m=0.05, num_channels=20, width=160, height=120, hfov_deg=79.0, "
    "camera_height_m=0.88, min_depth_m=0.5, max_depth_m=5.0, obstacle_min_height_m=0.25, "
    "obstacle_max_height_m=0.88, floor_band_m=0.1, location_radius_cells=1, explored_radius_m=0.5)",
    "MapState": ("grid", "value", "confidence"),
    "Palette": "alias",
    "PlannerParams": "(resolution_m=0.05, step_cells=5, turn_angle_deg=30.0, stop_radius_cells=2.0, "
    "max_drop_ratio=1.5, collision_ahead_cells=1, collision_length_cells=5, collision_width_cells=3)",
    "ValueMode": "alias",
    "CATEGORY_OFFSET": 4,
    "CURRENT": 2,
    "EXPLORED": 1,
    "OBSTACLE": 0,
    "VISITED": 3,
    "MOVE_FORWARD": 1,
    "STOP": 0,
    "TURN_LEFT": 2,
    "TURN_RIGHT": 3,
    "batched_fuse": "(spec, states, depth, semantic, pose)",
    "batched_geodesic_distance": "(traversible, goal, *, max_rounds=1000)",
    "batched_update_value": "(spec, states, score, depth, pose, decay, *, mode='decay')",
    "cell_to_pose_xy": "(spec, cell)",
    "dilate": "(mask, *, radius_cells)",
    "frontier_cells": "(free, explored)",
    "frontiers": "(free, explored, *, max_frontiers=32, min_size=5, max_cells=4096)",
    "fuse": "(spec, state, depth, semantic, pose)",
    "fuse_reporting": "(spec, state, depth, semantic, pose)",
    "geodesic_distance": "(traversible, goal, *, max_rounds=1000, unroll=1)",
    "init_map": "(spec)",
    "mark_collision": "(blocked, pose, *, params)",
    "next_action": "(dist, pose, *, params)",
    "observed_mask": "(spec, depth, pose)",
    "pose_to_cell": "(spec, pose)",
    "traversible_from_masks": "(obstacle, explored, agent, *, dilation_cells, unexplored_traversible=True)",
    "update_value": "(spec, state, score, depth, pose, decay, *, mode='decay')",
    "DEFAULT_PALETTE": "palette",
    "legend": "(num_channels, *, palette=None)",
    "semantic_map_image": "(grid, *, palette=None)",
    "value_map_image": "(value, observed=None, *, vmax=None)",
}


def _bare_signature(obj) -> str:
    """The signature without annotations or return type: '(a, b=1, *, c)'."""
    params = [p.replace(annotation=inspect.Parameter.empty) for p in inspect.signature(obj).parameters.values()]
    return str(inspect.Signature(params))


def _describe(name: str, obj):
    if name in ("Palette", "ValueMode"):
        return "alias"
    if name == "DEFAULT_PALETTE":
        return "palette" if all(len(e) == 2 and len(e[1]) == 3 for e in obj) else obj
    if isinstance(obj, type) and issubclass(obj, Exception):
        return obj.__mro__[1].__name__
    if isinstance(obj, type) and hasattr(obj, "_fields"):
        return obj._fields
    if callable(obj):
        return _bare_signature(obj)
    return obj


def test_public_names_and_signatures_are_pinned():
    assert sorted(maps.__all__) == sorted(PUBLIC)
    public_attrs = {n for n in dir(maps) if not n.startswith("_")}
    assert public_attrs == set(PUBLIC), "names outside __all__ or private modules leak from objnav_jax.maps"
    got = {name: _describe(name, getattr(maps, name)) for name in PUBLIC}
    assert got == PUBLIC


def test_static_arguments_are_keyword_only():
    with pytest.raises(TypeError):
        maps.frontiers(np.zeros((8, 8), bool), np.zeros((8, 8), bool), 4)
    with pytest.raises(TypeError):
        maps.geodesic_distance(np.ones((8, 8), bool), np.zeros((8, 8), bool), 10)


def test_maps_imports_nothing_of_the_app():
    """Imported alone, objnav_jax.maps loads only itself (and the package's empty __init__)."""
    code = (
        "import sys, objnav_jax.maps;"
        "print(sorted(m for m in sys.modules if m.startswith('objnav_jax') and not m.startswith('objnav_jax.maps')))"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert out.strip() == "['objnav_jax']"


# ----------------------------------------------------------------------------- bad input

SPEC = MapSpec(rows=32, cols=32, width=16, height=12)
GOOD_DEPTH = np.ones((12, 16), np.float32)
GOOD_SEM = np.zeros((12, 16), np.int32)
POSE = np.zeros(3, np.float32)
GRID = np.zeros((32, 32), bool)


def _state():
    return maps.init_map(SPEC)


# (op name, call, words the one-line message must hold)
BAD = [
    ("fuse depth shape", lambda: maps.fuse(SPEC, _state(), np.ones((480, 640), np.float32), GOOD_SEM, POSE),
     "fuse: depth must be float [H=12, W=16], got float32 [480, 640]"),
    ("fuse depth dtype", lambda: maps.fuse(SPEC, _state(), GOOD_DEPTH.astype(np.int32), GOOD_SEM, POSE),
     "fuse: depth must be float [H=12, W=16], got int32 [12, 16]"),
    ("fuse semantic dtype", lambda: maps.fuse(SPEC, _state(), GOOD_DEPTH, GOOD_SEM.astype(np.float32), POSE),
     "fuse: semantic must be int [H=12, W=16], got float32"),
    ("fuse pose", lambda: maps.fuse(SPEC, _state(), GOOD_DEPTH, GOOD_SEM, np.zeros(2)), "fuse: pose must be number [3=3]"),
    ("fuse state of another spec", lambda: maps.fuse(SPEC, maps.init_map(MapSpec(rows=16, cols=16, width=16, height=12)),
                                                     GOOD_DEPTH, GOOD_SEM, POSE), "fuse: state.grid must be mask [C=20, N=32, M=32]"),
    ("fuse spec", lambda: maps.fuse("spec", _state(), GOOD_DEPTH, GOOD_SEM, POSE), "fuse: spec must be a MapSpec, got str"),
    ("fuse_reporting", lambda: maps.fuse_reporting(SPEC, _state(), GOOD_DEPTH[:, :8], GOOD_SEM, POSE), "fuse_reporting: depth"),
    ("batched_fuse batch", lambda: maps.batched_fuse(
        SPEC, jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), _state()), GOOD_DEPTH[None], GOOD_SEM[None], POSE[None]),
     "batched_fuse: every argument needs the same leading batch axis B, got states_grid 2, depth 1"),
    ("update_value decay range", lambda: maps.update_value(SPEC, _state(), 0.5, GOOD_DEPTH, POSE, 1.5),
     "update_value: decay must lie in [0, 1], got 1.5"),
    ("update_value score shape", lambda: maps.update_value(SPEC, _state(), np.ones(3), GOOD_DEPTH, POSE, 0.1),
     "update_value: score must be number [], got float64 [3]"),
    ("update_value mode", lambda: maps.update_value(SPEC, _state(), 0.5, GOOD_DEPTH, POSE, 0.1, mode="max"),
     "update_value: unknown mode 'max'"),
    ("batched_update_value", lambda: maps.batched_update_value(
        SPEC, jax.tree_util.tree_map(lambda x: x[None], _state()), np.ones(2), GOOD_DEPTH[None], POSE[None], 0.1),
     "batched_update_value: every argument needs the same leading batch axis B"),
    ("observed_mask", lambda: maps.observed_mask(SPEC, GOOD_DEPTH.T, POSE), "observed_mask: depth must be float [H=12, W=16]"),
    ("frontiers shapes", lambda: maps.frontiers(GRID, GRID[:, :8]), "frontiers: explored must be mask [N=32, M=32], got bool [32, 8]"),
    ("frontiers dtype", lambda: maps.frontiers(GRID.astype(np.float32), GRID), "frontiers: free must be mask [N, M], got float32"),
    ("frontiers max_frontiers", lambda: maps.frontiers(GRID, GRID, max_frontiers=0), "frontiers: max_frontiers must be an integer in [1, 4096]"),
    ("frontiers max_cells", lambda: maps.frontiers(GRID, GRID, max_cells=50000), "frontiers: max_cells must be an integer in [1, 46340]"),
    ("frontier_cells", lambda: maps.frontier_cells(GRID[None], GRID), "frontier_cells: free must be mask [N, M], got bool [1, 32, 32]"),
    ("dilate radius", lambda: maps.dilate(GRID, radius_cells=-1), "dilate: radius_cells must be an integer >= 0, got -1"),
    ("dilate radius type", lambda: maps.dilate(GRID, radius_cells=1.5), "dilate: radius_cells must be an integer >= 0, got 1.5"),
    ("traversible_from_masks", lambda: maps.traversible_from_masks(GRID, GRID, GRID[:4], dilation_cells=1),
     "traversible_from_masks: agent must be mask [N=32, M=32], got bool [4, 32]"),
    ("geodesic_distance", lambda: maps.geodesic_distance(GRID, GRID[:-1]), "geodesic_distance: goal must be mask [N=32, M=32], got bool [31, 32]"),
    ("geodesic_distance rounds", lambda: maps.geodesic_distance(GRID, GRID, max_rounds=0), "geodesic_distance: max_rounds must be an integer >= 1"),
    ("batched_geodesic_distance", lambda: maps.batched_geodesic_distance(GRID, GRID), "batched_geodesic_distance: traversible must be mask [B, N, M]"),
    ("next_action params", lambda: maps.next_action(np.zeros((32, 32), np.float32), POSE, params=None),
     "next_action: params must be a PlannerParams, got NoneType"),
    ("next_action pose", lambda: maps.next_action(np.zeros((32, 32), np.float32), np.zeros(4), params=PlannerParams()),
     "next_action: pose must be number [3=3], got float64 [4]"),
    ("mark_collision", lambda: maps.mark_collision(np.zeros(32, bool), POSE, params=PlannerParams()), "mark_collision: blocked must be mask [N, M], got bool [32]"),
    ("pose_to_cell", lambda: maps.pose_to_cell(SPEC, np.zeros((5, 2))), "pose_to_cell: pose must be number [..., 3=3], got float64 [5, 2]"),
    ("cell_to_pose_xy", lambda: maps.cell_to_pose_xy(SPEC, np.zeros(3)), "cell_to_pose_xy: cell must be number [..., 2=2], got float64 [3]"),
    ("init_map", lambda: maps.init_map(None), "init_map: spec must be a MapSpec, got NoneType"),
    ("MapSpec", lambda: MapSpec(resolution_m=-0.05), "MapSpec: resolution_m -0.05 must be positive"),
    ("PlannerParams", lambda: PlannerParams(step_cells=0), "PlannerParams: need resolution_m > 0, step_cells >= 1"),
    ("semantic_map_image", lambda: maps.semantic_map_image(np.zeros((32, 32), np.uint8)), "semantic_map_image: grid must be mask [C, N, M]"),
    ("value_map_image", lambda: maps.value_map_image(np.zeros((4, 4), np.float32), np.zeros((4, 5), bool)),
     "value_map_image: observed must be mask [N=4, M=4], got bool [4, 5]"),
    ("legend", lambda: maps.legend(3), "legend: num_channels must be an integer > 4, got 3"),
]


@pytest.mark.parametrize("case, call, message", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_one_map_input_error_line(case, call, message):
    with pytest.raises(MapInputError) as info:
        call()
    text = str(info.value)
    assert isinstance(info.value, ValueError)
    assert "\n" not in text and text.startswith(message.split(":")[0] + ":"), text
    assert message in text, text


def test_shapes_are_checked_at_trace_time_under_jit_and_vmap():
    fuse = jax.jit(maps.fuse, static_argnums=0)
    with pytest.raises(MapInputError, match=r"fuse: depth must be float \[H=12, W=16\], got float32 \[12, 8\]"):
        fuse(SPEC, _state(), GOOD_DEPTH[:, :8], GOOD_SEM, POSE)
    vmapped = jax.vmap(lambda f, e: maps.frontiers(f, e, max_frontiers=4))
    with pytest.raises(MapInputError, match=r"frontiers: explored must be mask \[N=32, M=32\], got bool \[32, 31\]"):
        vmapped(np.zeros((2, 32, 32), bool), np.zeros((2, 32, 31), bool))
