"""Object categories shared by the simulators, the semantic map and the reports.

Category ids are 1-based; 0 means "no object" (floor, wall, ceiling, unknown). Map channel
of category ``k`` is ``objnav_jax.maps.CATEGORY_OFFSET + k - 1``. The first six are HM3D's ObjectNav goal
categories (habitat-lab's ``objectnav_hm3d`` task), in habitat-lab's order; then ten distractors
(ids 7..16): these sixteen (:data:`CATEGORIES`) are the built-in homes' furniture and the map's
default channels (4 + 16 = 20). :data:`EXTRA_CATEGORIES` (ids 17..26) are the goal categories of
MP3D ObjectNav (21, in the order of the v1 episode files' ``category_to_task_category_id``) that
are not among those sixteen; a run maps them only when its map has their channels
(``map.num_channels: auto`` gives a dataset the channels its goal categories need).
Ids stay below 32: the built-in renderer packs a cell's category in 5 bits.
"""

from __future__ import annotations

from collections.abc import Mapping

__all__ = [
    "ALIASES",
    "ALL_CATEGORIES",
    "CATEGORIES",
    "CATEGORY_COLORS",
    "CATEGORY_TO_ID",
    "EXTRA_CATEGORIES",
    "GOAL_CATEGORIES",
    "MAP_PALETTE",
    "MAX_CATEGORY_ID",
    "NAME_TO_CATEGORY",
    "NUM_CATEGORIES",
    "canonical_name",
    "category_for_name",
    "category_id",
    "category_list",
    "channels_for",
    "normalize_name",
]

GOAL_CATEGORIES: tuple[str, ...] = ("chair", "bed", "plant", "toilet", "tv_monitor", "sofa")
DISTRACTOR_CATEGORIES: tuple[str, ...] = (
    "table",
    "sink",
    "bathtub",
    "nightstand",
    "cabinet",
    "counter",
    "refrigerator",
    "desk",
    "bookshelf",
    "wardrobe",
)
CATEGORIES: tuple[str, ...] = GOAL_CATEGORIES + DISTRACTOR_CATEGORIES
NUM_CATEGORIES: int = len(CATEGORIES)  # 16: the default map channels 4..19
# MP3D ObjectNav's goal categories beyond the sixteen, in MP3D's task-id order (docs/habitat.md)
EXTRA_CATEGORIES: tuple[str, ...] = (
    "picture",
    "cushion",
    "chest_of_drawers",
    "stool",
    "towel",
    "shower",
    "fireplace",
    "gym_equipment",
    "seating",
    "clothes",
)
ALL_CATEGORIES: tuple[str, ...] = CATEGORIES + EXTRA_CATEGORIES  # ids 1..26
MAX_CATEGORY_ID: int = len(ALL_CATEGORIES)  # 26: at most 4 + 26 = 30 map channels
CATEGORY_TO_ID: dict[str, int] = {name: i + 1 for i, name in enumerate(ALL_CATEGORIES)}

# RGB uint8 colour per category (index 0: "no object"), used by the renderer and map images.
CATEGORY_COLORS: tuple[tuple[int, int, int], ...] = (
    (200, 200, 200),  # none
    (230, 25, 75),  # chair
    (60, 180, 75),  # bed
    (34, 139, 34),  # plant
    (255, 225, 25),  # toilet
    (0, 130, 200),  # tv_monitor
    (245, 130, 48),  # sofa
    (145, 30, 180),  # table
    (70, 240, 240),  # sink
    (240, 50, 230),  # bathtub
    (210, 245, 60),  # nightstand
    (250, 190, 212),  # cabinet
    (0, 128, 128),  # counter
    (220, 190, 255),  # refrigerator
    (170, 110, 40),  # desk
    (128, 0, 0),  # bookshelf
    (128, 128, 0),  # wardrobe
    (255, 160, 122),  # picture
    (199, 21, 133),  # cushion
    (139, 90, 43),  # chest_of_drawers
    (100, 149, 237),  # stool
    (176, 224, 230),  # towel
    (72, 61, 139),  # shower
    (178, 34, 34),  # fireplace
    (85, 107, 47),  # gym_equipment
    (218, 165, 32),  # seating
    (147, 112, 219),  # clothes
)

# the palette of objnav_jax.maps' images: (name, rgb) of category 1, 2, ...
MAP_PALETTE: tuple[tuple[str, tuple[int, int, int]], ...] = tuple(zip(ALL_CATEGORIES, CATEGORY_COLORS[1:]))


def category_id(name: str) -> int:
    """Id (1-based) of a category name; raises ValueError naming the unknown category."""
    try:
        return CATEGORY_TO_ID[name]
    except KeyError:
        raise ValueError(f"unknown object category {name!r} (known: {', '.join(ALL_CATEGORIES)})") from None


def category_list(text: str) -> tuple[str, ...]:
    """Names of a comma-separated list (``dataset.extra_categories``), stripped, empties dropped."""
    return tuple(c.strip() for c in text.split(",") if c.strip())


def channels_for(categories) -> int:
    """Map channels C of ``map.num_channels: auto`` for goal categories (any spelling): 4 (the
    map's non-category channels, ``objnav_jax.maps.CATEGORY_OFFSET``) + the highest category id
    among them and the built-in sixteen; names that map to nothing are left out."""
    return 4 + max([NUM_CATEGORIES, *(category_for_name(c) for c in categories)])


# ---------------------------------------------------------------------------------- names
# The one table from the names datasets and detectors use to ours: a name is lower-cased,
# ``_`` and ``-`` become spaces, and it is looked up among our 26 names and these aliases.


def normalize_name(name: str) -> str:
    """Lower case, ``_``/``-`` as spaces, single spaces, stripped."""
    return " ".join(name.lower().replace("_", " ").replace("-", " ").split())


ALIASES: dict[str, str] = {
    # goal categories (HM3D ObjectNav names; HSSD ObjectNav uses tv / couch / potted plant)
    "armchair": "chair",
    "tv": "tv_monitor",
    "television": "tv_monitor",
    "tv screen": "tv_monitor",
    "couch": "sofa",
    "potted plant": "plant",
    "house plant": "plant",
    "bed frame": "bed",
    "bedframe": "bed",
    # distractors
    "dining table": "table",
    "coffee table": "table",
    "kitchen table": "table",
    "side table": "table",
    "end table": "table",
    "bath tub": "bathtub",
    "tub": "bathtub",
    "night stand": "nightstand",
    "bedside table": "nightstand",
    "bedside cabinet": "nightstand",
    "kitchen cabinet": "cabinet",
    "kitchen counter": "counter",
    "countertop": "counter",
    "fridge": "refrigerator",
    "book shelf": "bookshelf",
    "bookcase": "bookshelf",
    "book case": "bookshelf",
    # MP3D's extra goal categories (mpcat40 names; the raw names reach them via category_mapping.tsv)
    "painting": "picture",
    "dresser": "chest_of_drawers",
    "floor cushion": "cushion",
}

NAME_TO_CATEGORY: dict[str, int] = {
    **{normalize_name(name): CATEGORY_TO_ID[name] for name in ALL_CATEGORIES},
    **{normalize_name(alias): CATEGORY_TO_ID[ours] for alias, ours in ALIASES.items()},
}


def category_for_name(name: str, raw_to_mpcat40: Mapping[str, str] | None = None) -> int:
    """Our category id (1..26) for an annotation or episode category name, 0 if none."""
    key = normalize_name(name)
    found = NAME_TO_CATEGORY.get(key, 0)
    if not found and raw_to_mpcat40:
        found = NAME_TO_CATEGORY.get(normalize_name(raw_to_mpcat40.get(key, "")), 0)
    return found


def canonical_name(name: str, raw_to_mpcat40: Mapping[str, str] | None = None) -> str | None:
    """Our category name for a dataset's name (e.g. HSSD's ``couch`` -> ``sofa``), or None."""
    found = category_for_name(name, raw_to_mpcat40)
    return ALL_CATEGORIES[found - 1] if found else None
