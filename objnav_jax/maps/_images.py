"""Map images for the VLM prompt and for reports: uint8 RGB arrays rendered from MapState arrays.

Row 0 of an image is map row 0 (the top: +y of the episode frame is up, +x right). Overlays
with text (frontier labels, agent arrow, legend strip) are drawn by ``objnav_jax.viz``.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np

from objnav_jax.maps._checks import MapInputError, check_array
from objnav_jax.maps._state import CATEGORY_OFFSET, CURRENT, EXPLORED, OBSTACLE, VISITED

__all__ = [
    "CURRENT_COLOR",
    "DEFAULT_PALETTE",
    "EXPLORED_COLOR",
    "OBSTACLE_COLOR",
    "Palette",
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

Palette = Sequence[tuple[str, tuple[int, int, int]]]
"""(label, rgb) of category 1, 2, ... (channel CATEGORY_OFFSET + k - 1); categories past its end are not drawn."""

# 16 well-separated colours (Glasbey-like), labelled by channel: for maps of any category set
DEFAULT_PALETTE: Palette = tuple(
    (f"category {k + 1}", rgb)
    for k, rgb in enumerate([
        (230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48), (145, 30, 180),
        (70, 240, 240), (240, 50, 230), (210, 245, 60), (250, 190, 212), (0, 128, 128), (220, 190, 255),
        (170, 110, 40), (128, 0, 0), (170, 255, 195), (128, 128, 0),
    ])
)

# heat-map anchors (low -> high), a perceptually ordered dark-blue -> yellow ramp
_HEAT = np.array(
    [(48, 18, 59), (40, 120, 220), (30, 200, 160), (160, 230, 60), (250, 250, 40)], np.float32
)


def _check_palette(op: str, palette) -> Palette:
    palette = DEFAULT_PALETTE if palette is None else tuple(palette)
    for entry in palette:
        ok = len(entry) == 2 and isinstance(entry[0], str) and len(entry[1]) == 3
        if not ok or not all(isinstance(c, (int, np.integer)) and 0 <= c <= 255 for c in entry[1]):
            raise MapInputError(f"{op}: palette entries must be (label, (r, g, b)) with 0..255 ints, got {entry!r}")
    return palette


def legend(num_channels: int, *, palette: Palette | None = None) -> list[tuple[str, tuple[int, int, int]]]:
    """(label, rgb) of every colour :func:`semantic_map_image` uses, in drawing order.

    palette  (label, rgb) per category (default :data:`DEFAULT_PALETTE`)"""
    if not isinstance(num_channels, (int, np.integer)) or num_channels <= CATEGORY_OFFSET:
        raise MapInputError(f"legend: num_channels must be an integer > {CATEGORY_OFFSET}, got {num_channels!r}")
    palette = _check_palette("legend", palette)
    entries = [
        ("unexplored", UNEXPLORED_COLOR),
        ("explored", EXPLORED_COLOR),
        ("obstacle", OBSTACLE_COLOR),
        ("trajectory", VISITED_COLOR),
    ]
    entries += [(label, tuple(rgb)) for label, rgb in palette[: num_channels - CATEGORY_OFFSET]]
    return entries + [("agent", CURRENT_COLOR)]


def semantic_map_image(grid: jnp.ndarray, *, palette: Palette | None = None) -> jnp.ndarray:
    """u8 [C, N, M] map channels -> u8 [N, M, 3] coloured semantic map.

    Painted in :func:`legend` order, later over earlier: explored, obstacles, the visited
    trajectory, categories (a higher id over a lower one where they share a cell), the agent.
    ``palette``: (label, rgb) per category, static (default :data:`DEFAULT_PALETTE`)."""
    check_array("semantic_map_image", "grid", grid, (("C", None), ("N", None), ("M", None)), "mask")
    grid = jnp.asarray(grid)
    entries = legend(grid.shape[0], palette=palette)
    count = len(entries) - 5  # categories drawn
    layers = [grid[EXPLORED], grid[OBSTACLE], grid[VISITED]]
    layers += [grid[CATEGORY_OFFSET + k] for k in range(count)] + [grid[CURRENT]]
    colours = [c for _, c in entries]
    # index of the topmost non-zero layer (+1), 0 where none: max over (layer id * mask)
    ids = jnp.arange(1, len(layers) + 1, dtype=jnp.int32)[:, None, None]
    top = jnp.max(jnp.stack(layers).astype(jnp.int32) * ids, axis=0)
    return jnp.asarray(np.array(colours, np.uint8))[top]


def value_map_image(value: jnp.ndarray, observed: jnp.ndarray | None = None, *, vmax: float | None = None) -> jnp.ndarray:
    """f32 [N, M] value map -> u8 [N, M, 3] heat map (dark blue low, yellow high).

    Values are scaled by ``vmax`` (default: the largest observed value; nothing when none is
    positive) and clipped to [0, 1]. Cells not ``observed`` (bool [N, M]; default: value != 0)
    are white. Non-finite values count as 0."""
    check_array("value_map_image", "value", value, (("N", None), ("M", None)), "number")
    if observed is not None:
        check_array("value_map_image", "observed", observed, tuple(zip("NM", np.shape(value))), "mask")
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
