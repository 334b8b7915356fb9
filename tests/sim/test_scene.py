"""Procedural scenes: determinism, layout statistics, furniture co-occurrence, scene files."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict

import numpy as np
import pytest
from scipy import ndimage

from objnav_jax.categories import CATEGORIES, GOAL_CATEGORIES
from objnav_jax.sim.procedural import ground_truth as gt
from objnav_jax.sim.procedural.scene import (
    CATEGORY_SPECS, CEILING_M, CELL_M, MAX_AREA_M2, MAX_ROOMS, MIN_AREA_M2, MIN_ROOMS, ROOM_TYPES, SOCIAL_ROOM_TYPES,
    cell_to_world, generate_scene, world_to_cell)
from objnav_jax.sim.procedural.scene_io import load_scene, save_scene
from objnav_jax.sim.types import EpisodeError

SEEDS = range(12)


@pytest.fixture(scope="module")
def scenes():
    return [generate_scene(s) for s in SEEDS]


def test_same_seed_same_scene():
    a, b, c = generate_scene(7), generate_scene(7), generate_scene(8)
    for k in ("height", "category", "instance", "room"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert a.rooms == b.rooms and a.objects == b.objects
    assert not np.array_equal(a.height, c.height)


# sha256 (first 16 hex digits) of the arrays (little-endian f32 / i32) and the rooms, objects
# and seed as JSON. A change here changes the scenes of every seed: bump dataset.GENERATOR_VERSION
# (scene files of the old generator are then made again) and pin the new digests.
PINNED_SCENE_DIGESTS = {0: "d3618ca19930834c", 5: "57cbcb58ec597ae7", 11: "bba7285da78a0672"}


def _scene_digest(s) -> str:
    h = hashlib.sha256()
    for k, dtype in (("height", "<f4"), ("category", "<i4"), ("instance", "<i4"), ("room", "<i4")):
        a = getattr(s, k)
        assert a.dtype == np.dtype(dtype), (k, a.dtype)
        h.update(np.ascontiguousarray(a, dtype=dtype).tobytes())
    h.update(json.dumps([[asdict(r) for r in s.rooms], [asdict(o) for o in s.objects], s.seed]).encode())
    return h.hexdigest()[:16]


def test_generator_output_is_pinned(scenes):
    """The generator's output for a few seeds, bit for bit (GENERATOR_VERSION 5)."""
    got = {seed: _scene_digest(scenes[seed]) for seed in PINNED_SCENE_DIGESTS}
    assert got == PINNED_SCENE_DIGESTS


def test_layout_like_hm3d_homes(scenes):
    for s in scenes:
        assert MIN_ROOMS <= len(s.rooms) <= MAX_ROOMS
        assert {r.type for r in s.rooms} <= set(ROOM_TYPES)
        assert {"living_room", "kitchen", "bedroom", "bathroom"} <= {r.type for r in s.rooms}
        area = sum((r.r1 - r.r0) * (r.c1 - r.c0) for r in s.rooms) * CELL_M**2
        assert 0.85 * MIN_AREA_M2 <= area <= MAX_AREA_M2, area  # room floors, without the walls
        # walls reach the ceiling; column heights are floor, furniture or wall
        assert s.height.max() == np.float32(CEILING_M) and s.height.min() == 0
        assert s.height.dtype == np.float32 and s.category.dtype == np.int32 and s.instance.dtype == np.int32


def test_day_and_night_zones_are_separate(scenes):
    """The rooms of each zone fill a rectangle of their own: the day zone's bounding box holds no
    night-zone room, and the night zone's none of the day's."""
    for s in scenes:
        zones = [[r for r in s.rooms if (r.type in SOCIAL_ROOM_TYPES) == day] for day in (True, False)]
        for mine, other in (zones, zones[::-1]):
            r0, r1 = min(r.r0 for r in mine), max(r.r1 for r in mine)
            c0, c1 = min(r.c0 for r in mine), max(r.c1 for r in mine)
            assert not any(r.r0 < r1 and r.r1 > r0 and r.c0 < c1 and r.c1 > c0 for r in other), s.seed
        # every home has the day zone's two essential rooms
        assert len({r.type for r in zones[0]} & {"living_room", "kitchen"}) == 2


def test_walls_have_thickness_and_rooms_connect_through_doorways(scenes):
    for s in scenes:
        wall = s.height == np.float32(CEILING_M)
        # every wall cell has a wall neighbour in its row or column: no 1-cell-thin walls
        thick = ndimage.binary_erosion(wall, np.ones((1, 2), bool)) | ndimage.binary_erosion(wall, np.ones((2, 1), bool))
        assert np.all(ndimage.binary_dilation(thick, np.ones((2, 2), bool)) >= wall)
        # one traversible component (agent radius 0.18 m) reaches every room
        labels, _ = ndimage.label(gt.traversible(s, 0.18))
        big = np.bincount(labels.ravel())[1:].argmax() + 1
        for r in s.rooms:
            assert (labels[r.r0:r.r1, r.c0:r.c1] == big).any(), (s.seed, r)


def test_objects_by_room_type_with_co_occurrence(scenes):
    cats = {o.category for s in scenes for o in s.objects}
    assert set(GOAL_CATEGORIES) <= cats
    assert len(cats - set(GOAL_CATEGORIES)) >= 8
    beds = with_stand = toilets = with_sink = sofas = with_tv = 0
    for s in scenes:
        by_room = {}
        for o in s.objects:
            by_room.setdefault(o.room, set()).add(o.category)
            assert o.category in CATEGORIES
            # each cell of the footprint holds the object, at its height
            cells = (slice(o.r0, o.r1), slice(o.c0, o.c1))
            assert np.all(s.instance[cells] == o.instance_id)
            assert np.all(s.height[cells] == np.float32(o.height_m))
            lo, hi = CATEGORY_SPECS[o.category][0][0], CATEGORY_SPECS[o.category][1][1]
            assert min(o.r1 - o.r0, o.c1 - o.c0) * CELL_M <= max(hi, lo) + 0.1
        for o in s.objects:
            room_type = s.rooms[o.room].type
            if o.category == "toilet":
                assert room_type == "bathroom"
                toilets += 1
                with_sink += "sink" in by_room[o.room]
            if o.category == "bed":
                assert room_type == "bedroom"
                beds += 1
                with_stand += "nightstand" in by_room[o.room]
            if o.category == "sofa":
                sofas += 1
                with_tv += "tv_monitor" in by_room[o.room]
    assert beds and toilets and sofas
    assert with_stand / beds >= 0.8 and with_sink / toilets >= 0.8 and with_tv / sofas >= 0.8
    ids = [o.instance_id for o in scenes[0].objects]
    assert sorted(ids) == list(range(1, len(ids) + 1))


def test_grid_world_conversion_roundtrip():
    rows, cols = np.array([0.5, 10.25, 319.5]), np.array([3.5, 160.0, 0.5])
    x, z = cell_to_world(rows, cols)
    r2, c2 = world_to_cell(x, z)
    np.testing.assert_allclose(r2, rows) and np.testing.assert_allclose(c2, cols)
    assert cell_to_world(160.0, 160.0) == (0.0, 0.0)


def test_scene_file_roundtrip_and_errors(tmp_path):
    s = generate_scene(3)
    path = save_scene(tmp_path / "a" / "scene.npz", s)
    t = load_scene(path)
    for k in ("height", "category", "instance", "room"):
        np.testing.assert_array_equal(getattr(s, k), getattr(t, k))
    assert t.rooms == s.rooms and t.objects == s.objects and t.seed == s.seed
    with pytest.raises(EpisodeError, match="missing.npz: scene file not found"):
        load_scene(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(EpisodeError, match="bad.npz: not a readable scene file"):
        load_scene(bad)
    np.savez_compressed(tmp_path / "short.npz", height=np.zeros((4, 4), np.float32))
    with pytest.raises(EpisodeError, match="short.npz"):
        load_scene(tmp_path / "short.npz")
