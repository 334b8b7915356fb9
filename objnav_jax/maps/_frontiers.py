"""Frontiers (paper III.C): the explored free cells at the edge of the unexplored space, grouped
into 8-connected components, each reduced to its centroid.

Definition (kept exact so results compare across projects): a frontier cell is explored, free
and has an unexplored 8-neighbour (cells outside the map count as explored); components by
8-connectivity; components below ``min_size`` cells are dropped; a component's point is its
centroid by image moments, ``(m01 / m00, m10 / m00)`` as (row, col) floats; components are
sorted by size, largest first, ties by their first cell in raster order. That equals OpenCV's
``cv2.erode`` + ``cv2.connectedComponentsWithStats(connectivity=8)`` + ``cv2.moments``.

Written for one map; ``jax.vmap`` it at the call site. The map is handled as a bit stream (cell
``i = row * M + col`` at bit ``i % 32`` of word ``i // 32``): erosion by shifted words, the
frontier cells (hundreds to a few thousand on a 600 x 600 map) compacted into a list in raster
order whose capacity is the smallest tier that holds them (``lax.switch``), a cell's
neighbours found by their rank in the stream (running popcount), components labelled by
FastSV (min-label hooking with pointer jumping) over at most 4 links per cell, sizes and
centroids by segment sums. Under ``jax.vmap`` a custom batching rule erodes the batch at once
and then runs the rest map by map (``lax.map``), so each map takes its own tier and its own
number of labelling rounds; the result equals a loop over the maps.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from objnav_jax.maps._batching import with_batch_axis
from objnav_jax.maps._checks import check_array, check_int

__all__ = ["DEFAULT_MAX_CELLS", "Frontiers", "frontier_cells", "frontiers"]

# Frontier cells kept per map (raster order); a 600 x 600 map explored by an agent has ~100-3000.
DEFAULT_MAX_CELLS = 4096
# Smaller list capacities, as fractions of max_cells (the smallest that holds the cells is
# used), none below _MIN_TIER cells. Each tier adds ~0.7 s of compile time; finer tiers
# measured only a few % faster on the benchmark maps (1000-3300 cells).
_TIERS = (1 / 2, 3 / 4)
_MIN_TIER = 1024


class Frontiers(NamedTuple):
    """Fixed-capacity frontier list of one map (K = max_frontiers), largest first.

    points     f32 [K, 2]  centroid (row, col) in float cells; 0 on padding rows
    sizes      i32 [K]     cells in the component; 0 on padding rows
    valid      bool [K]    False on padding rows
    num_cells  i32 []      frontier cells on the map; above ``max_cells`` only the first
                           ``max_cells`` in raster order were grouped
    """

    points: jnp.ndarray
    sizes: jnp.ndarray
    valid: jnp.ndarray
    num_cells: jnp.ndarray


def _check_grids(op: str, free, explored) -> None:
    check_array(op, "free", free, (("N", None), ("M", None)), "mask")
    check_array(op, "explored", explored, (("N", np.shape(free)[0]), ("M", np.shape(free)[1])), "mask")


def frontier_cells(free: jnp.ndarray, explored: jnp.ndarray) -> jnp.ndarray:
    """bool [N, M]: explored free cells with an unexplored 8-neighbour (outside counts as explored).

    free, explored  bool [N, M]. Equals ``free & explored & ~cv2.erode(explored, ones(3, 3))``."""
    _check_grids("frontier_cells", free, explored)
    explored = jnp.asarray(explored, jnp.bool_)
    free = jnp.asarray(free, jnp.bool_)
    pad = jnp.pad(explored, 1, constant_values=True)
    rows = pad[:, :-2] & pad[:, 1:-1] & pad[:, 2:]  # separable 3 x 3 erosion
    eroded = rows[:-2] & rows[1:-1] & rows[2:]
    return free & explored & ~eroded


# ----------------------------------------------------------------------------- bit streams

_ONES = np.uint32(0xFFFFFFFF)


def _pack(x: jnp.ndarray) -> jnp.ndarray:
    """u32 [W = ceil(S / 32)]: bool [S] as a bit stream (cell i at bit i % 32 of word i // 32;
    0 after the last cell)."""
    size = x.shape[0]
    words = -(-size // 32)
    x = jnp.pad(x, (0, words * 32 - size)).astype(jnp.uint8)
    # 4 bytes (0 or 1) per u32; the multiply gathers them into the top nibble, in order
    x = lax.bitcast_convert_type(x.reshape(words, 8, 4), jnp.uint32)
    nibbles = (x * jnp.uint32(0x01020408)) >> 24
    return lax.reduce(nibbles << (4 * jnp.arange(8, dtype=jnp.uint32)), jnp.uint32(0), lax.bitwise_or, (1,))


def _shift(x: jnp.ndarray, k: int, fill: bool = False) -> jnp.ndarray:
    """u32 [W]: bit stream ``x`` with bit i set to bit ``i - k`` of ``x`` (``fill`` outside)."""
    w = x.shape[0]
    q, s = divmod(abs(k), 32)
    pad = jnp.full(q + 1, _ONES if fill else 0, jnp.uint32)
    ext = jnp.concatenate([pad, x, pad])  # ext[j + q + 1] = x[j]
    if k >= 0:  # out[i] = x[i - q] << s | x[i - q - 1] >> (32 - s)
        near, far = ext[1 : 1 + w], ext[:w]
        return near if s == 0 else (near << s) | (far >> (32 - s))
    near, far = ext[2 * q + 1 : 2 * q + 1 + w], ext[2 * q + 2 : 2 * q + 2 + w]  # x[i + q], x[i + q + 1]
    return near if s == 0 else (near >> s) | (far << (32 - s))


@functools.cache
def _masks(n: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """3 x u32 [W]: bit streams of the cells in the first column, in the last column, and of
    the bits after the last cell."""
    words = -(-(n * m) // 32)
    masks = np.zeros((3, words * 32), bool)
    masks[0, np.arange(n) * m] = True
    masks[1, np.arange(n) * m + m - 1] = True
    masks[2, n * m :] = True
    packed = np.packbits(masks, axis=1, bitorder="little").view(np.uint32)
    return packed[0], packed[1], packed[2]


def _frontier_bits(free: jnp.ndarray, explored: jnp.ndarray) -> jnp.ndarray:
    """u32 [W]: :func:`frontier_cells` of bool [N, M] grids as a bit stream (padding bits 0)."""
    n, m = free.shape
    first, last, tail = _masks(n, m)
    e = _pack(jnp.asarray(explored, jnp.bool_).reshape(-1))
    f = _pack(jnp.asarray(free, jnp.bool_).reshape(-1))
    rows = (e & (_shift(e, 1, True) | first) & (_shift(e, -1, True) | last)) | tail  # outside = explored
    eroded = rows & _shift(rows, m, True) & _shift(rows, -m, True)
    return f & e & ~eroded


def _running_popcount(bits: jnp.ndarray, block: int = 16) -> jnp.ndarray:
    """i32 [W]: inclusive running popcount of the stream ``bits`` u32 [W].

    Blocks of ``block`` words are summed by an unrolled chain of column adds ([W / block]
    vectors) and offset by the running sum of the block totals: on XLA:CPU about 0.6x the
    time of ``jnp.cumsum``'s associative scan over 11 k words."""
    words = bits.shape[0]
    rows = -(-words // block)
    pc = jnp.pad(lax.population_count(bits).astype(jnp.int32), (0, rows * block - words)).reshape(rows, block)
    cols = [pc[:, 0]]
    for j in range(1, block):
        cols.append(cols[-1] + pc[:, j])
    within = jnp.stack(cols, axis=1)
    totals = jnp.cumsum(within[:, -1])
    offset = jnp.concatenate([jnp.zeros(1, jnp.int32), totals[:-1]])
    return (within + offset[:, None]).reshape(-1)[:words]


def _select_bit(word: jnp.ndarray, rank: jnp.ndarray) -> jnp.ndarray:
    """i32: position of the set bit of u32 ``word`` with ``rank`` (0-based) set bits below it."""
    pos = jnp.zeros_like(rank)
    for step in (16, 8, 4, 2, 1):
        cand = pos + step
        below = lax.population_count(word & ((jnp.uint32(1) << cand.astype(jnp.uint32)) - 1))
        pos = jnp.where(below.astype(jnp.int32) <= rank, cand, pos)
    return pos


def _truncate(bits: jnp.ndarray, running: jnp.ndarray, keep: int) -> jnp.ndarray:
    """u32 [W]: bit stream ``bits`` with only its first ``keep`` set bits (``running`` i32 [W] the
    inclusive running popcount)."""
    words = bits.shape[0]
    w = jnp.minimum(jnp.searchsorted(running, keep, side="left"), words - 1).astype(jnp.int32)
    rank = keep - 1 - (running[w] - lax.population_count(bits[w]).astype(jnp.int32))
    last = _select_bit(bits[w], rank).astype(jnp.uint32)
    mask = (jnp.uint32(2) << last) - 1  # bits 0..last (all bits when last = 31)
    idx = jnp.arange(words, dtype=jnp.int32)
    cut = jnp.where(idx < w, bits, jnp.where(idx == w, bits & mask, jnp.uint32(0)))
    return jnp.where(running[-1] > keep, cut, bits)


# ----------------------------------------------------------------------------- components


def _check(max_frontiers: int, min_size: int, max_cells: int) -> None:
    # max_cells <= 46340: the sort key size * capacity + index must fit int32
    max_cells = check_int("frontiers", "max_cells", max_cells, 1, 46340)
    check_int("frontiers", "max_frontiers", max_frontiers, 1, max_cells)
    check_int("frontiers", "min_size", min_size, 1)


def _links(
    bits: jnp.ndarray, excl: jnp.ndarray, lin: jnp.ndarray, in_list: jnp.ndarray, shape: tuple[int, int]
) -> jnp.ndarray:
    """i32 [C, 4]: per list cell the list index of up to 4 linked 8-neighbours, else its own.

    bits u32 [W] the listed cells as a stream, excl i32 [W] set bits before each word, lin i32
    [C] the cells' linear indices, in_list bool [C] False on padding slots. Slot (up, left,
    down, right) holds that 4-neighbour, else the diagonal (up-left, down-left, down-right,
    up-right) if neither 4-neighbour beside it is set: a dropped diagonal link is bridged by a
    4-neighbour, so components stay those of the 8-neighbourhood, and the links are symmetric."""
    n, m = shape
    first, last, _ = (jnp.asarray(x) for x in _masks(n, m))
    left, right = _shift(bits, 1) & ~first, _shift(bits, -1) & ~last
    up, down = _shift(bits, m), _shift(bits, -m)
    up_left, up_right = _shift(bits, m + 1) & ~first, _shift(bits, m - 1) & ~last
    down_left, down_right = _shift(bits, 1 - m) & ~first, _shift(bits, -1 - m) & ~last
    streams = jnp.stack(
        [
            up,
            up_left & ~left & ~up,
            left,
            down_left & ~down & ~left,
            down | (down_right & ~right),
            right,
            up_right & ~up & ~right,
        ],
        axis=1,
    )  # u32 [W, 7]
    b = (lin & 31).astype(jnp.uint32)
    flag = ((streams[lin >> 5] >> b[:, None]) & 1).astype(jnp.bool_) & in_list[:, None]  # bool [C, 7]

    def rank(q):  # list index a cell at linear q (clipped) has or would have
        q = jnp.clip(q, 0, bits.shape[0] * 32 - 1)
        w = q >> 5
        below = bits[w] & ((jnp.uint32(1) << (q & 31).astype(jnp.uint32)) - 1)
        return excl[w] + lax.population_count(below).astype(jnp.int32)

    ids = jnp.arange(lin.shape[0], dtype=jnp.int32)
    above, below = rank(lin - m), rank(lin + m)  # up-left = above - 1, up-right = above (no up)
    slots = [
        jnp.where(flag[:, 0], above, jnp.where(flag[:, 1], above - 1, ids)),
        jnp.where(flag[:, 2], ids - 1, jnp.where(flag[:, 3], below - 1, ids)),
        jnp.where(flag[:, 4], below, ids),  # down, else down-right (also `below`: no down)
        jnp.where(flag[:, 5], ids + 1, jnp.where(flag[:, 6], above, ids)),
    ]
    return jnp.stack(slots, axis=1)


def _labels(links: jnp.ndarray, count_rounds: bool = False) -> jnp.ndarray | tuple[jnp.ndarray, jnp.ndarray]:
    """i32 [C]: each cell's component label, the smallest list index in its component.

    links  i32 [C, L] list index of linked cells (symmetric), else the cell's own.
    FastSV (Zhang et al. 2020): hook each parent and each cell onto the smallest grandparent
    among the links, then shortcut, until nothing changes (a handful of rounds). With
    ``count_rounds`` (static; for profiling) returns (labels, rounds i32 []), the last round
    being the one that changed nothing."""

    def step(state):
        parent, _, rounds = state
        grand = parent[parent]
        low = jnp.min(grand[links], axis=1)
        new = parent.at[parent].min(low)  # stochastic hooking
        new = jnp.minimum(new, low)  # aggressive hooking
        new = jnp.minimum(new, new[new])  # shortcutting
        return new, jnp.any(new != parent), None if rounds is None else rounds + 1

    ids = jnp.arange(links.shape[0], dtype=jnp.int32)
    parent, _, rounds = lax.while_loop(
        lambda s: s[1], step, (ids, jnp.bool_(True), jnp.int32(0) if count_rounds else None))
    return (parent, rounds) if count_rounds else parent


def _top_k(key: jnp.ndarray, k: int) -> jnp.ndarray:
    """i32 [k]: the k largest of ``key`` i32 [C] (distinct, or -1), largest first, -1 after
    the last: max passes under the previous value (vectorised; lax.top_k is slower on CPU),
    stopping at the first pass that finds none (a map has a few components, k is a capacity)."""

    def more(state):
        i, prev, _ = state
        return (i < k) & (prev >= 0)

    def body(state):
        i, prev, out = state
        val = jnp.max(jnp.where(key < prev, key, -1))
        return i + 1, val, out.at[i].set(val)

    init = (jnp.int32(0), jnp.int32(jnp.iinfo(jnp.int32).max), jnp.full(k, -1, jnp.int32))
    return lax.while_loop(more, body, init)[2]


def _listed(bits: jnp.ndarray, running: jnp.ndarray, count: jnp.ndarray, ids: jnp.ndarray):
    """The ``count`` cells of the stream ``bits`` u32 [W] as a list in raster order, one per slot
    of ``ids`` i32 [C] (0..C-1, C >= count; ``running`` i32 [W] the stream's inclusive running
    popcount): (excl i32 [W] set bits before each word, lin i32 [C] each slot's linear cell
    index, in_list bool [C] False on padding slots)."""
    excl = running - lax.population_count(bits).astype(jnp.int32)
    # Slot -> word: the first word whose running count passes the slot (padding slots: clipped)
    word = jnp.minimum(jnp.searchsorted(running, ids, side="right", method="scan"), bits.shape[0] - 1)
    word = word.astype(jnp.int32)
    lin = word * 32 + _select_bit(bits[word], ids - excl[word])
    return excl, lin, ids < count


def _grouped(bits, running, count, shape, cap, max_frontiers, min_size):
    """(points f32 [K, 2], sizes i32 [K], valid bool [K]) of the ``count`` <= ``cap`` cells of
    the stream ``bits`` u32 [W] (``running`` i32 [W] its inclusive running popcount)."""
    m = shape[1]
    ids = jnp.arange(cap, dtype=jnp.int32)
    excl, lin, in_list = _listed(bits, running, count, ids)
    lab = _labels(_links(bits, excl, lin, in_list, shape))
    row, col = lin // m, lin % m
    weight = in_list.astype(jnp.int32)
    sizes = jax.ops.segment_sum(weight, lab, num_segments=cap)
    sum_row = jax.ops.segment_sum(row * weight, lab, num_segments=cap)
    sum_col = jax.ops.segment_sum(col * weight, lab, num_segments=cap)
    keep = in_list & (lab == ids) & (sizes >= min_size)
    top = _top_k(jnp.where(keep, sizes * cap + (cap - 1 - ids), -1), max_frontiers)  # size, then first cell
    valid = top >= 0
    order = jnp.where(valid, cap - 1 - top % cap, 0)
    size_k = jnp.where(valid, top // cap, 0)
    denom = jnp.maximum(size_k, 1).astype(jnp.float32)
    points = jnp.stack([sum_row[order], sum_col[order]], axis=1).astype(jnp.float32) / denom[:, None]
    return jnp.where(valid[:, None], points, jnp.float32(0.0)), size_k, valid


def _tiers(max_frontiers: int, max_cells: int) -> list[int]:
    """Ascending list capacities, multiples of 32 from ``_TIERS``, the last = max_cells."""
    caps = {-(-int(max_cells * t) // 32) * 32 for t in _TIERS}
    return sorted(c for c in caps if max(_MIN_TIER, max_frontiers) <= c < max_cells) + [max_cells]


def _first_cells(bits: jnp.ndarray, max_cells: int):
    """The stream ``bits`` u32 [W] cut to its first ``max_cells`` cells: (the cut stream, its
    inclusive running popcount i32 [W], its cell count i32 [], the uncut stream's count i32 [])."""
    running = _running_popcount(bits)
    total = running[-1]
    cut = _truncate(bits, running, max_cells)
    return cut, jnp.minimum(running, max_cells), jnp.minimum(total, max_cells), total


def _components(
    bits: jnp.ndarray, shape: tuple[int, int], max_frontiers: int, min_size: int, max_cells: int
) -> Frontiers:
    """Frontiers of one map from its frontier bit stream u32 [W]: the first ``max_cells`` cells
    are grouped in the smallest tier that holds them."""
    bits, running, count, total = _first_cells(bits, max_cells)
    caps = _tiers(max_frontiers, max_cells)
    branches = [
        functools.partial(_grouped, shape=shape, cap=c, max_frontiers=max_frontiers, min_size=min_size)
        for c in caps
    ]
    tier = jnp.searchsorted(jnp.asarray(caps[:-1], jnp.int32), count, side="left")
    points, sizes, valid = lax.switch(tier, branches, bits, running, count)
    return Frontiers(points=points, sizes=sizes, valid=valid, num_cells=total)


@functools.cache
def _frontiers_for(max_frontiers: int, min_size: int, max_cells: int):
    """frontiers for static sizes, with the batching rule ``jax.vmap`` uses."""

    @jax.custom_batching.custom_vmap
    def one(free, explored):
        return _components(_frontier_bits(free, explored), free.shape, max_frontiers, min_size, max_cells)

    @one.def_vmap
    def batched(axis_size, in_batched, free, explored):
        free, explored = with_batch_axis(axis_size, in_batched, (free, explored))
        bits = jax.vmap(_frontier_bits)(free, explored)  # dense work: batched
        shape = free.shape[1:]
        out = lax.map(lambda b: _components(b, shape, max_frontiers, min_size, max_cells), bits)
        return out, Frontiers(True, True, True, True)

    return one


def frontiers(
    free: jnp.ndarray,
    explored: jnp.ndarray,
    *,
    max_frontiers: int = 32,
    min_size: int = 5,
    max_cells: int = DEFAULT_MAX_CELLS,
) -> Frontiers:
    """Frontier components of one map, largest first (see the module docstring).

    free, explored  bool [N, M]
    max_frontiers   static int K, rows of the result
    min_size        static int, smaller components are dropped (cells)
    max_cells       static int, capacity of the frontier-cell list (<= 46340)

    Under ``jax.vmap`` the maps after the erosion run one by one (a custom batching rule,
    ``lax.map``); not differentiable."""
    _check(max_frontiers, min_size, max_cells)
    _check_grids("frontiers", free, explored)
    free = jnp.asarray(free, jnp.bool_)
    explored = jnp.asarray(explored, jnp.bool_)
    return _frontiers_for(max_frontiers, min_size, max_cells)(free, explored)
