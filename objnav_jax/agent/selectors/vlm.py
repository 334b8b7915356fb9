"""The paper's frontier choice (III.C): the VLM sees the coloured semantic map, the value map
and the frontier points labelled with their pixel coordinates, and names one point.

Prompt images are drawn from the request's map crop (the explored area and the candidates,
plus a margin, which the agent cuts) upscaled by
``IMAGE_SCALE``; the candidate points are given in those images' pixels (x = column, y = row)
and drawn on the semantic map as labelled red dots. The reply is parsed by the models'
``parse_selected_point`` (snapped to the nearest candidate within ``vlm.snap_tolerance_px``);
a reply that names no candidate (timeout, empty, no point, off the candidates) falls back to the
``value`` choice (with ``agent.value_distance_weight``, as the ``value`` selector) and the reason
is kept. All slots that reselect in a step go in one call.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from objnav_jax.agent.selectors.base import Choice, Needs, SelectRequest, value_index
from objnav_jax.categories import ALL_CATEGORIES, CATEGORY_COLORS, MAP_PALETTE
from objnav_jax.config import Config
from objnav_jax.maps import CATEGORY_OFFSET, semantic_map_image, value_map_image
from objnav_jax.viz import annotate_map, cell_to_pixel

__all__ = ["IMAGE_SCALE", "VlmSelector", "prompt_images", "semantic_info"]

IMAGE_SCALE = 2  # pixels per map cell in the prompt images


def semantic_info(grid_categories: np.ndarray) -> str:
    """The colour legend of the categories present in a map crop (bool [C - 4])."""
    present = [
        f"{ALL_CATEGORIES[k].replace('_', ' ')}: RGB{tuple(CATEGORY_COLORS[k + 1])}" for k in np.flatnonzero(grid_categories)
    ]
    base = "unexplored: white, explored free space: light grey, obstacles: dark grey, trajectory: blue, robot: red"
    return base + ("; objects: " + ", ".join(present) if present else "; no objects mapped yet")


def prompt_images(request: SelectRequest) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """(semantic map u8 [h, w, 3] with labelled points, value map u8 [h, w, 3], candidate
    pixels i32 [K, 2] as (x, y), semantic info) of a request's map crop."""
    crop, info = request.maps, request.info
    local = info.points - np.asarray(crop.origin, np.float32)
    sem = annotate_map(
        np.asarray(semantic_map_image(crop.grid, palette=MAP_PALETTE)), scale=IMAGE_SCALE, points=local, valid=info.valid
    )
    val = annotate_map(np.asarray(value_map_image(crop.value)), scale=IMAGE_SCALE)
    cats = (crop.grid[CATEGORY_OFFSET : CATEGORY_OFFSET + len(ALL_CATEGORIES)] > 0).any(axis=(1, 2))
    return sem, val, cell_to_pixel(local, IMAGE_SCALE), semantic_info(cats)


class VlmSelector:
    """``agent.selector = vlm``: one ``select_frontier`` call per step for all reselecting slots."""

    needs: ClassVar[Needs] = Needs(models=True, vlm=True, value_map=True, map_crop=True)

    def __init__(self, cfg: Config, models):
        from objnav_jax.models.prompts import load_prompts

        self.models = models
        self.prompt = load_prompts(cfg.vlm.prompts_file).select_frontier
        self.tolerance_px = cfg.vlm.snap_tolerance_px
        self.distance_weight = cfg.agent.value_distance_weight

    @classmethod
    def from_context(cls, ctx) -> VlmSelector:
        return cls(ctx.cfg, ctx.models)

    def choose(self, requests: Sequence[SelectRequest]) -> list[Choice]:
        asked = [r for r in requests if r.info.valid.any()]
        images = {r.slot: prompt_images(r) for r in asked}
        replies = []
        if asked:
            replies = self.models.select_frontier(
                [images[r.slot][0] for r in asked],
                [images[r.slot][1] for r in asked],
                [[tuple(map(float, p)) for p in images[r.slot][2][r.info.valid]] for r in asked],
                [images[r.slot][3] for r in asked],
                self.prompt,
                targets=[r.category for r in asked],
            )
        by_slot = {r.slot: reply for r, reply in zip(asked, replies)}
        from objnav_jax.models.parsing import parse_selected_point

        out = []
        for r in requests:
            if r.slot not in by_slot:
                out.append(Choice(None))
                continue
            reply = by_slot[r.slot]
            valid_idx = np.flatnonzero(r.info.valid)
            parsed = parse_selected_point(reply, [tuple(p) for p in images[r.slot][2][valid_idx]], self.tolerance_px)
            if parsed.index is not None:
                out.append(Choice(int(valid_idx[parsed.index]), True, reply, None))
            else:
                out.append(Choice(value_index(r.info, self.distance_weight), True, reply, parsed.reason))
        return out
