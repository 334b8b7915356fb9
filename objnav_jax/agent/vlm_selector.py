"""The paper's frontier choice (III.C): the VLM sees the coloured semantic map, the value map
and the frontier points labelled with their pixel coordinates, and names one point.

Prompt images are cropped to the explored area (plus a margin) and upscaled by
``IMAGE_SCALE``; the candidate points are given in those images' pixels (x = column, y = row)
and drawn on the semantic map as labelled red dots. The reply is parsed by the models'
``parse_selected_point`` (snapped to the nearest candidate within ``vlm.snap_tolerance_px``);
a reply that names no candidate (timeout, empty, no point, off the candidates) falls back to the
``value`` choice and the reason is kept. All slots that reselect in a step go in one call.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from objnav_jax.agent.selectors import Choice, FrontierInfo, SelectRequest, value_index
from objnav_jax.categories import CATEGORIES, CATEGORY_COLORS, MAP_PALETTE
from objnav_jax.config import Config
from objnav_jax.maps import semantic_map_image, value_map_image
from objnav_jax.viz import annotate_map, cell_to_pixel

__all__ = ["IMAGE_SCALE", "VlmSelector", "semantic_info"]

IMAGE_SCALE = 2  # pixels per map cell in the prompt images
MARGIN_CELLS = 10


def semantic_info(grid_categories: np.ndarray) -> str:
    """The colour legend of the categories present in a map crop (bool [16])."""
    present = [
        f"{CATEGORIES[k].replace('_', ' ')}: RGB{tuple(CATEGORY_COLORS[k + 1])}" for k in np.flatnonzero(grid_categories)
    ]
    base = "unexplored: white, explored free space: light grey, obstacles: dark grey, trajectory: blue, robot: red"
    return base + ("; objects: " + ", ".join(present) if present else "; no objects mapped yet")


class VlmSelector:
    """``agent.selector = vlm``: one ``select_frontier`` call per step for all reselecting slots."""

    needs_images = True

    def __init__(self, cfg: Config, models):
        from objnav_jax.models.prompts import load_prompts

        self.models = models
        self.prompt = load_prompts(cfg.vlm.prompts_file).select_frontier
        self.tolerance_px = cfg.vlm.snap_tolerance_px

    def prompt_images(self, agent, slot: int, info: FrontierInfo) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
        """(semantic map u8 [h, w, 3] with labelled points, value map u8 [h, w, 3], candidate
        pixels i32 [K, 2] as (x, y), semantic info) of one slot."""
        st = agent.states[slot]
        n, m = agent.spec.rows, agent.spec.cols
        box = agent._box[slot]
        pts = info.points
        lo = np.floor(np.minimum(box[:2], pts[info.valid].min(0) if info.valid.any() else box[:2])).astype(int)
        hi = np.ceil(np.maximum(box[2:], pts[info.valid].max(0) if info.valid.any() else box[2:])).astype(int)
        r0, c0 = max(lo[0] - MARGIN_CELLS, 0), max(lo[1] - MARGIN_CELLS, 0)
        r1, c1 = min(hi[0] + MARGIN_CELLS + 1, n), min(hi[1] + MARGIN_CELLS + 1, m)
        grid = np.asarray(st.maps.grid[:, r0:r1, c0:c1])
        value = np.asarray(st.maps.value[r0:r1, c0:c1])
        local = pts - np.array([r0, c0], np.float32)
        sem = annotate_map(np.asarray(semantic_map_image(grid, palette=MAP_PALETTE)), scale=IMAGE_SCALE, points=local, valid=info.valid)
        val = annotate_map(np.asarray(value_map_image(value)), scale=IMAGE_SCALE)
        pixels = cell_to_pixel(local, IMAGE_SCALE)
        cats = (grid[4 : 4 + len(CATEGORIES)] > 0).any(axis=(1, 2))
        return sem, val, pixels, semantic_info(cats)

    def choose(self, requests: Sequence[SelectRequest]) -> list[Choice]:
        asked = [r for r in requests if r.info.valid.any()]
        replies = []
        if asked:
            replies = self.models.select_frontier(
                [r.images[0] for r in asked],
                [r.images[1] for r in asked],
                [[tuple(map(float, p)) for p in r.images[2][r.info.valid]] for r in asked],
                [r.images[3] for r in asked],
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
            parsed = parse_selected_point(reply, [tuple(p) for p in r.images[2][valid_idx]], self.tolerance_px)
            if parsed.index is not None:
                out.append(Choice(int(valid_idx[parsed.index]), True, reply, None))
            else:
                out.append(Choice(value_index(r.info), True, reply, parsed.reason))
        return out
