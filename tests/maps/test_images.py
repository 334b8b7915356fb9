"""Map images (objnav_jax.maps._images) and their annotations (objnav_jax.viz)."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from objnav_jax.categories import CATEGORY_COLORS, MAP_PALETTE
from objnav_jax.errors import UserError
from objnav_jax.maps import (
    CATEGORY_OFFSET,
    CURRENT,
    DEFAULT_PALETTE,
    EXPLORED,
    OBSTACLE,
    VISITED,
    MapInputError,
    legend,
    semantic_map_image,
    value_map_image,
)

COLOURS = dict(legend(20))
UNEXPLORED_COLOR, EXPLORED_COLOR = COLOURS["unexplored"], COLOURS["explored"]
OBSTACLE_COLOR, VISITED_COLOR, CURRENT_COLOR = COLOURS["obstacle"], COLOURS["trajectory"], COLOURS["agent"]
from objnav_jax.viz import annotate_map, cell_to_pixel, draw_frontiers, legend_strip, pixel_to_cell


def _grid():
    g = np.zeros((20, 12, 16), np.uint8)
    g[EXPLORED, 2:10, 2:14] = 1
    g[OBSTACLE, 2, 2:14] = 1
    g[VISITED, 5, 4:8] = 1
    g[CATEGORY_OFFSET + 1 - 1, 3, 3] = 1  # chair on the floor
    g[CATEGORY_OFFSET + 2 - 1, 2, 5] = 1  # bed over an obstacle cell
    g[CATEGORY_OFFSET + 1 - 1, 4, 9] = g[CATEGORY_OFFSET + 6 - 1, 4, 9] = 1  # chair and sofa
    g[CURRENT, 5, 7] = 1
    return g


def test_semantic_map_colours_and_paint_order():
    img = np.asarray(semantic_map_image(_grid(), palette=MAP_PALETTE))
    assert img.dtype == np.uint8 and img.shape == (12, 16, 3)
    expect = {
        (0, 0): UNEXPLORED_COLOR,
        (6, 6): EXPLORED_COLOR,
        (2, 10): OBSTACLE_COLOR,
        (5, 4): VISITED_COLOR,
        (3, 3): CATEGORY_COLORS[1],
        (2, 5): CATEGORY_COLORS[2],
        (4, 9): CATEGORY_COLORS[6],  # the higher id wins
        (5, 7): CURRENT_COLOR,  # the agent over its trajectory
    }
    for cell, colour in expect.items():
        assert tuple(img[cell]) == colour, cell
    jitted = jax.jit(semantic_map_image, static_argnames="palette")
    np.testing.assert_array_equal(jitted(_grid(), palette=MAP_PALETTE), img)
    names = [name for name, _ in legend(20, palette=MAP_PALETTE)]
    assert len(names) == 4 + 16 + 1 and names[4] == "chair" and names[-1] == "agent"


def test_default_and_short_palettes():
    """The library's default palette labels categories by number; a shorter palette draws only
    its categories (the rest stay as the layers below)."""
    img = np.asarray(semantic_map_image(_grid()))
    assert tuple(img[3, 3]) == DEFAULT_PALETTE[0][1] and tuple(img[4, 9]) == DEFAULT_PALETTE[5][1]
    assert legend(20)[4][0] == "category 1"
    two = (("a", (1, 2, 3)), ("b", (4, 5, 6)))
    img = np.asarray(semantic_map_image(_grid(), palette=two))
    assert tuple(img[2, 5]) == (4, 5, 6) and tuple(img[4, 9]) == (1, 2, 3)  # sofa (6) not drawn
    assert [n for n, _ in legend(20, palette=two)] == ["unexplored", "explored", "obstacle", "trajectory", "a", "b", "agent"]
    with pytest.raises(MapInputError, match="palette"):
        semantic_map_image(_grid(), palette=(("a", (300, 0, 0)),))


def test_value_heat_map():
    value = np.zeros((4, 11), np.float32)
    value[1] = np.linspace(0.0, 2.0, 11)
    value[2, 3] = np.nan
    observed = np.zeros(value.shape, bool)
    observed[1] = True
    img = np.asarray(value_map_image(value, observed))
    assert img.dtype == np.uint8 and img.shape == (4, 11, 3)
    assert (img[0] == 255).all() and tuple(img[2, 3]) == UNEXPLORED_COLOR
    brightness = img[1].astype(int).sum(axis=1)
    assert (np.diff(brightness) > 0).all()  # the ramp brightens with the value
    np.testing.assert_array_equal(img[1, -1], [250, 250, 40])  # the largest observed value is the top
    half = np.asarray(value_map_image(value, observed, vmax=4.0))
    np.testing.assert_array_equal(half[1, -1], img[1, 5])  # vmax rescales
    assert np.asarray(value_map_image(np.full((3, 3), np.nan, np.float32))).min() == 255


def test_pixel_coordinates_round_trip():
    cells = np.array([[10.2, 3.7], [0.0, 59.9]], np.float32)
    for scale in (1, 3, 4):
        px = cell_to_pixel(cells, scale)
        np.testing.assert_array_equal(px[0], [3 * scale + scale // 2, 10 * scale + scale // 2])  # (x, y)
        np.testing.assert_array_equal(pixel_to_cell(px, scale), np.floor(cells) + 0.5)


def test_frontier_dots_and_labels_are_drawn_where_valid():
    base = np.full((200, 200, 3), 255, np.uint8)
    points = np.array([[40.0, 40.0], [150.0, 150.0]], np.float32)
    out = draw_frontiers(base, points, np.array([True, False]))
    assert tuple(out[40, 40]) == (255, 0, 0)
    assert (out[20:40, 44:100] != 255).any()  # the "(40, 40)" label to the upper right
    assert (out[130:170, 130:200] == 255).all()  # the invalid point is not drawn
    assert (base == 255).all()  # drawn on a copy


def test_annotated_map_and_legend():
    img = np.asarray(semantic_map_image(_grid()))
    out = annotate_map(
        img, scale=10, points=np.array([[6.0, 6.0]]), trajectory=np.array([[5, 4], [5, 7]]),
        pose_cell=np.array([5, 7]), theta=0.3, legend=legend(20),
    )
    strip = legend_strip(160, legend(20))
    assert out.shape == (120 + strip.shape[0], 160, 3) and out.dtype == np.uint8
    assert (strip != 255).any()
    with pytest.raises(UserError, match="uint8"):
        annotate_map(img.astype(np.float32))
