"""``agent.selector: oracle``: a privileged frontier choice, the headroom of frontier selection.

Not a method: it reads the simulator's ground truth (procedural backend only). Among the same
candidate frontiers the other selectors see, it takes the one of least

    path from the agent to the frontier (the agent's planner, metres)
    + true geodesic from the frontier to the nearest goal view point (the metric's field, metres)

so its SPL bounds what any selector choosing among these frontiers, with this planner and
stopping rule, can gain over ``nearest``. Frontier points are map cells in the episode frame;
:func:`map_cells_to_world` takes them to the habitat world frame (y up) through the episode's
start pose, the inverse of the simulator's episode pose.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from objnav_jax.agent.selectors.base import Choice, SelectRequest
from objnav_jax.maps import MapSpec
from objnav_jax.sim.procedural.env import yaw_from_quaternion
from objnav_jax.sim.procedural.scene import CELL_M, GRID_CELLS, world_to_cell
from objnav_jax.sim.types import Episode

__all__ = ["LOOKUP_RADIUS_M", "OracleSelector", "map_cells_to_world"]

LOOKUP_RADIUS_M = 0.3  # a frontier point takes the least finite field value within this (metres)


def map_cells_to_world(spec: MapSpec, episode: Episode, cells: np.ndarray) -> np.ndarray:
    """f32 [K, 2] fine map (row, col) of ``episode``'s map -> f64 [K, 2] world (x, z) metres."""
    cells = np.asarray(cells, np.float64)
    px = (cells[:, 1] - spec.cols // 2) * spec.resolution_m  # forward at the start
    py = (spec.rows // 2 - cells[:, 0]) * spec.resolution_m  # left at the start
    yaw = yaw_from_quaternion(episode.start_rotation)
    s, c = math.sin(yaw), math.cos(yaw)
    # the episode pose is (px, py) = M (dx, dz) with M = [[-s, -c], [-c, s]], and M M = I
    dx, dz = -px * s - py * c, -px * c + py * s
    return np.stack([episode.start_position[0] + dx, episode.start_position[2] + dz], axis=1)


class OracleSelector:
    """``truth(slot) -> distance_field f32 [N, M]`` of the slot's episode, from the simulator;
    the requests carry the episode."""

    needs_maps = False

    def __init__(self, spec: MapSpec, truth: Callable[[int], np.ndarray]):
        self.spec = spec
        self.truth = truth
        self.radius = max(1, round(LOOKUP_RADIUS_M / CELL_M))

    def to_goal_m(self, episode: Episode, field: np.ndarray, points: np.ndarray) -> np.ndarray:
        """f64 [K]: true geodesic metres from each map point to the goal (inf: none near)."""
        xz = map_cells_to_world(self.spec, episode, points)
        row, col = (np.floor(v).astype(np.int64) for v in world_to_cell(xz[:, 0], xz[:, 1]))
        out = np.full(len(points), np.inf)
        r = self.radius
        for k, (i, j) in enumerate(zip(row, col)):
            if -r <= i < GRID_CELLS + r and -r <= j < GRID_CELLS + r:
                window = field[max(i - r, 0) : i + r + 1, max(j - r, 0) : j + r + 1]
                out[k] = float(window.min())
        return out

    def choose(self, requests: Sequence[SelectRequest]) -> list[Choice]:
        out = []
        for r in requests:
            info = r.info
            if not info.valid.any():
                out.append(Choice(None))
                continue
            cost = np.where(info.valid, info.dist_m + self.to_goal_m(r.episode, self.truth(r.slot), info.points), np.inf)
            if not np.isfinite(cost).any():  # no frontier near a reachable cell: the nearest one
                cost = np.where(info.valid, info.dist_m, np.inf)
            out.append(Choice(int(np.argmin(cost))))
        return out
