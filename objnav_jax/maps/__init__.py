"""objnav_jax.maps: the jitted map ops of zero-shot object navigation, a library on its own.

It imports only jax and numpy (``pip install objnav-jax``, no extras). This module is the whole
public surface; the ``_``-prefixed modules are internals. docs/maps-api.md documents every name
with shapes, dtypes, units, cost and an example; ``examples/maps_quickstart.py`` runs them all.

Every op is a pure function of one environment; batch it with ``jax.vmap`` (custom batching
rules make fusion, value updates and frontiers loop in place over the batch) or the
``batched_*`` helpers. Static arguments: the ``MapSpec`` comes first, every other static
argument is keyword-only. Bad shapes, dtypes and static values raise :class:`MapInputError`
(a ``ValueError``) with a one-line message, at trace time.

Frames: a map of N x M cells of ``resolution_m`` metres has the episode origin at cell
(N // 2, M // 2); rows grow towards -y, columns towards +x; theta is CCW from +x.

Semantic map (paper III.A)   ``init_map``, ``fuse``, ``fuse_reporting``, ``batched_fuse`` -> ``MapState``
Value map (III.B)            ``update_value``, ``batched_update_value``, ``observed_mask``
Frontiers (III.C)            ``frontiers`` -> ``Frontiers``, ``frontier_cells``
Planning (III.D)             ``traversible_from_masks``, ``dilate``, ``geodesic_distance``,
                             ``batched_geodesic_distance``, ``next_action``, ``mark_collision``
Frames                       ``pose_to_cell``, ``cell_to_pose_xy``
Images                       ``semantic_map_image``, ``value_map_image``, ``legend``, ``DEFAULT_PALETTE``
"""

from objnav_jax.maps._checks import MapInputError
from objnav_jax.maps._frontiers import Frontiers, frontier_cells, frontiers
from objnav_jax.maps._fusion import batched_fuse, fuse, fuse_reporting
from objnav_jax.maps._geodesic import batched_geodesic_distance, geodesic_distance
from objnav_jax.maps._geometry import cell_to_pose_xy, pose_to_cell
from objnav_jax.maps._images import DEFAULT_PALETTE, Palette, legend, semantic_map_image, value_map_image
from objnav_jax.maps._planning import (
    MOVE_FORWARD,
    STOP,
    TURN_LEFT,
    TURN_RIGHT,
    PlannerParams,
    dilate,
    mark_collision,
    next_action,
    traversible_from_masks,
)
from objnav_jax.maps._spec import MapSpec
from objnav_jax.maps._state import CATEGORY_OFFSET, CURRENT, EXPLORED, OBSTACLE, VISITED, MapState, init_map
from objnav_jax.maps._value import ValueMode, batched_update_value, observed_mask, update_value

__all__ = [
    # types
    "Frontiers",
    "MapInputError",
    "MapSpec",
    "MapState",
    "Palette",
    "PlannerParams",
    "ValueMode",
    # channels of MapState.grid
    "CATEGORY_OFFSET",
    "CURRENT",
    "EXPLORED",
    "OBSTACLE",
    "VISITED",
    # action codes of next_action
    "MOVE_FORWARD",
    "STOP",
    "TURN_LEFT",
    "TURN_RIGHT",
    # ops
    "batched_fuse",
    "batched_geodesic_distance",
    "batched_update_value",
    "cell_to_pose_xy",
    "dilate",
    "frontier_cells",
    "frontiers",
    "fuse",
    "fuse_reporting",
    "geodesic_distance",
    "init_map",
    "mark_collision",
    "next_action",
    "observed_mask",
    "pose_to_cell",
    "traversible_from_masks",
    "update_value",
    # images
    "DEFAULT_PALETTE",
    "legend",
    "semantic_map_image",
    "value_map_image",
]
