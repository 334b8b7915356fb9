"""Map images for the VLM prompt and for reports: uint8 RGB arrays rendered from MapState arrays.

Row 0 of an image is map row 0 (the top: +y of the episode frame is up, +x right). Overlays
with text (frontier labels, agent arrow, legend strip) are drawn by ``objnav_jax.viz``.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from objnav_jax.categories import CATEGORIES, CATEGORY_COLORS
from objnav_jax.maps.state import CATEGORY_OFFSET, CURRENT, EXPLORED, OBSTACLE, VISITED

__all__ = [
    "CURRENT_COLOR",
    "EXPLORED_COLOR",
    "OBSTACLE_COLOR",
    "UNEXPLORED_COLOR",
    "VISITED_COLOR",
    "legend",
    "semantic_map_image",
    "value_map_image",
]

UNEXPLORED_COLOR = (255, 255, 255)
EXPLORED_COLOR = (225, 225, 225)
OBSTACLE_COLOR = (100, 100, 100)
VISITED_COLOR = (40, 80, 255)
CURRENT_COLOR = (255, 0, 0)

# heat-map anchors (low -> high), a perceptually ordered dark-blue -> yellow ramp
_HEAT = np.array(
    [(48, 18, 59), (40, 120, 220), (30, 200, 160), (160, 230, 60), (250, 250, 40)], np.float32
)


def legend(num_channels: int) -> list[tuple[str, tuple[int, int, int]]]:
    """(label, rgb) of every colour :func:`semantic_map_image` uses, in drawing order."""
    entries = [
        ("unexplored", UNEXPLORED_COLOR),
        ("explored", EXPLORED_COLOR),
        ("obstacle", OBSTACLE_COLOR),
        ("trajectory", VISITED_COLOR),
    ]
    count = min(num_channels - CATEGORY_OFFSET, len(CATEGORIES))
    entries += [(CATEGORIES[k], CATEGORY_COLORS[k + 1]) for k in range(count)]
    return entries + [("agent", CURRENT_COLOR)]


def semantic_map_image(grid: jnp.ndarray) -> jnp.ndarray:
    """u8 [C, N, M] map channels -> u8 [N, M, 3] coloured semantic map.

    Painted in :func:`legend` order, later over earlier: explored, obstacles, the visited
    trajectory, categories (a higher id over a lower one where they share a cell), the agent."""
    grid = jnp.asarray(grid)
    count = min(grid.shape[0] - CATEGORY_OFFSET, len(CATEGORIES))
    layers = [grid[EXPLORED], grid[OBSTACLE], grid[VISITED]]
    layers += [grid[CATEGORY_OFFSET + k] for k in range(count)] + [grid[CURRENT]]
    colours = [c for _, c in legend(grid.shape[0])]
    # index of the topmost non-zero layer (+1), 0 where none: max over (layer id * mask)
    ids = jnp.arange(1, len(layers) + 1, dtype=jnp.int32)[:, None, None]
    top = jnp.max(jnp.stack(layers).astype(jnp.int32) * ids, axis=0)
    return jnp.asarray(np.array(colours, np.uint8))[top]


def value_map_image(value: jnp.ndarray, observed: jnp.ndarray | None = None, vmax: float | None = None) -> jnp.ndarray:
    """f32 [N, M] value map -> u8 [N, M, 3] heat map (dark blue low, yellow high).

    Values are scaled by ``vmax`` (default: the largest observed value; nothing when none is
    positive) and clipped to [0, 1]. Cells not ``observed`` (bool [N, M]; default: value != 0)
    are white. Non-finite values count as 0."""
    value = jnp.asarray(value, jnp.float32)
    value = jnp.where(jnp.isfinite(value), value, 0.0)
    observed = value != 0.0 if observed is None else jnp.asarray(observed, jnp.bool_)
    top = jnp.max(jnp.where(observed, value, 0.0)) if vmax is None else jnp.float32(vmax)
    t = jnp.clip(value / jnp.where(top > 0.0, top, 1.0), 0.0, 1.0) * (len(_HEAT) - 1)
    lo = jnp.clip(jnp.floor(t).astype(jnp.int32), 0, len(_HEAT) - 2)
    frac = (t - lo)[..., None]
    heat = jnp.asarray(_HEAT)
    rgb = heat[lo] * (1.0 - frac) + heat[lo + 1] * frac
    rgb = jnp.where(observed[..., None], rgb, jnp.asarray(UNEXPLORED_COLOR, jnp.float32))
    return jnp.round(rgb).astype(jnp.uint8)
