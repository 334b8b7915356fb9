"""The layout of a procedural home: its outline, its rooms and their types, walls and doorways.

A rectangle of about 80..210 m^2 (sides up to 14.5 m). One wall splits it into a day zone
(living room, kitchen, dining room) and a night zone (bedrooms, bathrooms, office, hallway), as
floor plans group rooms; each zone is split recursively (BSP) into its rooms, 6..12 in all.
Each split wall gets a 0.9 m doorway, so every room is reachable. Generator version 4; version 3
placed the room types at random over one BSP of the whole home, and version 2 had 40..150 m^2
and 4..9 rooms, small enough that nearest-frontier exploration found almost every target within
habitat's 500 steps.

:func:`lay_out` draws it from the generator's random stream (the first draws of
:func:`objnav_jax.sim.procedural.scene.generate_scene`; furniture comes after).
"""

from __future__ import annotations

import numpy as np

from objnav_jax.sim.procedural.scene_types import CEILING_M, CELL_M, GRID_CELLS, Room

__all__ = [
    "DOOR_CELLS",
    "INNER_WALL_CELLS",
    "MAX_AREA_M2",
    "MAX_ROOMS",
    "MIN_AREA_M2",
    "MIN_ROOMS",
    "OUTER_WALL_CELLS",
    "SOCIAL_ROOM_TYPES",
    "lay_out",
]

OUTER_WALL_CELLS = 4  # 0.2 m
INNER_WALL_CELLS = 2  # 0.1 m
DOOR_CELLS = 18  # 0.9 m
MIN_ROOMS, MAX_ROOMS = 6, 12  # rooms per home, uniform
MIN_AREA_M2, MAX_AREA_M2 = 80.0, 210.0  # floor area bounds (the sides are clipped to 14.5 m)
SOCIAL_ROOM_TYPES = ("living_room", "kitchen", "dining_room")  # the day zone; the rest is the night zone
ROOM_WEIGHTS = {"living_room": 2.0, "bathroom": 0.6, "hallway": 0.8}  # expected floor share (others 1)
ZONE_TRIES = 4


def lay_out(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, tuple[Room, ...], np.ndarray]:
    """The empty home: (height f32 [N, M] with walls and outside at ``CEILING_M`` and floor 0,
    room i32 [N, M] (see :class:`Scene`), rooms, keep_free bool [N, M]: the doorway approaches,
    where no furniture may stand)."""
    n = GRID_CELLS
    height = np.full((n, n), CEILING_M, dtype=np.float32)
    room_map = np.full((n, n), -1, dtype=np.int32)

    n_rooms = int(rng.integers(MIN_ROOMS, MAX_ROOMS + 1))
    area = rng.uniform(max(MIN_AREA_M2, 12.0 * n_rooms), min(MAX_AREA_M2, 18.0 * n_rooms))
    aspect = rng.uniform(0.75, 1.33)
    w_m = float(np.clip(np.sqrt(area * aspect), 5.0, 14.5))
    d_m = float(np.clip(area / w_m, 5.0, 14.5))
    w_c, d_c = int(round(w_m / CELL_M)), int(round(d_m / CELL_M))
    r0 = (n - d_c) // 2 + int(rng.integers(-4, 5))
    c0 = (n - w_c) // 2 + int(rng.integers(-4, 5))
    inner = (r0 + OUTER_WALL_CELLS, r0 + d_c - OUTER_WALL_CELLS, c0 + OUTER_WALL_CELLS, c0 + w_c - OUTER_WALL_CELLS)
    leaves, splits, types = _zoned_layout(rng, inner, n_rooms)
    rooms = tuple(Room(i, types[i], *leaf) for i, leaf in enumerate(leaves))
    for room in rooms:
        w = INNER_WALL_CELLS
        room_map[max(room.r0 - w, 0) : room.r1 + w, max(room.c0 - w, 0) : room.c1 + w] = room.index
    for room in rooms:
        height[room.r0 : room.r1, room.c0 : room.c1] = 0.0
        room_map[room.r0 : room.r1, room.c0 : room.c1] = room.index

    # a doorway through every split wall keeps all rooms connected; its approaches stay free
    keep_free = np.zeros((n, n), dtype=bool)
    approach = int(0.7 / CELL_M)
    for axis, line, lo, hi in splits:
        start = _door_start(rng, height if axis == 0 else height.T, line, lo, hi)
        if axis == 0:
            height[line : line + INNER_WALL_CELLS, start : start + DOOR_CELLS] = 0.0
            keep_free[line - approach : line + INNER_WALL_CELLS + approach, start - 2 : start + DOOR_CELLS + 2] = True
        else:
            height[start : start + DOOR_CELLS, line : line + INNER_WALL_CELLS] = 0.0
            keep_free[start - 2 : start + DOOR_CELLS + 2, line - approach : line + INNER_WALL_CELLS + approach] = True
    return height, room_map, rooms, keep_free


def _split_rooms(rng: np.random.Generator, rect: tuple[int, int, int, int], n_rooms: int):
    """BSP split of rect (r0, r1, c0, c1) into n_rooms leaves; returns (leaves, splits) where a
    split is (axis, line, lo, hi): a wall along row/col ``line`` spanning [lo, hi)."""
    min_side = int(2.2 / CELL_M)
    leaves = [rect]
    splits = []
    while len(leaves) < n_rooms:
        order = np.argsort([-(r1 - r0) * (c1 - c0) for r0, r1, c0, c1 in leaves])
        for k in order:
            r0, r1, c0, c1 = leaves[k]
            h, w = r1 - r0, c1 - c0
            axis = 0 if h > w or (h == w and rng.random() < 0.5) else 1  # 0: wall along a row
            side = h if axis == 0 else w
            if side < 2 * min_side + INNER_WALL_CELLS:
                axis = 1 - axis
                side = h if axis == 0 else w
                if side < 2 * min_side + INNER_WALL_CELLS:
                    continue
            lo = (r0 if axis == 0 else c0) + min_side
            hi = (r1 if axis == 0 else c1) - min_side - INNER_WALL_CELLS
            line = int(rng.integers(lo, hi + 1))
            if axis == 0:
                a, b = (r0, line, c0, c1), (line + INNER_WALL_CELLS, r1, c0, c1)
                splits.append((0, line, c0, c1))
            else:
                a, b = (r0, r1, c0, line), (r0, r1, line + INNER_WALL_CELLS, c1)
                splits.append((1, line, r0, r1))
            leaves[k : k + 1] = [a, b]
            break
        else:
            break
    return leaves, splits


def _room_types(rng: np.random.Generator, n: int) -> list[str]:
    """``n`` room types: living room, kitchen, bedroom and bathroom, then the others in random
    order; beyond the ninth room, bedrooms, bathrooms, offices and hallways repeat."""
    base = ["living_room", "kitchen", "bedroom", "bathroom"]
    extra = [str(t) for t in rng.permutation(["bedroom", "dining_room", "office", "bathroom", "hallway"])]
    more = ["bedroom", "bathroom", "office", "hallway"]
    types = (base + extra)[:n]
    return types + [more[int(k)] for k in rng.integers(len(more), size=max(n - len(types), 0))]


def _types_by_area(rng: np.random.Generator, leaves, types: list[str]) -> list[str]:
    """Give the zone's types to its leaves: a living room the largest, bathrooms the smallest,
    the rest at random."""
    first = [t for t in types if t == "living_room"]
    last = [t for t in types if t == "bathroom"]
    middle = [t for t in types if t not in ("living_room", "bathroom")]
    rng.shuffle(middle)
    ordered = first + middle + last
    out = [""] * len(leaves)
    for rank, k in enumerate(np.argsort([-(r1 - r0) * (c1 - c0) for r0, r1, c0, c1 in leaves], kind="stable")):
        out[k] = ordered[rank]
    return out


def _zoned_layout(rng: np.random.Generator, inner: tuple[int, int, int, int], n_rooms: int):
    """Rooms of a home in two zones, as floor plans are drawn (day zone: living room, kitchen,
    dining room; night zone: bedrooms, bathrooms, office, hallway): one wall across the longer
    side splits the home into the zones by their expected floor share, then each zone is split
    by BSP into its rooms (up to ZONE_TRIES zone walls are tried until both zones fit their
    rooms; else the last types of a zone go). Returns (leaves, splits, types) as
    :func:`_split_rooms` plus one type per leaf."""
    types = _room_types(rng, n_rooms)
    day = [t for t in types if t in SOCIAL_ROOM_TYPES]
    night = [t for t in types if t not in SOCIAL_ROOM_TYPES]
    r0, r1, c0, c1 = inner
    axis = 0 if (r1 - r0) > (c1 - c0) or ((r1 - r0) == (c1 - c0) and rng.random() < 0.5) else 1
    lo, hi = (r0, r1) if axis == 0 else (c0, c1)
    share = sum(ROOM_WEIGHTS.get(t, 1.0) for t in day) / sum(ROOM_WEIGHTS.get(t, 1.0) for t in types)
    day_first = rng.random() < 0.5  # which side the day zone is on
    for _ in range(ZONE_TRIES):
        frac = float(np.clip(share + rng.uniform(-0.05, 0.05), 0.25, 0.75))
        line = lo + int(round((frac if day_first else 1.0 - frac) * (hi - lo - INNER_WALL_CELLS)))
        spans = [(lo, line), (line + INNER_WALL_CELLS, hi)]
        rects = [(a, b, c0, c1) if axis == 0 else (r0, r1, a, b) for a, b in spans]
        if not day_first:
            rects.reverse()
        zones = [(_split_rooms(rng, rect, len(zt)), zt) for rect, zt in zip(rects, (day, night))]
        if all(len(leaves) == len(zt) for (leaves, _), zt in zones):
            break
    leaves, splits, out_types = [], [(0, line, c0, c1) if axis == 0 else (1, line, r0, r1)], []
    for (zone_leaves, zone_splits), zone_types in zones:
        leaves += zone_leaves
        splits += zone_splits
        out_types += _types_by_area(rng, zone_leaves, zone_types[: len(zone_leaves)])
    return leaves, splits, out_types


def _door_start(rng: np.random.Generator, height: np.ndarray, line: int, lo: int, hi: int) -> int:
    """First column of a doorway through the wall at rows [line, line + INNER_WALL_CELLS),
    spanning cols [lo, hi): where the floor on both sides is open for the door width plus
    a margin (no T-junction with a perpendicular wall), chosen at random."""
    pad = 4
    open_both = (height[line - 1, :] == 0) & (height[line + INNER_WALL_CELLS, :] == 0)
    width = DOOR_CELLS + 2 * pad
    run = np.convolve(open_both.astype(np.int32), np.ones(width, np.int32), mode="valid")  # run[i]: cols i..i+width
    starts = np.arange(lo, hi - width + 1)
    ok = starts[run[starts] == width] + pad if len(starts) else starts
    if len(ok):
        return int(rng.choice(ok))
    return int(rng.integers(lo + pad, max(hi - pad - DOOR_CELLS, lo + pad) + 1))

