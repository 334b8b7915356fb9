"""Seeded procedural apartments: a 2.5D column grid with rooms, doorways and furniture.

A scene is a fixed ``GRID_CELLS x GRID_CELLS`` grid of ``CELL_M`` cells (16 m x 16 m) so that
every scene batches with one shape. Each cell is a solid column standing on the floor:

* ``height``   float32 [N, M] column height in metres (0 = floor, ``CEILING_M`` = wall / outside)
* ``category`` int32   [N, M] object category id (objnav_jax.categories, 0 = none)
* ``instance`` int32   [N, M] object instance id (1.., 0 = wall, floor, clutter)
* ``room``     int32   [N, M] index into ``rooms`` (walls belong to a room beside them), -1 outside

Grid <-> world (habitat frame, y up): cell (row, col) covers world
``x in [X_MIN + col * CELL_M, X_MIN + (col + 1) * CELL_M)`` and
``z in [Z_MIN + row * CELL_M, ...)``; :func:`cell_to_world` and :func:`world_to_cell` are the
only conversions. The floor is at y = 0.

Homes: a rectangle of about 80..210 m^2 (sides up to 14.5 m). One wall splits it into a day
zone (living room, kitchen, dining room) and a night zone (bedrooms, bathrooms, office,
hallway), as floor plans group rooms; each zone is split recursively (BSP) into its rooms, 6..12
in all. Each split wall gets a 0.9 m doorway, so every room is reachable. Generator version 4;
version 3 placed the room types at random over one BSP of the whole home, and version 2 had
40..150 m^2 and 4..9 rooms, small enough that nearest-frontier exploration found almost every
target within habitat's 500 steps. Rooms get furniture by type with co-occurrence (toilet +
sink + bathtub, bed + nightstands + wardrobe, sofa + tv + coffee table, dining table + chairs,
desk + chair + bookshelf, ...), plus low uncategorised clutter.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage

from objnav_jax.categories import CATEGORY_TO_ID

__all__ = [
    "CATEGORY_SPECS",
    "CELL_M",
    "CEILING_M",
    "GRID_CELLS",
    "PASSAGE_RADIUS_M",
    "ROOM_TYPES",
    "SOCIAL_ROOM_TYPES",
    "X_MIN",
    "Z_MIN",
    "Room",
    "Scene",
    "SceneObject",
    "cell_to_world",
    "disc_mask",
    "generate_scene",
    "world_to_cell",
]

GRID_CELLS = 320  # N = M
CELL_M = 0.05  # metres per cell
X_MIN = -GRID_CELLS * CELL_M / 2  # world x of the grid's left edge (col 0), metres
Z_MIN = -GRID_CELLS * CELL_M / 2  # world z of the grid's top edge (row 0), metres
CEILING_M = 2.6  # ceiling and wall height, metres
OUTER_WALL_CELLS = 4  # 0.2 m
INNER_WALL_CELLS = 2  # 0.1 m
DOOR_CELLS = 18  # 0.9 m
MIN_ROOMS, MAX_ROOMS = 6, 12  # rooms per home, uniform
MIN_AREA_M2, MAX_AREA_M2 = 80.0, 210.0  # floor area bounds (the sides are clipped to 14.5 m)
AGENT_RADIUS_M = 0.18  # the agent's radius (sim.agent_radius_m's default)
# Furniture is removed until a disc of this radius reaches every room and doorway approach:
# passages at least 0.6 m wide, as in real homes (an agent of 0.18 m squeezing through 0.4 m
# gaps between furniture measures the planner's margins, not object search).
PASSAGE_RADIUS_M = 0.3
ROOM_TYPES = ("living_room", "kitchen", "bedroom", "bathroom", "dining_room", "office", "hallway")

# name: (footprint length range along the wall (m), depth range (m), height (m))
CATEGORY_SPECS: dict[str, tuple[tuple[float, float], tuple[float, float], float]] = {
    "chair": ((0.45, 0.55), (0.45, 0.55), 0.9),
    "bed": ((1.4, 1.8), (1.9, 2.1), 0.55),
    "plant": ((0.3, 0.5), (0.3, 0.5), 1.1),
    "toilet": ((0.4, 0.45), (0.6, 0.7), 0.75),
    "tv_monitor": ((0.9, 1.4), (0.2, 0.3), 1.3),
    "sofa": ((1.8, 2.4), (0.85, 0.95), 0.8),
    "table": ((1.2, 1.8), (0.8, 1.0), 0.75),
    "sink": ((0.5, 0.6), (0.45, 0.5), 0.85),
    "bathtub": ((1.5, 1.7), (0.7, 0.8), 0.55),
    "nightstand": ((0.4, 0.5), (0.4, 0.45), 0.55),
    "cabinet": ((0.6, 1.2), (0.4, 0.5), 0.9),
    "counter": ((1.5, 2.6), (0.6, 0.65), 0.9),
    "refrigerator": ((0.7, 0.8), (0.65, 0.75), 1.8),
    "desk": ((1.0, 1.4), (0.6, 0.7), 0.75),
    "bookshelf": ((0.8, 1.2), (0.3, 0.4), 1.9),
    "wardrobe": ((1.0, 1.8), (0.55, 0.6), 2.0),
}
COFFEE_TABLE = ((0.9, 1.1), (0.5, 0.6), 0.45)
CLUTTER = ((0.2, 0.4), (0.2, 0.4), 0.3)


@dataclass(frozen=True)
class Room:
    """An axis-aligned room: cell bounds of its floor, rows [r0, r1) and cols [c0, c1)."""

    index: int
    type: str
    r0: int
    r1: int
    c0: int
    c1: int


@dataclass(frozen=True)
class SceneObject:
    """A furniture item: its cells are rows [r0, r1), cols [c0, c1)."""

    instance_id: int
    category: str
    room: int
    r0: int
    r1: int
    c0: int
    c1: int
    height_m: float

    def footprint_xz(self) -> tuple[float, float, float, float]:
        """World (x_min, x_max, z_min, z_max) of the footprint, metres."""
        return (X_MIN + self.c0 * CELL_M, X_MIN + self.c1 * CELL_M, Z_MIN + self.r0 * CELL_M, Z_MIN + self.r1 * CELL_M)

    def center_xyz(self) -> tuple[float, float, float]:
        """World centre of the object's box, metres."""
        x0, x1, z0, z1 = self.footprint_xz()
        return ((x0 + x1) / 2, self.height_m / 2, (z0 + z1) / 2)


@dataclass(frozen=True)
class Scene:
    """One apartment (see the module docstring for the arrays' meaning and frames)."""

    height: np.ndarray
    category: np.ndarray
    instance: np.ndarray
    room: np.ndarray
    rooms: tuple[Room, ...]
    objects: tuple[SceneObject, ...]
    seed: int = 0

    def object_by_instance(self, instance_id: int) -> SceneObject:
        for obj in self.objects:
            if obj.instance_id == instance_id:
                return obj
        raise KeyError(instance_id)


def cell_to_world(row: np.ndarray, col: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World (x, z) metres of cell coordinates (float rows/cols; +0.5 gives cell centres)."""
    return X_MIN + np.asarray(col) * CELL_M, Z_MIN + np.asarray(row) * CELL_M


def world_to_cell(x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Float cell coordinates (row, col) of world (x, z); the cell index is the floor."""
    return (np.asarray(z) - Z_MIN) / CELL_M, (np.asarray(x) - X_MIN) / CELL_M


def disc_mask(radius_m: float) -> np.ndarray:
    """bool [2k + 1, 2k + 1], centred: the cells whose square comes nearer than ``radius_m`` to
    the centre of the middle cell (a disc at a cell centre overlaps exactly these)."""
    k = int(np.ceil(radius_m / CELL_M)) + 1
    gap = np.maximum(np.abs(np.arange(-k, k + 1)) - 0.5, 0.0) * CELL_M
    return gap[:, None] ** 2 + gap[None, :] ** 2 < radius_m**2


# ----------------------------------------------------------------------------- layout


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


SOCIAL_ROOM_TYPES = ("living_room", "kitchen", "dining_room")  # the day zone; the rest is the night zone
ROOM_WEIGHTS = {"living_room": 2.0, "bathroom": 0.6, "hallway": 0.8}  # expected floor share (others 1)
ZONE_TRIES = 4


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


# ----------------------------------------------------------------------------- furniture


class _Placer:
    """Places rectangles of furniture in free floor cells of one room."""

    def __init__(self, rng, height, category, instance, keep_free):
        self.rng, self.height, self.category, self.instance = rng, height, category, instance
        self.keep_free = keep_free  # bool [N, M]: doorway approaches
        self.objects: list[SceneObject] = []

    def _free(self, r0, r1, c0, c1, margin=2) -> bool:
        a, b = max(r0 - margin, 0), c0 - margin
        blk = self.height[a : r1 + margin, max(b, 0) : c1 + margin]
        # the margin may touch walls but not objects; the body itself must be on free floor
        body_free = np.all(self.height[r0:r1, c0:c1] == 0) and not self.keep_free[r0:r1, c0:c1].any()
        return bool(body_free and not np.any((blk > 0) & (blk < CEILING_M)))

    def put(self, room: Room, name: str, r0, r1, c0, c1, spec=None, margin: int = 2) -> SceneObject | None:
        """Fill the box if it lies on free floor of ``room`` with ``margin`` cells to other objects."""
        if r0 < room.r0 or c0 < room.c0 or r1 > room.r1 or c1 > room.c1 or r1 <= r0 or c1 <= c0:
            return None
        if not self._free(r0, r1, c0, c1, margin):
            return None
        h = (spec or CATEGORY_SPECS[name])[2] if name != "clutter" else CLUTTER[2]
        h = float(np.float32(round(h * self.rng.uniform(0.9, 1.1), 2)))  # whole centimetres
        cat = 0 if name == "clutter" else CATEGORY_TO_ID["table" if name == "coffee_table" else name]
        inst = 0 if name == "clutter" else len(self.objects) + 1
        self.height[r0:r1, c0:c1] = h
        self.category[r0:r1, c0:c1] = cat
        self.instance[r0:r1, c0:c1] = inst
        if name == "clutter":
            return None
        obj = SceneObject(inst, "table" if name == "coffee_table" else name, room.index, r0, r1, c0, c1, h)
        self.objects.append(obj)
        return obj

    def _dims(self, name):
        spec = COFFEE_TABLE if name == "coffee_table" else CLUTTER if name == "clutter" else CATEGORY_SPECS[name]
        length = int(round(self.rng.uniform(*spec[0]) / CELL_M))
        depth = int(round(self.rng.uniform(*spec[1]) / CELL_M))
        return length, depth, spec

    def against_wall(self, room: Room, name: str, tries: int = 12, side: int | None = None):
        """Back of the object to one of the room's walls (side 0 top, 1 bottom, 2 left, 3 right)."""
        for _ in range(tries):
            length, depth, spec = self._dims(name)
            s = int(self.rng.integers(4)) if side is None else side
            if s < 2:
                span = room.c1 - room.c0 - length
                if span < 0:
                    continue
                c0 = room.c0 + int(self.rng.integers(span + 1))
                r0 = room.r0 if s == 0 else room.r1 - depth
                obj = self.put(room, name, r0, r0 + depth, c0, c0 + length, spec)
            else:
                span = room.r1 - room.r0 - length
                if span < 0:
                    continue
                r0 = room.r0 + int(self.rng.integers(span + 1))
                c0 = room.c0 if s == 2 else room.c1 - depth
                obj = self.put(room, name, r0, r0 + length, c0, c0 + depth, spec)
            if obj is not None:
                return obj, s
        return None, None

    def near(self, room: Room, name: str, anchor: SceneObject, gap: int = 1, tries: int = 8):
        """Beside ``anchor`` (any of its four sides), touching the same wall when possible."""
        for _ in range(tries):
            length, depth, spec = self._dims(name)
            s = int(self.rng.integers(4))
            if s == 0:
                r0, c0 = anchor.r0 - depth - gap, anchor.c0 + int(self.rng.integers(max(anchor.c1 - anchor.c0 - length, 0) + 1))
                box = (r0, r0 + depth, c0, c0 + length)
            elif s == 1:
                r0, c0 = anchor.r1 + gap, anchor.c0 + int(self.rng.integers(max(anchor.c1 - anchor.c0 - length, 0) + 1))
                box = (r0, r0 + depth, c0, c0 + length)
            elif s == 2:
                c0, r0 = anchor.c0 - depth - gap, anchor.r0 + int(self.rng.integers(max(anchor.r1 - anchor.r0 - length, 0) + 1))
                box = (r0, r0 + length, c0, c0 + depth)
            else:
                c0, r0 = anchor.c1 + gap, anchor.r0 + int(self.rng.integers(max(anchor.r1 - anchor.r0 - length, 0) + 1))
                box = (r0, r0 + length, c0, c0 + depth)
            obj = self.put(room, name, *box, spec, margin=0)
            if obj is not None:
                return obj
        return None

    def facing(self, room: Room, name: str, anchor: SceneObject, side: int, dist_cells: int):
        """In front of ``anchor`` (which stands against wall ``side``), ``dist_cells`` away."""
        length, depth, spec = self._dims(name)
        cr, cc = (anchor.r0 + anchor.r1) // 2, (anchor.c0 + anchor.c1) // 2
        if side == 0:
            r0 = anchor.r1 + dist_cells
            box = (r0, r0 + depth, cc - length // 2, cc - length // 2 + length)
        elif side == 1:
            r1 = anchor.r0 - dist_cells
            box = (r1 - depth, r1, cc - length // 2, cc - length // 2 + length)
        elif side == 2:
            c0 = anchor.c1 + dist_cells
            box = (cr - length // 2, cr - length // 2 + length, c0, c0 + depth)
        else:
            c1 = anchor.c0 - dist_cells
            box = (cr - length // 2, cr - length // 2 + length, c1 - depth, c1)
        return self.put(room, name, *box, spec)

    def opposite_wall(self, room: Room, name: str, side: int):
        """Against the wall opposite ``side``, centred (e.g. a tv facing a sofa)."""
        length, depth, spec = self._dims(name)
        cr, cc = (room.r0 + room.r1) // 2, (room.c0 + room.c1) // 2
        for shift in (0, -10, 10, -20, 20):
            if side == 0:
                box = (room.r1 - depth, room.r1, cc - length // 2 + shift, cc - length // 2 + length + shift)
            elif side == 1:
                box = (room.r0, room.r0 + depth, cc - length // 2 + shift, cc - length // 2 + length + shift)
            elif side == 2:
                box = (cr - length // 2 + shift, cr - length // 2 + length + shift, room.c1 - depth, room.c1)
            else:
                box = (cr - length // 2 + shift, cr - length // 2 + length + shift, room.c0, room.c0 + depth)
            obj = self.put(room, name, *box, spec)
            if obj is not None:
                return obj
        return None

    def centre(self, room: Room, name: str, margin_cells: int = 14):
        length, depth, spec = self._dims(name)
        h, w = room.r1 - room.r0, room.c1 - room.c0
        if w < h:
            length, depth = depth, length
        r0 = (room.r0 + room.r1) // 2 - depth // 2
        c0 = (room.c0 + room.c1) // 2 - length // 2
        if r0 - room.r0 < margin_cells or c0 - room.c0 < margin_cells:
            return None
        if room.r1 - (r0 + depth) < margin_cells or room.c1 - (c0 + length) < margin_cells:
            return None
        return self.put(room, name, r0, r0 + depth, c0, c0 + length, spec)

    def chairs_around(self, room: Room, table: SceneObject, count: int):
        cw = int(0.5 / CELL_M)
        spots = []
        for frac in (0.25, 0.75):
            c = table.c0 + int((table.c1 - table.c0) * frac) - cw // 2
            spots += [(table.r0 - cw - 1, table.r0 - 1, c, c + cw), (table.r1 + 1, table.r1 + cw + 1, c, c + cw)]
        r = (table.r0 + table.r1) // 2 - cw // 2
        spots += [(r, r + cw, table.c0 - cw - 1, table.c0 - 1), (r, r + cw, table.c1 + 1, table.c1 + cw + 1)]
        for k in self.rng.permutation(len(spots))[:count]:
            self.put(room, "chair", *spots[k], margin=0)


def _furnish(p: _Placer, room: Room) -> None:
    rng = p.rng
    t = room.type
    if t == "bedroom":
        bed, side = p.against_wall(room, "bed")
        if bed is not None:
            for _ in range(int(rng.integers(1, 3))):
                p.near(room, "nightstand", bed)
        p.against_wall(room, "wardrobe")
        if rng.random() < 0.4:
            desk, _ = p.against_wall(room, "desk")
            if desk is not None:
                p.near(room, "chair", desk)
        if rng.random() < 0.4:
            p.against_wall(room, "plant")
    elif t == "bathroom":
        toilet, _ = p.against_wall(room, "toilet")
        sink, _ = p.against_wall(room, "sink")
        if rng.random() < 0.7:
            p.against_wall(room, "bathtub")
        if toilet is None and sink is None:
            p.against_wall(room, "cabinet")
    elif t == "kitchen":
        counter, _ = p.against_wall(room, "counter")
        if counter is not None:
            p.near(room, "refrigerator", counter)
            p.near(room, "sink", counter, gap=0)
        p.against_wall(room, "cabinet")
        if rng.random() < 0.5:
            table = p.centre(room, "table", margin_cells=16)
            if table is not None:
                p.chairs_around(room, table, int(rng.integers(2, 5)))
    elif t == "living_room":
        sofa, side = p.against_wall(room, "sofa")
        if sofa is not None:
            p.facing(room, "coffee_table", sofa, side, int(0.4 / CELL_M))
            p.opposite_wall(room, "tv_monitor", side)
        for _ in range(int(rng.integers(1, 3))):
            p.against_wall(room, "plant")
        if rng.random() < 0.6:
            p.against_wall(room, "chair")
        if rng.random() < 0.5:
            p.against_wall(room, "bookshelf")
        if rng.random() < 0.5:
            p.against_wall(room, "cabinet")
    elif t == "dining_room":
        table = p.centre(room, "table")
        if table is not None:
            p.chairs_around(room, table, int(rng.integers(3, 7)))
        p.against_wall(room, "cabinet")
        if rng.random() < 0.6:
            p.against_wall(room, "plant")
    elif t == "office":
        desk, _ = p.against_wall(room, "desk")
        if desk is not None:
            p.near(room, "chair", desk)
            if rng.random() < 0.5:
                p.near(room, "tv_monitor", desk)
        p.against_wall(room, "bookshelf")
        if rng.random() < 0.5:
            p.against_wall(room, "plant")
    elif t == "hallway":
        if rng.random() < 0.6:
            p.against_wall(room, "cabinet")
        if rng.random() < 0.5:
            p.against_wall(room, "plant")
    for _ in range(int(rng.integers(0, 3))):
        p.against_wall(room, "clutter", tries=4)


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


def generate_scene(seed: int) -> Scene:
    """A deterministic apartment for ``seed`` (same seed, same arrays and metadata)."""
    rng = np.random.default_rng(seed)
    n = GRID_CELLS
    height = np.full((n, n), CEILING_M, dtype=np.float32)
    category = np.zeros((n, n), dtype=np.int32)
    instance = np.zeros((n, n), dtype=np.int32)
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

    placer = _Placer(rng, height, category, instance, keep_free)
    for room in rooms:
        _furnish(placer, room)
    objects = _keep_connected(height, category, instance, rooms, keep_free, placer.objects)
    return Scene(height, category, instance, room_map, rooms, objects, int(seed))


def _keep_connected(height, category, instance, rooms, keep_free, objects) -> tuple[SceneObject, ...]:
    """Remove furniture (latest first, in a room that is cut off) until one component of
    cells where a disc of PASSAGE_RADIUS_M fits reaches every room and every doorway
    approach; then renumber instance ids 1..n in place. Returns the kept objects."""
    objects = list(objects)
    disc = disc_mask(PASSAGE_RADIUS_M)
    while True:
        trav = ~ndimage.binary_dilation(height > 0.05, structure=disc)
        labels, _ = ndimage.label(trav)
        main = np.bincount(labels.ravel())[1:].argmax() + 1
        cut = [r.index for r in rooms
               if not (labels[r.r0 : r.r1, r.c0 : r.c1] == main).any()
               or np.any((labels[r.r0 : r.r1, r.c0 : r.c1] != main) & trav[r.r0 : r.r1, r.c0 : r.c1]
                         & keep_free[r.r0 : r.r1, r.c0 : r.c1])]
        victims = [o for o in objects if o.room in cut]
        if not victims:
            break
        o = victims[-1]
        cells = (slice(o.r0, o.r1), slice(o.c0, o.c1))
        height[cells], category[cells], instance[cells] = 0.0, 0, 0
        objects.remove(o)
    renumbered = []
    old = instance.copy()
    for new_id, o in enumerate(objects, start=1):
        instance[old == o.instance_id] = new_id
        renumbered.append(replace(o, instance_id=new_id))
    return tuple(renumbered)
