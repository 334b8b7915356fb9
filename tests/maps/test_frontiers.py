"""objnav_jax.maps._frontiers against OpenCV (cv2.erode, connectedComponentsWithStats, moments)."""

from __future__ import annotations

import sys
from pathlib import Path

import chex
import jax
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from objnav_jax.maps import MapInputError, frontier_cells, frontiers
from objnav_jax.maps._frontiers import _frontier_bits, _labels, _tiers  # internals: bit stream, labels, tiers
from tests.maps.synthetic_maps import apartment, explored_from_views

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
from reference_planning import components_cv2, frontier_cells_cv2, frontiers_cv2

_jit_frontiers = jax.jit(frontiers, static_argnames=("max_frontiers", "min_size", "max_cells"))


def assert_matches_cv2(free, explored, max_frontiers, min_size, max_cells=None, fn=_jit_frontiers):
    """Same sizes, order and validity as OpenCV; centroids within 1e-3 cells."""
    max_cells = max_cells or int(free.size)
    out = fn(free, explored, max_frontiers=max_frontiers, min_size=min_size, max_cells=max_cells)
    points, sizes = frontiers_cv2(free, explored, max_frontiers, min_size)
    k = len(sizes)
    np.testing.assert_array_equal(np.asarray(out.sizes[:k]), sizes)
    np.testing.assert_allclose(np.asarray(out.points[:k]), points, atol=1e-3, rtol=0)
    assert np.asarray(out.valid[:k]).all() and not np.asarray(out.valid[k:]).any()
    assert not np.asarray(out.sizes[k:]).any() and not np.asarray(out.points[k:]).any()
    assert int(out.num_cells) == int(frontier_cells_cv2(free, explored).sum())
    return out


def random_maps(seed, shape):
    rng = np.random.default_rng(seed)
    explored = rng.random(shape) < rng.uniform(0.2, 0.9)
    free = rng.random(shape) < rng.uniform(0.6, 1.0)
    return free, explored


@pytest.mark.parametrize("seed", range(4))
def test_frontier_cells_equal_cv2_erode(seed):
    free, explored = random_maps(seed, (37, 53))
    np.testing.assert_array_equal(np.asarray(frontier_cells(free, explored)), frontier_cells_cv2(free, explored))


@pytest.mark.parametrize("shape", [(37, 53), (5, 7), (1, 40), (40, 1), (64, 64), (33, 32), (3, 96)])
def test_frontier_bit_stream_equals_cv2_erode(shape):
    """The packed stream (cell i at bit i % 32 of word i // 32) holds the frontier cells and
    nothing in the bits after the last cell."""
    free, explored = random_maps(sum(shape), shape)
    bits = np.asarray(jax.jit(_frontier_bits)(free, explored))
    cells = np.unpackbits(bits.view(np.uint8), bitorder="little").astype(bool)
    np.testing.assert_array_equal(cells[: free.size].reshape(shape), frontier_cells_cv2(free, explored))
    assert not cells[free.size :].any()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), min_size=st.integers(1, 6), k=st.sampled_from([1, 4, 16]))
def test_random_maps_equal_opencv(seed, min_size, k):
    free, explored = random_maps(seed, (24, 31))
    assert_matches_cv2(free, explored, k, min_size)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_blob_maps_equal_opencv(seed):
    """Explored blobs: long, curved frontier components (many labelling rounds)."""
    rng = np.random.default_rng(seed)
    free = rng.random((64, 64)) > 0.05
    explored = explored_from_views(rng, np.ones((64, 64), bool), views=int(rng.integers(1, 6)), radius=int(rng.integers(3, 20)))
    assert_matches_cv2(free, explored, 8, 3)


def test_apartment_equal_opencv():
    rng = np.random.default_rng(7)
    trav = apartment(rng)
    explored = explored_from_views(rng, trav, views=10, radius=60)
    out = assert_matches_cv2(trav & explored, explored, 32, 5, max_cells=4096)
    assert int(out.valid.sum()) >= 5


def test_hand_made_square_ring_and_border():
    """An explored square in unexplored space: one ring of 4 * (s - 1) cells centred on the square;
    an explored area touching the map border has no frontier on the border (outside = explored)."""
    explored = np.zeros((20, 30), bool)
    explored[5:11, 8:14] = True  # 6 x 6 square
    free = np.ones_like(explored)
    out = assert_matches_cv2(free, explored, 4, 1)
    assert int(out.sizes[0]) == 20 and bool(out.valid[0]) and not bool(out.valid[1])
    np.testing.assert_allclose(np.asarray(out.points[0]), [7.5, 10.5], atol=1e-6)
    explored = np.zeros((20, 30), bool)
    explored[:, :10] = True  # left part, touching three borders
    out = assert_matches_cv2(free, explored, 4, 1)
    assert int(out.sizes[0]) == 20  # only column 9
    np.testing.assert_allclose(np.asarray(out.points[0]), [9.5, 9.0], atol=1e-6)


def test_ties_sorted_by_first_cell_and_small_dropped():
    """Two equal components: the one whose first cell comes first in raster order wins."""
    explored = np.zeros((30, 30), bool)
    explored[20:24, 2:6] = True  # ring of 12, first cell (20, 2)
    explored[3:7, 20:24] = True  # ring of 12, first cell (3, 20): comes first
    explored[12, 12] = True  # a single cell: dropped by min_size
    free = np.ones_like(explored)
    out = assert_matches_cv2(free, explored, 4, 2)
    np.testing.assert_array_equal(np.asarray(out.sizes), [12, 12, 0, 0])
    np.testing.assert_allclose(np.asarray(out.points[:2]), [[4.5, 21.5], [21.5, 3.5]], atol=1e-6)


def test_obstacles_are_not_frontier():
    explored = np.zeros((20, 20), bool)
    explored[5:15, 5:15] = True
    free = np.ones_like(explored)
    free[:, 10:] = False  # right half obstacle: the ring is cut
    out = assert_matches_cv2(free, explored, 4, 1)
    assert int(out.sizes[0]) == 5 + 8 + 5  # top and bottom rows of the free half, left column


def test_capacity_overflow_reports_count():
    free, explored = random_maps(3, (24, 31))
    total = int(frontier_cells_cv2(free, explored).sum())
    out = _jit_frontiers(free, explored, max_frontiers=4, min_size=1, max_cells=64)
    assert total > 64 and int(out.num_cells) == total
    assert int(out.sizes.sum()) <= 64


def first_cells(cells, keep):
    """bool [N, M]: only the first ``keep`` True cells of ``cells`` in raster order."""
    out = np.zeros(cells.size, bool)
    out[np.flatnonzero(cells)[:keep]] = True
    return out.reshape(cells.shape)


def test_capacity_tiers_vmap_equals_loop_and_opencv():
    """One batch whose maps take different list capacities (tiers 2048, 3072, 4096: both sides
    of the first tier's edge, and one over max_cells): each equals OpenCV (over max_cells: on
    the first max_cells cells in raster order) and the vmapped call equals a loop over the maps."""
    assert _tiers(16, 4096) == [2048, 3072, 4096]
    shape, rng = (20, 1030), np.random.default_rng(0)
    ring = np.zeros(shape, bool)
    ring[3:16, 8:1021] = True  # 13 x 1013 explored box: a ring of exactly 2048 cells
    ring_dot = ring.copy()
    ring_dot[18, 1025] = True  # one more frontier cell
    dense = rng.random(shape) > 0.015  # scattered unexplored cells: ~2.2k frontier cells
    many = rng.random(shape) > 0.5  # ~9k frontier cells, over max_cells
    small = np.zeros(shape, bool)
    small[5:12, 100:300] = True
    explored = np.stack([ring, ring_dot, dense, many, small])
    free = np.ones((5, *shape), bool)
    free[3] = rng.random(shape) > 0.1
    counts = [int(frontier_cells_cv2(f, e).sum()) for f, e in zip(free, explored, strict=True)]
    assert counts[:2] == [2048, 2049] and 2048 < counts[2] <= 3072 and counts[3] > 4096 and counts[4] < 1024

    def fn(f, e):
        return frontiers(f, e, max_frontiers=16, min_size=2, max_cells=4096)

    batched = jax.jit(jax.vmap(fn))(free, explored)
    single = jax.jit(fn)
    for b in range(len(free)):
        one = single(free[b], explored[b])
        chex.assert_trees_all_equal(jax.tree.map(lambda x, b=b: x[b], batched), one)
        points, sizes = components_cv2(first_cells(frontier_cells_cv2(free[b], explored[b]), 4096), 16, 2)
        k = len(sizes)
        np.testing.assert_array_equal(np.asarray(one.sizes[:k]), sizes)
        np.testing.assert_allclose(np.asarray(one.points[:k]), points, atol=1e-3, rtol=0)
        assert np.asarray(one.valid[:k]).all() and not np.asarray(one.valid[k:]).any()
        assert int(one.num_cells) == counts[b]


def test_capacity_overflow_equals_opencv_on_first_cells():
    free, explored = random_maps(3, (24, 31))
    out = _jit_frontiers(free, explored, max_frontiers=8, min_size=1, max_cells=100)
    points, sizes = components_cv2(first_cells(frontier_cells_cv2(free, explored), 100), 8, 1)
    np.testing.assert_array_equal(np.asarray(out.sizes[: len(sizes)]), sizes)
    np.testing.assert_allclose(np.asarray(out.points[: len(sizes)]), points, atol=1e-3, rtol=0)


def test_partial_and_nested_vmap_equal_loop():
    maps = [random_maps(s, (24, 31)) for s in range(4)]
    free = np.stack([m[0] for m in maps])
    explored = np.stack([m[1] for m in maps])

    def fn(f, e):
        return frontiers(f, e, max_frontiers=8, min_size=2, max_cells=744)

    single = jax.jit(fn)
    shared = jax.jit(jax.vmap(fn, in_axes=(None, 0)))(free[0], explored)
    nested = jax.jit(jax.vmap(jax.vmap(fn)))(free.reshape(2, 2, 24, 31), explored.reshape(2, 2, 24, 31))
    for b in range(4):
        chex.assert_trees_all_equal(jax.tree.map(lambda x, b=b: x[b], shared), single(free[0], explored[b]))
        one = single(free[b], explored[b])
        chex.assert_trees_all_equal(jax.tree.map(lambda x, b=b: x[b // 2, b % 2], nested), one)


def test_jit_equals_eager_vmap_equals_loop_no_retrace():
    maps = [random_maps(s, (24, 31)) for s in range(3)]
    free = np.stack([m[0] for m in maps])
    explored = np.stack([m[1] for m in maps])
    eager = frontiers(free[0], explored[0], max_frontiers=8, min_size=2, max_cells=744)
    jitted = _jit_frontiers(free[0], explored[0], max_frontiers=8, min_size=2, max_cells=744)
    chex.assert_trees_all_equal(eager, jitted)

    def fn(f, e):
        return frontiers(f, e, max_frontiers=8, min_size=2, max_cells=744)

    counted = jax.jit(chex.assert_max_traces(fn, n=1))
    batched = jax.jit(jax.vmap(fn))(free, explored)
    for b in range(3):
        one = counted(free[b], explored[b])
        chex.assert_trees_all_equal(jax.tree.map(lambda x, b=b: x[b], batched), one)


def test_labels_count_their_rounds_and_keep_their_labels():
    """scripts/profile_frontiers.py counts FastSV's rounds with ``count_rounds``: the labels are
    the same, and the count includes the last round, the one that changes nothing."""
    ids = np.arange(6, dtype=np.int32)
    alone = np.repeat(ids[:, None], 4, axis=1)  # every link to the cell itself: nothing to merge
    pair = alone.copy()
    pair[0, 3], pair[1, 1] = 1, 0  # cells 0 and 1 linked (both ways)
    for links, labels, rounds in ((alone, ids, 1), (pair, [0, 0, 2, 3, 4, 5], 2)):
        got, counted = jax.jit(lambda x: _labels(x, count_rounds=True))(links)
        np.testing.assert_array_equal(np.asarray(got), labels)
        np.testing.assert_array_equal(np.asarray(jax.jit(_labels)(links)), labels)
        assert int(counted) == rounds


def test_bad_input_is_user_error():
    free, explored = random_maps(0, (10, 10))
    with pytest.raises(MapInputError):
        frontiers(free, explored, max_frontiers=0)
    with pytest.raises(MapInputError):
        frontiers(free, explored, min_size=0)
    with pytest.raises(MapInputError):
        frontiers(free, explored, max_frontiers=8, max_cells=4)
    with pytest.raises(MapInputError):
        frontiers(free[None], explored[None])
