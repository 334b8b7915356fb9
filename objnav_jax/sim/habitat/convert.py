"""habitat-sim sensor output and agent states -> our Observation fields (numpy, no habitat_sim).

* RGB: habitat-sim's ``COLOR`` sensor gives uint8 [H, W, 4] (RGBA); the alpha channel is
  dropped (habitat-lab's ``HabitatSimRGBSensor``).
* Depth: float32 [H, W] or [H, W, 1] z-depth in metres, clipped to
  ``[min_depth, max_depth]`` (``HabitatSimDepthSensor`` with ``normalize_depth: false``),
  except where no surface was seen (0 stays 0: no reading).
* Semantic: uint32/int [H, W] (or [H, W, 1]) semantic ids; the instance channel keeps them
  (as int32), the category channel maps them through a lookup table from
  ``semantics.category_lookup`` (ids past its end are 0).
* Pose: habitat-lab's EpisodicGPSSensor and EpisodicCompassSensor re-expressed in the episode
  frame of sim.types: ``x = gps[0]``, ``y = -gps[1]``, ``theta = compass``.

Quaternions are [x, y, z, w] (episode files, ``quaternion.as_float_array`` gives [w, x, y, z]:
convert before calling).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "convert_depth",
    "convert_rgb",
    "convert_semantic",
    "distance_to_footprints",
    "episode_pose",
    "quat_rotate",
]


def convert_rgb(rgba: np.ndarray) -> np.ndarray:
    """uint8 [H, W, 3] from habitat-sim's uint8 [H, W, 4] (or [H, W, 3])."""
    rgba = np.asarray(rgba)
    if rgba.ndim != 3 or rgba.shape[2] not in (3, 4):
        raise ValueError(f"rgb: expected [H, W, 3|4], got shape {rgba.shape}")
    return np.ascontiguousarray(rgba[:, :, :3], dtype=np.uint8)


def convert_depth(depth: np.ndarray, min_depth_m: float, max_depth_m: float) -> np.ndarray:
    """float32 [H, W] metres clipped to [min_depth_m, max_depth_m], from [H, W] or [H, W, 1];
    0 where habitat-sim saw no surface (it renders 0 through holes in a mesh). habitat-lab
    clips those to min_depth_m too, which puts an obstacle half a metre in front of the agent;
    here they stay 0, which map fusion ignores (as SemExp and L3MVN ignore zero depth)."""
    depth = np.asarray(depth, dtype=np.float32)
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[:, :, 0]
    if depth.ndim != 2:
        raise ValueError(f"depth: expected [H, W] or [H, W, 1], got shape {depth.shape}")
    clipped = np.clip(depth, np.float32(min_depth_m), np.float32(max_depth_m))
    return np.where(depth > 0, clipped, np.float32(0.0))


def convert_semantic(semantic: np.ndarray, lookup: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(category int32 [H, W], instance int32 [H, W]) from semantic ids [H, W] or [H, W, 1];
    ``lookup`` is int32 [K]: semantic id -> category id."""
    ids = np.asarray(semantic)
    if ids.ndim == 3 and ids.shape[2] == 1:
        ids = ids[:, :, 0]
    if ids.ndim != 2:
        raise ValueError(f"semantic: expected [H, W] or [H, W, 1], got shape {ids.shape}")
    ids = ids.astype(np.int64)
    inside = (ids >= 0) & (ids < lookup.shape[0])
    category = np.where(inside, lookup[np.where(inside, ids, 0)], 0).astype(np.int32)
    return category, ids.astype(np.int32)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of [x, y, z, w] quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        dtype=np.float64,
    )


def _quat_inv(q: np.ndarray) -> np.ndarray:
    return np.array([-q[0], -q[1], -q[2], q[3]], dtype=np.float64) / float(np.dot(q, q))


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """float64 [3]: ``v`` rotated by the [x, y, z, w] quaternion ``q`` (q v q^-1)."""
    q = np.asarray(q, dtype=np.float64)
    vq = np.array([v[0], v[1], v[2], 0.0], dtype=np.float64)
    return _quat_mul(_quat_mul(q, vq), _quat_inv(q))[:3]


def episode_pose(
    position: np.ndarray, rotation: np.ndarray, start_position: np.ndarray, start_rotation: np.ndarray
) -> np.ndarray:
    """float32 [3] (x, y, theta) in the episode frame from world position [3] and [x, y, z, w]
    rotation, exactly as habitat-lab's EpisodicGPSSensor (dimensionality 2) and
    EpisodicCompassSensor compute gps and compass."""
    start_rotation = np.asarray(start_rotation, dtype=np.float64)
    local = quat_rotate(
        _quat_inv(start_rotation), np.asarray(position, np.float64) - np.asarray(start_position, np.float64)
    )
    gps = (-local[2], local[0])
    heading = quat_rotate(_quat_mul(_quat_inv(np.asarray(rotation, np.float64)), start_rotation), np.array([0.0, 0.0, -1.0]))
    compass = np.arctan2(heading[0], -heading[2])  # cartesian_to_polar(-h[2], h[0])[1]
    return np.array([gps[0], -gps[1], compass], dtype=np.float32)


def distance_to_footprints(position: np.ndarray, centers: np.ndarray, half_sizes: np.ndarray) -> float:
    """Horizontal (x-z) metres from ``position`` [3] to the nearest of K axis-aligned object
    footprints given by world ``centers`` [K, 3] and ``half_sizes`` [K, 3] (0 inside one;
    a zero half size is the object's position). inf when K = 0."""
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    if centers.shape[0] == 0:
        return float("inf")
    half = np.abs(np.asarray(half_sizes, dtype=np.float64).reshape(-1, 3))
    p = np.asarray(position, dtype=np.float64)
    gap = np.maximum(np.abs(p[[0, 2]] - centers[:, [0, 2]]) - half[:, [0, 2]], 0.0)
    return float(np.min(np.hypot(gap[:, 0], gap[:, 1])))
