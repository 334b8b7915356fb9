"""Furniture of a procedural home, by room type with co-occurrence, and the passages it leaves.

Rooms get furniture by type (toilet + sink + bathtub, bed + nightstands + wardrobe, sofa + tv +
coffee table, dining table + chairs, desk + chair + bookshelf, ...), plus low uncategorised
clutter; then furniture is removed until passages at least ``2 * PASSAGE_RADIUS_M`` wide reach
every room and doorway approach. :func:`furnish` draws from the generator's random stream after
the layout (:func:`objnav_jax.sim.procedural.layout.lay_out`).

Categories beyond the sixteen (``EXTRA_SPECS``, e.g. MP3D's ``cushion``) are placed only when
asked for (``dataset.extra_categories``), after every room's own furniture and clutter, so the
homes without them draw the same stream and stay the same.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy import ndimage

from objnav_jax.categories import CATEGORY_TO_ID
from objnav_jax.sim.procedural.scene_types import CEILING_M, CELL_M, Room, SceneObject, disc_mask

__all__ = ["CATEGORY_SPECS", "EXTRA_ROOMS", "EXTRA_SPECS", "PASSAGE_RADIUS_M", "furnish"]

# Furniture is removed until a disc of this radius reaches every room and doorway approach:
# passages at least 0.6 m wide, as in real homes (an agent of 0.18 m squeezing through 0.4 m
# gaps between furniture measures the planner's margins, not object search).
PASSAGE_RADIUS_M = 0.3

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
# categories beyond the sixteen the homes can hold, same layout: floor cushions (poufs)
EXTRA_SPECS: dict[str, tuple[tuple[float, float], tuple[float, float], float]] = {
    "cushion": ((0.4, 0.55), (0.4, 0.55), 0.35),
}
# room type -> (extra category, how many: uniform in [lo, hi]) placed against its walls
EXTRA_ROOMS: dict[str, tuple[tuple[str, int, int], ...]] = {
    "living_room": (("cushion", 1, 2),),
    "bedroom": (("cushion", 0, 1),),
    "office": (("cushion", 0, 1),),
}
COFFEE_TABLE = ((0.9, 1.1), (0.5, 0.6), 0.45)
CLUTTER = ((0.2, 0.4), (0.2, 0.4), 0.3)


def furnish(rng: np.random.Generator, height: np.ndarray, category: np.ndarray, instance: np.ndarray,
            rooms: tuple[Room, ...], keep_free: np.ndarray, extra: tuple[str, ...] = ()) -> tuple[SceneObject, ...]:
    """Furnish every room in place (``height``, ``category``, ``instance``; nothing on
    ``keep_free``), then the ``extra`` categories (names of ``EXTRA_SPECS``) by ``EXTRA_ROOMS``;
    keep the passages open, and return the kept objects (instance ids 1..n)."""
    placer = _Placer(rng, height, category, instance, keep_free)
    for room in rooms:
        _furnish(placer, room)
    for room in rooms if extra else ():
        for name, lo, hi in EXTRA_ROOMS.get(room.type, ()):
            if name in extra:
                for _ in range(int(rng.integers(lo, hi + 1))):
                    placer.against_wall(room, name)
    return _keep_connected(height, category, instance, rooms, keep_free, placer.objects)


def _spec(name: str):
    return CATEGORY_SPECS[name] if name in CATEGORY_SPECS else EXTRA_SPECS[name]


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
        h = (spec or _spec(name))[2] if name != "clutter" else CLUTTER[2]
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
        spec = COFFEE_TABLE if name == "coffee_table" else CLUTTER if name == "clutter" else _spec(name)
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
