"""Object categories shared by the simulators, the semantic map and the reports.

Category ids are 1-based; 0 means "no object" (floor, wall, ceiling, unknown). Map channel
of category ``k`` is ``objnav_jax.maps.CATEGORY_OFFSET + k - 1``. The first six are HM3D's ObjectNav goal
categories (habitat-lab's ``objectnav_hm3d`` task), in habitat-lab's order.
"""

from __future__ import annotations

__all__ = [
    "CATEGORIES",
    "CATEGORY_COLORS",
    "CATEGORY_TO_ID",
    "GOAL_CATEGORIES",
    "MAP_PALETTE",
    "NUM_CATEGORIES",
    "category_id",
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
NUM_CATEGORIES: int = len(CATEGORIES)  # 16: map channels 4..19
CATEGORY_TO_ID: dict[str, int] = {name: i + 1 for i, name in enumerate(CATEGORIES)}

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
)

# the palette of objnav_jax.maps' images: (name, rgb) of category 1, 2, ...
MAP_PALETTE: tuple[tuple[str, tuple[int, int, int]], ...] = tuple(zip(CATEGORIES, CATEGORY_COLORS[1:]))


def category_id(name: str) -> int:
    """Id (1-based) of a category name; raises ValueError naming the unknown category."""
    try:
        return CATEGORY_TO_ID[name]
    except KeyError:
        raise ValueError(f"unknown object category {name!r} (known: {', '.join(CATEGORIES)})") from None
