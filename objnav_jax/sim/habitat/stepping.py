"""habitat-lab's ``allow_sliding: False`` step, computed robustly from habitat-sim's navmesh.

ObjectNav (``objectnav_hm3d.yaml``) moves the agent along its heading until the move would
leave the navmesh, and stops there (no sliding along the wall); the step counts as a collision
when it ends short. habitat-sim implements this in ``PathFinder.try_step_no_sliding``. In the
habitat-sim of this project's CI (upstream master 57ee494, Recast 1.6.0) that function finds
the first navmesh wall edge the step crosses, and a start that lies *on* a wall edge (where
the previous blocked step left the agent) crosses it at once: from there every step whose
direction does not cross the edge's far side is blocked too, even steps away from the wall.
Measured on an exported home: from such a point 9 of 12 headings moved 0 m, and the agent
of ``nearest`` stayed there for 470 steps.

:func:`no_sliding_step` gives the same semantics from the sliding ``try_step`` (Detour's
``moveAlongSurface``), which has no such case: the largest fraction ``t`` of the step whose
straight sub-step ``try_step`` leaves unchanged, by bisection to ``0.25 m / 2^12`` (0.06 mm).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["no_sliding_step"]

BISECTIONS = 12
STRAIGHT_TOL_M = 1e-4  # horizontal distance within which try_step "did not slide"


def _straight(pathfinder: Any, start: np.ndarray, target: np.ndarray) -> tuple[bool, np.ndarray]:
    end = np.asarray(pathfinder.try_step(start, target), np.float32)
    return bool(np.hypot(*(end - target)[[0, 2]]) <= STRAIGHT_TOL_M), end


def no_sliding_step(pathfinder: Any, start: Any, end: Any) -> np.ndarray:
    """float32 [3]: where a straight move from ``start`` towards ``end`` (world xyz) stops on
    ``pathfinder``'s navmesh (a ``habitat_sim.nav.PathFinder``), on the navmesh surface."""
    start = np.asarray(start, np.float32)
    end = np.asarray(end, np.float32)
    ok, reached = _straight(pathfinder, start, end)
    if ok:
        return reached
    lo, hi, best = 0.0, 1.0, start
    for _ in range(BISECTIONS):
        mid = (lo + hi) / 2
        ok, reached = _straight(pathfinder, start, start + np.float32(mid) * (end - start))
        if ok:
            lo, best = mid, reached
        else:
            hi = mid
    return best
