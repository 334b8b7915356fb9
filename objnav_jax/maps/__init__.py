"""objnav_jax.maps: the jitted map ops, a reusable library (imports only jax and numpy).

Every op is a pure function for one environment; batch it with ``jax.vmap`` at the call
site (or the ``batched_*`` helpers, which pick the faster batching for the backend).
Frames and units are in docs/CONTRACTS.md ("Map cells"): a map of N x M cells of
``resolution_m`` metres has the episode origin at cell (N // 2, M // 2), rows grow towards
-y, columns towards +x.

Semantic map (paper III.A)   ``init_map``, ``fuse``, ``batched_fuse``, ``fuse_reporting`` -> ``MapState``
Value map (III.B)            ``update_value``, ``batched_update_value``, ``observed_mask``
Frontiers (III.C)            ``frontiers`` -> ``Frontiers`` (points [K, 2], sizes [K], valid [K])
Planning (III.D)             ``traversible``, ``geodesic_distance``, ``batched_geodesic_distance``,
                             ``next_action``, ``mark_collision``
Images                       ``semantic_map_image``, ``value_map_image``, ``legend``
"""

from objnav_jax.maps.fusion import batched_fuse, fuse, fuse_reporting
from objnav_jax.maps.frontiers import Frontiers, frontier_cells, frontiers
from objnav_jax.maps.geometry import cell_to_pose_xy, pose_to_cell
from objnav_jax.maps.images import legend, semantic_map_image, value_map_image
from objnav_jax.maps.planning import (
    PlannerParams,
    batched_geodesic_distance,
    dilate,
    geodesic_distance,
    mark_collision,
    next_action,
    traversible,
    traversible_from_masks,
)
from objnav_jax.maps.spec import MapSpec
from objnav_jax.maps.state import CATEGORY_OFFSET, CURRENT, EXPLORED, OBSTACLE, VISITED, MapState, init_map
from objnav_jax.maps.value import batched_update_value, observed_mask, update_value

__all__ = [
    "CATEGORY_OFFSET",
    "CURRENT",
    "EXPLORED",
    "Frontiers",
    "MapSpec",
    "MapState",
    "OBSTACLE",
    "PlannerParams",
    "VISITED",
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
    "legend",
    "mark_collision",
    "next_action",
    "observed_mask",
    "pose_to_cell",
    "semantic_map_image",
    "traversible",
    "traversible_from_masks",
    "update_value",
    "value_map_image",
]
