"""Pictures of finished episodes: a PNG of the final top-down map (semantic map with the
trajectory, the last frontiers and the chosen goals, beside the value map) for the first
``eval.num_pictures`` episodes, and an animated GIF of the first episode (``eval.animation``).

Files: ``OUT/pictures/<index>_<episode_id>.png`` and ``OUT/pictures/<index>_<episode_id>.gif``
(index: the episode's position in the run). Pictures are cropped to the explored area.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from objnav_jax.config import Config
from objnav_jax.agent.map_config import map_spec
from objnav_jax.categories import MAP_PALETTE
from objnav_jax.maps import legend, pose_to_cell, semantic_map_image, value_map_image
from objnav_jax.viz import annotate_map, cell_to_pixel

__all__ = ["PictureHook", "episode_picture"]

GOAL_COLOR = (255, 0, 255)  # chosen frontier goals
MARGIN_CELLS = 10
GIF_EVERY = 2  # animation: one frame per this many steps


def _crop_box(grid: np.ndarray) -> tuple[int, int, int, int]:
    explored = grid[1] > 0
    rows, cols = np.flatnonzero(explored.any(1)), np.flatnonzero(explored.any(0))
    if len(rows) == 0:
        return 0, 0, grid.shape[1], grid.shape[2]
    r0, r1 = max(rows[0] - MARGIN_CELLS, 0), min(rows[-1] + MARGIN_CELLS + 1, grid.shape[1])
    c0, c1 = max(cols[0] - MARGIN_CELLS, 0), min(cols[-1] + MARGIN_CELLS + 1, grid.shape[2])
    return int(r0), int(c0), int(r1), int(c1)


def episode_picture(
    grid: np.ndarray,
    value: np.ndarray,
    trajectory_cells: np.ndarray,
    frontier_cells: np.ndarray,
    goal_cells: np.ndarray,
    scale: int = 2,
) -> np.ndarray:
    """u8 [H, W, 3]: the annotated semantic map (left) and the value map (right).

    grid u8 [C, N, M], value f32 [N, M]; trajectory / frontier / goal cells f32 [*, 2] (row, col)."""
    r0, c0, r1, c1 = _crop_box(grid)
    off = np.array([r0, c0], np.float32)
    sem = np.asarray(semantic_map_image(grid, palette=MAP_PALETTE))[r0:r1, c0:c1]
    traj = np.asarray(trajectory_cells, np.float32).reshape(-1, 2) - off
    pts = np.asarray(frontier_cells, np.float32).reshape(-1, 2) - off
    left = annotate_map(sem, scale=scale, trajectory=traj, points=pts if len(pts) else None)
    canvas = Image.fromarray(left)
    draw, arm = ImageDraw.Draw(canvas), 2 * scale
    for x, y in cell_to_pixel(np.asarray(goal_cells, np.float32).reshape(-1, 2) - off, scale):  # tilted crosses
        for sx in (-1, 1):
            draw.line([(x - arm, y - sx * arm), (x + arm, y + sx * arm)], fill=GOAL_COLOR, width=max(1, scale // 2))
    left = np.asarray(canvas)
    right = annotate_map(np.asarray(value_map_image(value))[r0:r1, c0:c1], scale=scale)
    gap = np.full((left.shape[0], 4, 3), 255, np.uint8)
    body = np.concatenate([left, gap, right], axis=1)
    from objnav_jax.viz import legend_strip

    return np.concatenate([body, legend_strip(body.shape[1], legend(grid.shape[0], palette=MAP_PALETTE))], axis=0)


def _cells(cfg: Config, poses: list) -> np.ndarray:
    """Episode-frame poses [T, 3] -> fine map cells f32 [T, 2] (row, col)."""
    return np.asarray(pose_to_cell(map_spec(cfg), np.asarray(poses, np.float32).reshape(-1, 3)))


def _name(index: int, episode_id: str) -> str:
    return f"{index:04d}_" + re.sub(r"[^A-Za-z0-9._-]", "_", str(episode_id))


class PictureHook:
    """Runner hook: collects poses of the pictured episodes, writes their files at the end."""

    def __init__(self, cfg: Config, out_dir: str | Path):
        self.cfg = cfg
        self.dir = Path(out_dir) / "pictures"
        self.num = cfg.eval.num_pictures
        self.animate = cfg.eval.animation != "none"

    def _wanted(self, run) -> bool:
        return run.index < self.num or (self.animate and run.index == 0)

    def on_step(self, evaluator, slot: int, run, obs) -> None:
        if not self._wanted(run):
            return
        if not run.poses:
            run.poses.append(run.start_pose)
        run.poses.append(np.asarray(obs.pose[slot]).tolist())
        if self.animate and run.index == 0 and len(run.poses) % GIF_EVERY == 0:
            grid, value, frontiers, goals = evaluator.agent.picture_inputs(slot)
            run.frames.append(episode_picture(grid, value, _cells(self.cfg, run.poses), frontiers, goals, 1))

    def on_end(self, evaluator, slot: int, run) -> None:
        if not self._wanted(run):
            return
        self.dir.mkdir(parents=True, exist_ok=True)
        grid, value, frontiers, goals = evaluator.agent.picture_inputs(slot)
        image = episode_picture(grid, value, _cells(self.cfg, run.poses), frontiers, goals)
        name = _name(run.index, run.episode.episode_id)
        if run.index < self.num:
            Image.fromarray(image).save(self.dir / f"{name}.png")
        if self.animate and run.index == 0 and run.frames:
            import imageio.v2 as imageio

            h = max(f.shape[0] for f in run.frames)
            w = max(f.shape[1] for f in run.frames)
            frames = [np.pad(f, ((0, h - f.shape[0]), (0, w - f.shape[1]), (0, 0)), constant_values=255) for f in run.frames]
            ext = "mp4" if self.cfg.eval.animation == "mp4" else "gif"
            try:
                imageio.mimsave(str(self.dir / f"{name}.{ext}"), frames, duration=0.1)
            except (ValueError, RuntimeError, ImportError):  # no mp4 writer installed: a GIF instead
                imageio.mimsave(str(self.dir / f"{name}.gif"), frames, duration=0.1)
