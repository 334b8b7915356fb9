"""Geodesic distance (paper III.D): the first-order Eikonal solution that scikit-fmm computes
on SemExp's masked level set, by fast sweeping over cyclic anti-diagonal layouts in int32 fixed
point (docs/maps-planning.md).

Written for one map; ``jax.vmap`` it at the call site (a custom batching rule solves the maps
one after another on a CPU). Cells: ``[N, M]`` grids, row 0 at the top (docs/CONTRACTS.md).
"""

from __future__ import annotations

from functools import cache, partial

import jax
import jax.numpy as jnp
import numpy as np

from objnav_jax.maps._batching import with_batch_axis
from objnav_jax.maps._checks import GRID, check_array, check_int, same_grid

__all__ = ["DEFAULT_MAX_ROUNDS", "batched_geodesic_distance", "geodesic_distance"]

# The sweeps hold distances in fixed point: int32 units of 2^-16 cells (1.5e-5 cells, finer than
# float32's ulp beyond 256 cells, so the rounding of hundreds of updates along a path stays
# below 1e-3 cells); _BIG_FIXED stands in for +inf (it and one more step stay below 2^31). A
# field reaching _LIMIT_FIXED (16384 cells) is solved again in float32 (_BIG: +inf there).
_FIXED_ONE = 1 << 16
_BIG_FIXED = np.int32(2**31 - 2**18)
_LIMIT_FIXED = np.int32(2**30)
_BIG = np.float32(1e10)

# Cap on sweep rounds (4 directional sweeps each; the loop tests every other half round, so it
# may run one half round past the cap). 600 x 600 apartments converge in ~6-8 rounds, mazes in
# ~30-40; a field still changing after the cap is an upper bound.
DEFAULT_MAX_ROUNDS = 1000


@cache
def _cyclic_tables(n: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Index tables of the cyclic anti-diagonal layouts of an n x m grid (numpy, once per shape).

    Layout A holds cell (i, (k - i) mod m) at slot [k, i], k < m: every cell once, no padding.
    Layout B is layout A of the column-flipped grid. Returns the flat grid index of each A slot,
    the flat slot of the same cell in the other layout (an involution: the same table both
    ways) and the flat A slot of each grid cell."""
    k = np.arange(m)[:, None]
    i = np.arange(n)[None, :]
    grid_of_a = (i * m + (k - i) % m).astype(np.int32)
    flip = (((2 * i - k - 1) % m) * n + i).astype(np.int32)
    rows, cols = np.arange(n)[:, None], np.arange(m)[None, :]
    a_of_grid = (((rows + cols) % m) * n + rows).astype(np.int32)
    return grid_of_a, flip, a_of_grid


@cache
def _buffer_tables(n: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tables of the sweep buffers of an n x m grid padded to n x (m + 1) (numpy, once per shape).

    A sweep buffer [m + 3, n + 2] holds layout row k (of the padded grid's m + 1 rows) at buffer
    row k + 1, lanes at 1..n; its rows 0 and m + 2 and lanes 0 and n + 1 are never written
    (the stand-in for +inf; flat index 0 is such a cell). Returns the flat padded-grid index of
    each A slot [m + 1, n], the flat buffer index of each slot of the other layout's buffer
    (``to_other``: a gather of a buffer through it gives the other layout's buffer), and the flat
    buffer index of each grid cell [n, m] in layout A and in layout B."""
    mp = m + 1
    grid_of_a, flip, a_of_grid = _cyclic_tables(n, mp)
    frame = np.zeros((mp + 2, n + 2), np.int64)
    inner = ((np.arange(mp)[:, None] + 1) * (n + 2) + np.arange(n)[None, :] + 1).reshape(-1)
    frame[1:-1, 1:-1] = inner.reshape(mp, n)
    to_other = np.zeros_like(frame)
    # A slot s holds the cell of B slot flip[s] (an involution)
    to_other.reshape(-1)[inner[flip.reshape(-1)]] = inner
    a_slot = a_of_grid.reshape(n, mp)[:, :m].reshape(-1)
    buf_a = inner[a_slot].reshape(n, m).astype(np.int32)
    buf_b = inner[flip.reshape(-1)[a_slot]].reshape(n, m).astype(np.int32)
    return grid_of_a, to_other.astype(np.int32), buf_a, buf_b


def _eikonal(ax: jnp.ndarray, ay: jnp.ndarray) -> jnp.ndarray:
    """First-order upwind Eikonal update (unit speed, dx = 1) from the smaller neighbour per axis,
    float32: ``a + 0.5 * (d + sqrt(2 - d^2))``, d = min(b - a, 1), rounds once on the large value
    (``0.5 * (a + b + sqrt(...))`` rounds the large sum a + b as well)."""
    a = jnp.minimum(ax, ay)
    d = jnp.minimum(jnp.maximum(ax, ay) - a, 1.0)
    return a + 0.5 * (d + jnp.sqrt(2.0 - d * d))


def _relax_fixed(win: jnp.ndarray) -> jnp.ndarray:
    """:func:`_eikonal` on int32 fixed-point distances (units of 2^-16 cells): new values [B, n]
    of the middle row of ``win`` [B, 3, n + 2] (rows k - 1, k, k + 1 of a layout, see
    :func:`_relax`). No mask: walls (obstacles, padding) hold -1, which a signed min keeps and
    which read as uint32 is the largest value, +inf to the neighbours' unsigned mins (the
    smaller neighbour is capped at _BIG_FIXED, so a + step stays below 2^31). The difference
    b - a (exact, at most one cell) goes to float32, the increment is rounded to the nearest
    unit and added exactly: a one-sided update (d = 1) adds exactly one cell."""
    n = win.shape[2] - 2
    u32 = partial(jax.lax.bitcast_convert_type, new_dtype=jnp.uint32)
    prev, cur, nxt = u32(win[:, 0]), win[:, 1, 1 : n + 1], u32(win[:, 2])
    ax = jnp.minimum(prev[:, 1 : n + 1], nxt[:, 1 : n + 1])  # column neighbours (i, j -+ 1)
    ay = jnp.minimum(prev[:, :n], nxt[:, 2:])  # row neighbours (i -+ 1, j)
    a = jnp.minimum(jnp.minimum(ax, ay), np.uint32(_BIG_FIXED))
    diff = jax.lax.bitcast_convert_type(jnp.minimum(jnp.maximum(ax, ay) - a, np.uint32(_FIXED_ONE)), jnp.int32)
    d = diff.astype(jnp.float32) * np.float32(1.0 / _FIXED_ONE)
    step = (d + jnp.sqrt(2.0 - d * d)) * np.float32(_FIXED_ONE // 2) + 0.5  # > 0: the cast floors
    return jnp.minimum(cur, jax.lax.bitcast_convert_type(a, jnp.int32) + step.astype(jnp.int32))


def _relax(win: jnp.ndarray, active: jnp.ndarray, k) -> jnp.ndarray:
    """New float32 values [B, n] of layout row k from ``win`` [B, 3, n + 2], copies of layout rows
    k - 1, k and k + 1 (lanes 0 and n + 1 stand for +inf); active bool [B, mp, n] (the current
    layout's). Slot [k, i] (cell (i, j), j = (k - i) mod mp) has its column neighbours
    (i, j -+ 1) at [k -+ 1, i] and its row neighbours (i -+ 1, j) at [k -+ 1, i -+ 1]. The
    padding column j = mp - 1 stands for +inf, so the wrap j = 0 <-> mp - 1 needs no mask."""
    n = win.shape[2] - 2
    prev, cur, nxt = win[:, 0], win[:, 1, 1 : n + 1], win[:, 2]
    ax = jnp.minimum(prev[:, 1 : n + 1], nxt[:, 1 : n + 1])
    ay = jnp.minimum(prev[:, :n], nxt[:, 2:])
    act = jax.lax.dynamic_index_in_dim(active, k, axis=1, keepdims=False)
    return jnp.where(act, jnp.minimum(cur, _eikonal(ax, ay)), cur)


def _sweep(buf: jnp.ndarray, relax, unroll: int, reverse: bool) -> jnp.ndarray:
    """A Gauss-Seidel sweep (forward or reverse) over the layout rows of ``buf`` [B, mp + 2,
    n + 2] (layout row k at buffer row k + 1; rows 0 and mp + 1 unused), in place;
    ``relax(win, k)`` gives row k's new values.

    Cells of one row are independent; each row reads its neighbour rows, the one before updated
    in this sweep, the one after not yet. Across the cyclic wrap (row mp - 1 before row 0) a row
    reads the neighbour as it was before the sweep (information crosses the wrap one sweep
    late), kept in the loop's carry. Each step reads one window of three rows, copied (a read
    of ``buf`` itself next to the row write makes LLVM's overlap check fall back to scalar
    code), and writes one row, so XLA:CPU updates the buffer in place (a view of the buffer read
    after a write to it, any other use of the window inside the loop such as a change flag, an
    unrolled loop or a step of two rows makes it copy the whole buffer every step)."""
    mp = buf.shape[1] - 2

    def body(t, carry):
        b, before_first, before_last = carry
        k = mp - 1 - t if reverse else t
        win = jax.lax.dynamic_slice_in_dim(b, k, 3, axis=1)  # layout rows k - 1, k, k + 1
        win = jnp.stack([jnp.where(k == 0, before_last, win[:, 0]), win[:, 1],
                         jnp.where(k == mp - 1, before_first, win[:, 2])], axis=1)
        b = jax.lax.dynamic_update_slice(b, relax(win, k)[:, None, :], (0, k + 1, 1))
        return b, before_first, before_last

    carry = (buf, buf[:, 1], buf[:, mp])  # layout rows 0 and mp - 1 before the sweep
    return jax.lax.fori_loop(0, mp, body, carry, unroll=unroll)[0]


def _solve_in(trav: jnp.ndarray, goal: jnp.ndarray, max_rounds: int, unroll: int, fixed: bool):
    """Distances [B, n, m] in the sweeps' number type (fixed: int32, -1 for walls, _BIG_FIXED
    unreached; else float32, _BIG for both) of bool [B, n, m] maps solved together: each sweep
    step relaxes one layout row of every map. The grid is padded with a wall column (j = m), so
    the cyclic layouts' column wrap reads a wall and needs no mask."""
    batch, n, m = trav.shape
    grid_of_a, to_other, buf_a, buf_b = _buffer_tables(n, m)

    def permute(x, table):  # [B, ...] flat through an index table -> [B, *table.shape]
        return x.reshape(batch, -1)[:, table.reshape(-1)].reshape(batch, *table.shape)

    pad = ((0, 0), (0, 0), (0, 1))  # the column j = m: a wall
    frame = ((0, 0), (1, 1), (1, 1))
    if fixed:
        init = jnp.where(goal, np.int32(0), jnp.where(trav, _BIG_FIXED, np.int32(-1)))
        buf = jnp.pad(permute(jnp.pad(init, pad, constant_values=-1), grid_of_a), frame, constant_values=-1)
        actives = None
        as_int = lambda x: x
    else:
        active = permute(jnp.pad(trav & ~goal, pad), grid_of_a)  # layout A [B, mp, n]
        active_b = permute(jnp.pad(active, frame), to_other)[:, 1:-1, 1:-1]
        actives = jnp.stack([active, active_b])
        init = jnp.where(jnp.pad(goal, pad), np.float32(0.0), _BIG)
        buf = jnp.pad(permute(init, grid_of_a), frame, constant_values=_BIG)
        as_int = partial(jax.lax.bitcast_convert_type, new_dtype=jnp.int32)

    def relax_for(flips):  # the row update of the layout after ``flips`` flips
        if fixed:
            return lambda win, k: _relax_fixed(win)
        act = actives[flips % 2]
        return lambda win, k: _relax(win, act, k)

    # A half round: a forward and a reverse sweep, then the columns flip (the other two sweep
    # orders come next). The loop's step is the reverse sweep and flip of one half round and the
    # forward sweep of the next, which is tested: a sweep that lowers nothing has reached the
    # fixed point. Only every other step tests (the test needs a copy of the buffer: the sweep
    # updates it in place), so the loop runs at most one half round past the fixed point.
    def step(out, steps, test: bool):
        buf = permute(_sweep(out, relax_for(steps - 1), unroll, True), to_other)
        out = _sweep(buf, relax_for(steps), unroll, False)
        if not test:
            return out, jnp.bool_(True)
        # values only fall (floats: the bits of non-negative floats order as the floats; an
        # integer reduction, which XLA:CPU fuses with the subtraction)
        return out, jnp.max(as_int(buf) - as_int(out)) > 0

    def two_steps(state):  # the first untested: no copy of its buffer for the test
        out, steps, _ = state
        out, _ = step(out, steps, test=False)
        out, changed = step(out, steps + 1, test=True)
        return out, steps + 2, changed

    def not_done(state):
        _, steps, changed = state
        return changed & (steps < 2 * max_rounds)

    out = _sweep(buf, relax_for(0), unroll, False)
    buf, steps, _ = jax.lax.while_loop(not_done, two_steps, (out, jnp.int32(1), jnp.bool_(True)))
    flips = steps - 1
    # after an odd number of flips the values are in layout B
    flat = buf.reshape(batch, -1)
    return jax.lax.cond(flips % 2 == 1, lambda f: f[:, buf_b], lambda f: f[:, buf_a], flat)


def _solve(trav: jnp.ndarray, goal: jnp.ndarray, max_rounds: int, unroll: int, per_map: bool) -> jnp.ndarray:
    """geodesic_distance of bool [B, N, M] maps, in fixed point; solved again in float32 when
    some distance reaches _LIMIT_FIXED (16384 cells: the fixed point's range). ``per_map``: one
    map after another (``lax.map``: each stops at its own fixed point), else all in one loop.
    The fallback test and its ``lax.cond`` stay outside the per-map loop (inside, the loop over
    maps measured 2-3 ms per map slower)."""

    def solve(fixed):
        run = lambda tg: _solve_in(tg[0], tg[1], max_rounds, unroll, fixed)
        if per_map:
            return jax.lax.map(lambda tg: run((tg[0][None], tg[1][None]))[0], (trav, goal))
        return run((trav, goal))

    fixed = solve(True)
    far = jnp.any((fixed >= _LIMIT_FIXED) & (fixed < _BIG_FIXED))

    def in_float(_):
        dist = solve(False)
        return jnp.where(dist >= 0.5 * _BIG, jnp.float32(jnp.inf), dist)

    def from_fixed(_):
        dist = fixed.astype(jnp.float32) * np.float32(1.0 / _FIXED_ONE)
        return jnp.where((fixed < 0) | (fixed >= _LIMIT_FIXED), jnp.float32(jnp.inf), dist)

    return jax.lax.cond(far, in_float, from_fixed, None)


@cache
def _geodesic_for(max_rounds: int, unroll: int):
    """geodesic_distance for static sizes, with the batching rule ``jax.vmap`` uses."""

    @jax.custom_batching.custom_vmap
    def one(trav, goal):
        return _solve(trav[None], goal[None], max_rounds, unroll, per_map=False)[0]

    @one.def_vmap
    def batched(axis_size, in_batched, trav, goal):
        trav, goal = with_batch_axis(axis_size, in_batched, (trav, goal))
        # on a CPU one map after another: each stops at its own fixed point
        return _solve(trav, goal, max_rounds, unroll, per_map=jax.default_backend() == "cpu"), True

    return one


def geodesic_distance(
    traversible: jnp.ndarray,
    goal: jnp.ndarray,
    *,
    max_rounds: int = DEFAULT_MAX_ROUNDS,
    unroll: int = 1,
) -> jnp.ndarray:
    """f32 [N, M]: distance in cells to the nearest goal cell through 4-connected traversible cells.

    traversible  bool [N, M]
    goal         bool [N, M]; goal cells are 0 even where not traversible
    max_rounds   static int cap on sweep rounds (see DEFAULT_MAX_ROUNDS)
    unroll       static int, unrolling of the row loop (speed only)

    The first-order Eikonal solution that scikit-fmm's ``distance(order=1)`` computes on
    SemExp's masked level set (non-traversible cells masked, goal cells 0): non-traversible,
    non-goal cells and cells not connected to a goal are +inf.

    Fast sweeping: Gauss-Seidel sweeps over the wrapped anti-diagonals of one cyclic layout,
    updated in place row by row, a forward and a reverse sweep per half round, then the columns
    flip (the other two sweep orders come next). Every update reads all four neighbours and only
    lowers values, so the values reach the greatest fixed point below the start in any update
    order, and a sweep that lowers nothing has reached it: the loop (``lax.while_loop``) tests
    the forward sweep of every other half round and ends at the first that lowers nothing, or
    after ``max_rounds`` rounds. The sweeps hold int32 fixed-point distances (2^-16 cells: the
    rounding stays within ~2e-4 cells of scikit-fmm on 600 x 600 apartments, where float32
    sweeps drifted to 2-3e-3); a field with a distance beyond 16384 cells (past the fixed
    point's range) is solved again in float32. Under ``jax.vmap`` a custom
    batching rule solves the maps one after another on a CPU (``lax.map``: each stops at its own
    fixed point; a shared sweep loop measured slower per map there) and together elsewhere."""
    check_array("geodesic_distance", "traversible", traversible, GRID, "mask")
    check_array("geodesic_distance", "goal", goal, same_grid(traversible), "mask")
    check_int("geodesic_distance", "max_rounds", max_rounds, 1)
    check_int("geodesic_distance", "unroll", unroll, 1)
    trav = jnp.asarray(traversible, jnp.bool_)
    goal = jnp.asarray(goal, jnp.bool_)
    return _geodesic_for(max_rounds, unroll)(trav, goal)


def batched_geodesic_distance(
    traversible: jnp.ndarray, goal: jnp.ndarray, *, max_rounds: int = DEFAULT_MAX_ROUNDS
) -> jnp.ndarray:
    """f32 [B, N, M] of bool [B, N, M] inputs: :func:`geodesic_distance` per map (jittable).

    ``jax.vmap(geodesic_distance)``: its batching rule solves the maps one after another on a
    CPU (each stops at its own fixed point and stays in cache), all in one sweep loop elsewhere."""
    check_array("batched_geodesic_distance", "traversible", traversible, (("B", None), *GRID), "mask")
    check_array("batched_geodesic_distance", "goal", goal, tuple(zip("BNM", np.shape(traversible))), "mask")
    return jax.vmap(lambda t, g: geodesic_distance(t, g, max_rounds=max_rounds))(traversible, goal)
