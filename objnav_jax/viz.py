"""Annotated map pictures (Pillow) for the VLM prompt and for report pictures.

Map images come from ``objnav_jax.maps`` (u8 [N, M, 3], row 0 at the top). Every
function here takes and returns host uint8 RGB arrays and draws on a copy. An image may be
upscaled by an integer ``scale`` first; pixel coordinates (x, y) = (column, row) of the drawn
image are what frontier labels show and what a VLM answers with: :func:`cell_to_pixel` and
:func:`pixel_to_cell` convert.
"""

from __future__ import annotations

import functools

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from objnav_jax.errors import UserError

__all__ = [
    "annotate_map",
    "cell_to_pixel",
    "draw_agent",
    "draw_frontiers",
    "draw_trajectory",
    "legend_strip",
    "pixel_to_cell",
    "upscale",
]

FRONTIER_COLOR = (255, 0, 0)
TRAJECTORY_COLOR = (40, 80, 255)
AGENT_COLOR = (255, 0, 0)


def _rgb(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise UserError(f"viz: expected a uint8 [H, W, 3] image, got {image.dtype} {image.shape}")
    return np.ascontiguousarray(image).copy()


@functools.cache
def _font(size_px: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """Pillow's bundled scalable font at ``size_px`` pixels."""
    return ImageFont.load_default(size=size_px)


def _drawing(image: np.ndarray) -> tuple[Image.Image, ImageDraw.ImageDraw]:
    canvas = Image.fromarray(_rgb(image))
    return canvas, ImageDraw.Draw(canvas)


def upscale(image: np.ndarray, scale: int) -> np.ndarray:
    """u8 [H, W, 3] -> u8 [H * scale, W * scale, 3], nearest neighbour."""
    if int(scale) < 1:
        raise UserError(f"viz: scale must be a positive integer, got {scale!r}")
    return np.repeat(np.repeat(_rgb(image), int(scale), axis=0), int(scale), axis=1)


def cell_to_pixel(cells: np.ndarray, scale: int = 1) -> np.ndarray:
    """f32 [..., 2] (row, col) map cells -> i32 [..., 2] (x, y) pixel of the cell centre in an
    image upscaled by ``scale``."""
    cells = np.asarray(cells, np.float64)
    x = np.floor(cells[..., 1]) * scale + scale // 2
    y = np.floor(cells[..., 0]) * scale + scale // 2
    return np.stack([x, y], axis=-1).astype(np.int32)


def pixel_to_cell(pixels: np.ndarray, scale: int = 1) -> np.ndarray:
    """i32/f32 [..., 2] (x, y) pixels of an image upscaled by ``scale`` -> f32 [..., 2]
    (row, col) cell centres (the inverse of :func:`cell_to_pixel`)."""
    pixels = np.asarray(pixels, np.float64)
    row = np.floor(pixels[..., 1] / scale) + 0.5
    col = np.floor(pixels[..., 0] / scale) + 0.5
    return np.stack([row, col], axis=-1).astype(np.float32)


def draw_frontiers(
    image: np.ndarray, points: np.ndarray, valid: np.ndarray | None = None, scale: int = 1, labels: bool = True
) -> np.ndarray:
    """Red dots at frontier points f32 [K, 2] (row, col cells) where ``valid`` (bool [K]), each
    labelled "(x, y)" with its pixel coordinates in ``image`` (already upscaled by ``scale``)."""
    canvas, draw = _drawing(image)
    points = np.asarray(points, np.float32).reshape(-1, 2)
    valid = np.ones(len(points), bool) if valid is None else np.asarray(valid, bool).reshape(-1)
    radius = max(2, canvas.height // 150)
    font = _font(max(9, canvas.height // 50))
    for (x, y), ok in zip(cell_to_pixel(points, scale), valid):
        if not ok:
            continue
        draw.ellipse((x - radius, y - radius, x + radius, y + radius), fill=FRONTIER_COLOR)
        if labels:
            draw.text(
                (int(x) + radius + 1, int(y) - radius - 1), f"({x}, {y})", fill=(0, 0, 0), font=font,
                anchor="ls", stroke_width=1, stroke_fill=(255, 255, 255),
            )
    return np.asarray(canvas).copy()


def draw_trajectory(image: np.ndarray, cells: np.ndarray, scale: int = 1) -> np.ndarray:
    """A polyline through f32 [T, 2] (row, col) cells (e.g. the agent's past poses)."""
    canvas, draw = _drawing(image)
    cells = np.asarray(cells, np.float32).reshape(-1, 2)
    if len(cells) >= 2:
        pts = [tuple(int(v) for v in p) for p in cell_to_pixel(cells, scale)]
        draw.line(pts, fill=TRAJECTORY_COLOR, width=max(1, scale // 2), joint="curve")
    return np.asarray(canvas).copy()


def draw_agent(image: np.ndarray, cell: np.ndarray, theta: float, scale: int = 1, length_px: int | None = None) -> np.ndarray:
    """An arrow from the agent's (row, col) cell along heading ``theta`` (rad, CCW from +x;
    on the image it points along (dx, dy) = (cos theta, -sin theta))."""
    canvas, draw = _drawing(image)
    length = length_px or max(6, canvas.height // 30)
    x, y = cell_to_pixel(np.asarray(cell, np.float32), scale)
    ux, uy = float(np.cos(theta)), float(-np.sin(theta))
    tip = (x + length * ux, y + length * uy)
    head = 0.4 * length  # arrow head: 40 % of the shaft, 45-degree barbs
    barbs = [(tip[0] - head * (ux * c - uy * s), tip[1] - head * (uy * c + ux * s)) for c, s in ((0.707, 0.707), (0.707, -0.707))]
    draw.line([(int(x), int(y)), tip], fill=AGENT_COLOR, width=max(1, length // 6))
    draw.polygon([tip, *barbs], fill=AGENT_COLOR)
    return np.asarray(canvas).copy()


def legend_strip(width: int, entries: list[tuple[str, tuple[int, int, int]]], row_height: int = 18) -> np.ndarray:
    """u8 [h, width, 3] white strip with a colour swatch and a label per (label, rgb) entry,
    laid out left to right, wrapping into rows."""
    if width < 40:
        raise UserError(f"viz: legend width {width} is too small (>= 40 pixels)")
    cell_w = 120
    per_row = max(1, width // cell_w)
    rows = (len(entries) + per_row - 1) // per_row
    canvas = Image.new("RGB", (width, max(1, rows) * row_height), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    font = _font(11)
    for i, (label, colour) in enumerate(entries):
        x0, y0 = (i % per_row) * cell_w + 4, (i // per_row) * row_height + 3
        s = row_height - 6
        draw.rectangle((x0, y0, x0 + s, y0 + s), fill=tuple(int(c) for c in colour), outline=(0, 0, 0))
        draw.text((x0 + s + 4, y0 + s), label, fill=(0, 0, 0), font=font, anchor="ls")
    return np.asarray(canvas).copy()


def annotate_map(
    image: np.ndarray,
    *,
    scale: int = 1,
    points: np.ndarray | None = None,
    valid: np.ndarray | None = None,
    trajectory: np.ndarray | None = None,
    pose_cell: np.ndarray | None = None,
    theta: float = 0.0,
    legend: list[tuple[str, tuple[int, int, int]]] | None = None,
) -> np.ndarray:
    """A map image upscaled by ``scale`` with the trajectory, the agent arrow, the labelled
    frontier points (labels in this picture's pixels, above any legend) and a legend strip
    appended below. All overlays are optional."""
    out = upscale(image, scale)
    if trajectory is not None:
        out = draw_trajectory(out, trajectory, scale)
    if pose_cell is not None:
        out = draw_agent(out, pose_cell, theta, scale)
    if points is not None:
        out = draw_frontiers(out, points, valid, scale)
    if legend:
        out = np.concatenate([out, legend_strip(out.shape[1], legend)], axis=0)
    return out
