"""Frontiers (paper III.C): the explored free cells at the edge of the unexplored space, grouped
into 8-connected components, each reduced to its centroid.

Definition (kept exact so results compare across projects): a frontier cell is explored, free
and has an unexplored 8-neighbour (cells outside the map count as explored); components by
8-connectivity; components below ``min_size`` cells are dropped; a component's point is its
centroid by image moments, ``(m01 / m00, m10 / m00)`` as (row, col) floats; components are
sorted by size, largest first, ties by their first cell in raster order. That equals OpenCV's
``cv2.erode`` + ``cv2.connectedComponentsWithStats(connectivity=8)`` + ``cv2.moments``.

Written for one map; ``jax.vmap`` it at the call site. The frontier cells (hundreds on a
600 x 600 map) are compacted into a fixed-capacity list, neighbours found by binary search in
that sorted list, components labelled by min-label propagation with pointer jumping, sizes and
centroids by segment sums.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from objnav_jax.errors import UserError

__all__ = ["DEFAULT_MAX_CELLS", "Frontiers", "frontier_cells", "frontiers"]

# Frontier cells kept per map (raster order); a 600 x 600 map explored by an agent has ~100-2000.
DEFAULT_MAX_CELLS = 4096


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


def frontier_cells(free: jnp.ndarray, explored: jnp.ndarray) -> jnp.ndarray:
    """bool [N, M]: explored free cells with an unexplored 8-neighbour (outside counts as explored).

    free, explored  bool [N, M]. Equals ``free & explored & ~cv2.erode(explored, ones(3, 3))``."""
    explored = jnp.asarray(explored, jnp.bool_)
    free = jnp.asarray(free, jnp.bool_)
    pad = jnp.pad(explored, 1, constant_values=True)
    rows = pad[:, :-2] & pad[:, 1:-1] & pad[:, 2:]  # separable 3 x 3 erosion
    eroded = rows[:-2] & rows[1:-1] & rows[2:]
    return free & explored & ~eroded


def _compact(cells: jnp.ndarray, cap: int) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(lin i32 [cap], count i32 []): linear indices of the first ``cap`` True cells of a flat
    bool array in ascending order (``cells.size`` on padding), and the number of True cells.

    The p-th cell is found by binary search over the running count of 32-cell words (the
    words are packed bits, counted by popcount), then its bit by prefix popcounts."""
    size = cells.shape[0]
    words_n = -(-size // 32)
    bits = jnp.pad(cells, (0, words_n * 32 - size)).reshape(words_n, 32).astype(jnp.uint32)
    words = jnp.sum(bits << jnp.arange(32, dtype=jnp.uint32), axis=1, dtype=jnp.uint32)
    running = jnp.cumsum(jax.lax.population_count(words).astype(jnp.int32))
    count = running[-1]
    ids = jnp.arange(cap, dtype=jnp.int32)
    word = jnp.clip(jnp.searchsorted(running, ids + 1, side="left").astype(jnp.int32), 0, words_n - 1)
    rank = ids - jnp.where(word > 0, running[word - 1], 0)  # 0-based rank inside the word
    prefix_masks = (jnp.uint32(2) << jnp.arange(32, dtype=jnp.uint32)) - jnp.uint32(1)  # bits 0..b
    prefix = jax.lax.population_count(words[word][:, None] & prefix_masks[None, :]).astype(jnp.int32)
    bit = jnp.sum(prefix <= rank[:, None], axis=1, dtype=jnp.int32)
    return jnp.where(ids < count, word * 32 + bit, size), count


def _check(max_frontiers: int, min_size: int, max_cells: int) -> None:
    if not 1 <= max_frontiers <= max_cells:
        raise UserError(f"frontiers: need 1 <= max_frontiers <= max_cells, got {max_frontiers}, {max_cells}")
    if min_size < 1:
        raise UserError(f"frontiers: min_size must be >= 1, got {min_size}")
    if max_cells > 46340:  # the sort key size * max_cells + index must fit int32
        raise UserError(f"frontiers: max_cells must be <= 46340, got {max_cells}")


def _neighbours(lin: jnp.ndarray, in_list: jnp.ndarray, shape: tuple[int, int]) -> jnp.ndarray:
    """i32 [C, 8]: list index of each 8-neighbour that is in the list, else the cell's own index.

    lin  i32 [C] ascending linear indices (row * M + col); the left and right neighbours are the
    adjacent entries, the three cells above (below) are consecutive indices found by one binary
    search from ``lin - M - 1`` (``lin + M - 1``)."""
    n, m = shape
    cap = lin.shape[0]
    ids = jnp.arange(cap, dtype=jnp.int32)
    row, col = lin // m, lin % m

    def at(pos: jnp.ndarray, target: jnp.ndarray) -> jnp.ndarray:
        """bool [C]: list entry ``pos`` holds linear index ``target``."""
        return lin[jnp.clip(pos, 0, cap - 1)] == target

    def entry(pos: jnp.ndarray, dr: int, dc: int) -> jnp.ndarray:
        inside = in_list & (row + dr >= 0) & (row + dr < n) & (col + dc >= 0) & (col + dc < m)
        return jnp.where(inside & at(pos, lin + dr * m + dc), jnp.clip(pos, 0, cap - 1), ids)

    out = []
    for dr in (-1, 1):
        # The list is strictly ascending: the cells at linear q - 1, q, q + 1 (q = lin + dr * M)
        # that are present follow each other from the first entry >= q - 1.
        left = jnp.searchsorted(lin, lin + dr * m - 1, side="left").astype(jnp.int32)
        mid = left + at(left, lin + dr * m - 1).astype(jnp.int32)
        right = mid + at(mid, lin + dr * m).astype(jnp.int32)
        out += [entry(left, dr, -1), entry(mid, dr, 0), entry(right, dr, 1)]
    out += [entry(ids - 1, 0, -1), entry(ids + 1, 0, 1)]
    return jnp.stack(out, axis=1)


def _labels(neighbours: jnp.ndarray) -> jnp.ndarray:
    """i32 [C]: each cell's component label, the smallest list index in its component.

    neighbours  i32 [C, 8] list index of each 8-neighbour in the list, else the cell's own.
    FastSV (Zhang et al. 2020): hook each parent and each cell onto the smallest grandparent
    among the neighbours, then shortcut, until nothing changes (a handful of rounds)."""
    def step(state):
        parent, _ = state
        grand = parent[parent]
        low = jnp.min(grand[neighbours], axis=1)
        new = parent.at[parent].min(low)  # stochastic hooking
        new = jnp.minimum(new, low)  # aggressive hooking
        new = jnp.minimum(new, new[new])  # shortcutting
        return new, jnp.any(new != parent)

    ids = jnp.arange(neighbours.shape[0], dtype=jnp.int32)
    parent, _ = jax.lax.while_loop(lambda s: s[1], step, (ids, jnp.bool_(True)))
    return parent


def _top_k(key: jnp.ndarray, k: int) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(values, indices) i32 [k] of the k largest of ``key`` i32 [C] (distinct values), largest
    first: k argmax passes (several times faster than lax.top_k for k << C on XLA:CPU)."""
    def body(i, state):
        rest, vals, idx = state
        j = jnp.argmax(rest).astype(jnp.int32)
        return rest.at[j].set(jnp.iinfo(jnp.int32).min), vals.at[i].set(rest[j]), idx.at[i].set(j)

    init = (key, jnp.zeros(k, jnp.int32), jnp.zeros(k, jnp.int32))
    _, vals, idx = jax.lax.fori_loop(0, k, body, init)
    return vals, idx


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
    """
    _check(max_frontiers, min_size, max_cells)
    if jnp.ndim(free) != 2 or jnp.shape(free) != jnp.shape(explored):
        raise UserError(f"frontiers: need two [N, M] grids, got {jnp.shape(free)} and {jnp.shape(explored)}")
    cells = frontier_cells(free, explored)
    n, m = cells.shape
    cap = max_cells
    lin, count = _compact(cells.reshape(-1), cap)
    ids = jnp.arange(cap, dtype=jnp.int32)
    in_list = ids < count
    lab = _labels(_neighbours(lin, in_list, (n, m)))
    # Sizes and moments per component (segment id = the component's first cell).
    row, col = lin // m, lin % m
    weight = in_list.astype(jnp.int32)
    sizes = jax.ops.segment_sum(weight, lab, num_segments=cap)
    sum_row = jax.ops.segment_sum(row * weight, lab, num_segments=cap)
    sum_col = jax.ops.segment_sum(col * weight, lab, num_segments=cap)
    keep = in_list & (lab == ids) & (sizes >= min_size)
    key = jnp.where(keep, sizes * cap + (cap - 1 - ids), -1)  # size desc, then first cell
    top, order = _top_k(key, max_frontiers)
    valid = top >= 0
    size_k = jnp.where(valid, sizes[order], 0).astype(jnp.int32)
    denom = jnp.maximum(size_k, 1).astype(jnp.float32)
    points = jnp.stack([sum_row[order].astype(jnp.float32) / denom, sum_col[order].astype(jnp.float32) / denom], axis=1)
    points = jnp.where(valid[:, None], points, jnp.float32(0.0))
    return Frontiers(points=points, sizes=size_k, valid=valid, num_cells=count.astype(jnp.int32))
