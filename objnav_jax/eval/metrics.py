"""Episode metrics with habitat-lab's semantics (``habitat/tasks/nav/nav.py``), host-side.

Correspondence with habitat-lab's measures (``objectnav_hm3d.yaml``: DistanceToGoal with
``distance_to: VIEW_POINTS``, Success with ``success_distance: 0.1``, SPL, SoftSPL;
``environment.max_episode_steps: 500``):

* ``reset`` is ``reset_metric`` of every measure: the distance to goal at the start
  position is ``d_start`` (SPL's ``_start_end_episode_distance``, the simulator's geodesic
  distance, not the file's ``info.geodesic_distance``); the path length is 0.
* ``update`` is one ``Env.step``: the action is applied first, then every measure's
  ``update_metric`` runs with the new agent position. Path length adds the 3-D euclidean
  norm of the move (``SPL._euclidean_distance``); STOP sets ``is_stop_called`` and does not
  move the agent.
* The episode ends when STOP is called or after ``max_steps`` actions (``Env._past_limit``:
  ``max_episode_steps <= elapsed_steps``). A STOP as the 500th action still counts as called;
  an episode that runs out of steps has ``stop_called = False`` and fails.
* Success (habitat rule) = ``stop_called and d_final < success_distance_m`` (strict, as in
  ``Success.update_metric``), ``d_final`` being the last distance to the view points.
  The paper's rule ("terminate ... in the range of object within 1 meter") replaces it with
  ``stop_called and distance_to_object <= paper_success_distance_m``, the horizontal distance
  to the goal object's surface (``BatchedEnv.distances_to_objects``).
* SPL = ``success * d_start / max(d_start, path_length)``;
  SoftSPL = ``max(0, 1 - d_final / d_start) * d_start / max(d_start, path_length)``
  (SoftSPL's soft success ignores STOP and the success rule, as in habitat-lab).

Degenerate starts habitat-lab does not define (it divides by ``d_start``): with
``d_start == 0`` the efficiency ratio is 1 and the soft success is 1; with ``d_start``
infinite (goal unreachable) SPL and SoftSPL are 0.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from objnav_jax.sim.types import ACTION_STOP

__all__ = ["EpisodeMetrics", "is_success"]


def is_success(
    stop_called: bool,
    distance_to_goal: float,
    distance_to_object: float,
    success_rule: Literal["habitat", "paper"],
    success_distance_m: float,
    paper_success_distance_m: float,
) -> bool:
    """habitat-lab's Success (STOP and ``distance_to_goal < success_distance_m``) or the
    paper's rule (STOP and ``distance_to_object <= paper_success_distance_m``); metres."""
    if success_rule == "habitat":
        return bool(stop_called and distance_to_goal < success_distance_m)
    if success_rule == "paper":
        return bool(stop_called and distance_to_object <= paper_success_distance_m)
    raise ValueError(f"unknown success_rule {success_rule!r}")


class EpisodeMetrics:
    """Accumulates one episode's measures from per-step agent states (world frame, metres).

    ``max_steps`` is habitat-lab's ``environment.max_episode_steps``: after that many
    ``update`` calls, or after a STOP, the episode is ``done`` and further updates raise.
    """

    def __init__(self, max_steps: int = 500) -> None:
        if max_steps < 1:
            raise ValueError(f"max_steps must be positive, got {max_steps}")
        self.max_steps = int(max_steps)
        self._position: np.ndarray | None = None

    def reset(self, start_position: np.ndarray, distance_to_goal: float, distance_to_object: float) -> None:
        """Start an episode: agent at ``start_position`` (float [3], world xyz), geodesic
        ``distance_to_goal`` to the nearest view point and ``distance_to_object`` (metres)."""
        self._position = np.asarray(start_position, dtype=np.float64).reshape(3)
        self._start_distance = float(distance_to_goal)
        self._distance_to_goal = float(distance_to_goal)
        self._distance_to_object = float(distance_to_object)
        self._path_length = 0.0
        self._num_steps = 0
        self._stop_called = False
        self._trace = [float(distance_to_goal)]

    @property
    def done(self) -> bool:
        """STOP was called or ``max_steps`` actions were taken."""
        self._check_reset()
        return self._stop_called or self._num_steps >= self.max_steps

    def update(self, position: np.ndarray, distance_to_goal: float, distance_to_object: float, action: int) -> None:
        """Record one step: ``action`` (int, sim.types actions) was applied and the agent is
        now at ``position`` (float [3], world xyz) with the given distances (metres)."""
        if self.done:
            raise RuntimeError("EpisodeMetrics.update after the episode ended (stop or max_steps)")
        position = np.asarray(position, dtype=np.float64).reshape(3)
        self._path_length += float(np.linalg.norm(position - self._position, ord=2))
        self._position = position
        self._distance_to_goal = float(distance_to_goal)
        self._distance_to_object = float(distance_to_object)
        self._num_steps += 1
        self._stop_called = self._stop_called or int(action) == ACTION_STOP
        self._trace.append(float(distance_to_goal))

    def result(
        self,
        success_rule: Literal["habitat", "paper"] = "habitat",
        success_distance_m: float = 0.1,
        paper_success_distance_m: float = 1.0,
    ) -> dict:
        """The episode's measures as plain Python values:
        success (0.0/1.0), spl, soft_spl, distance_to_goal (final, m), distance_to_object
        (final, m), start_distance_to_goal (m), path_length (m), num_steps, stop_called,
        distance_trace (distance to goal at reset and after every step, m)."""
        self._check_reset()
        success = is_success(
            self._stop_called,
            self._distance_to_goal,
            self._distance_to_object,
            success_rule,
            success_distance_m,
            paper_success_distance_m,
        )
        d0 = self._start_distance
        if not math.isfinite(d0):
            efficiency, soft_success = 0.0, 0.0
        elif d0 == 0.0:
            efficiency, soft_success = 1.0, 1.0
        else:
            efficiency = d0 / max(d0, self._path_length)
            soft_success = max(0.0, 1.0 - self._distance_to_goal / d0)
        return {
            "success": float(success),
            "spl": float(success) * efficiency,
            "soft_spl": soft_success * efficiency,
            "distance_to_goal": self._distance_to_goal,
            "distance_to_object": self._distance_to_object,
            "start_distance_to_goal": d0,
            "path_length": self._path_length,
            "num_steps": self._num_steps,
            "stop_called": self._stop_called,
            "distance_trace": list(self._trace),
        }

    def _check_reset(self) -> None:
        if self._position is None:
            raise RuntimeError("EpisodeMetrics used before reset")
