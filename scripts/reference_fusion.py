"""Reference implementations of semantic map fusion, for tests and benchmarks only.

* :func:`fuse_numpy`: one environment in numpy, written the way VLFM / L3MVN / SemExp write it
  (back-project every pixel, transform to the world, index the full map), with the semantics of
  ``objnav_jax.maps._fusion`` (see its module docstring), float64 geometry.
* :class:`TorchSemExpFusion`: a batched torch module in the style of SemExp's
  ``Semantic_Mapping`` (model.py, envs/utils/depth_utils.py): point cloud -> egocentric voxel
  grid (SemExp's: forward range x twice the lateral range x height bins) with a scatter-add
splat -> height sums -> rotate and translate the egocentric view onto
  the full map with ``affine_grid`` / ``grid_sample`` -> max with the map.
"""

from __future__ import annotations

import math

import numpy as np

from objnav_jax.maps import CATEGORY_OFFSET, CURRENT, EXPLORED, OBSTACLE, VISITED, MapSpec

__all__ = ["TorchSemExpFusion", "fuse_numpy", "synthetic_observation", "view_cone_numpy"]


def _column_free_depth(spec: MapSpec, depth: np.ndarray) -> np.ndarray:
    f = spec.focal_px
    cy = (spec.height - 1) / 2.0
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(depth) & (depth > 0) & (depth <= spec.max_depth_m)
    z = np.where(valid, depth, 0.0).astype(np.float64)
    height = spec.camera_height_m + z * ((cy - np.arange(spec.height))[:, None] / f)
    obstacle = (
        valid
        & (z < spec.max_depth_m)
        & (height >= spec.obstacle_min_height_m)
        & (height <= spec.obstacle_max_height_m)
    )
    nearest = np.where(obstacle, z, np.inf).min(axis=0)
    return np.minimum(z.max(axis=0), nearest)


def view_cone_numpy(spec: MapSpec, depth: np.ndarray, pose: np.ndarray, box=None):
    """(seen bool, angle f64) over ``box`` = (r0, r1, c0, c1) of the map (default: all of it)."""
    r0, r1, c0, c1 = box or (0, spec.rows, 0, spec.cols)
    f = spec.focal_px
    cx = (spec.width - 1) / 2.0
    free = _column_free_depth(spec, depth)
    rows = np.arange(r0, r1, dtype=np.float64)[:, None] + 0.5
    cols = np.arange(c0, c1, dtype=np.float64)[None, :] + 0.5
    dx = (cols - spec.cols // 2) * spec.resolution_m - pose[0]
    dy = (spec.rows // 2 - rows) * spec.resolution_m - pose[1]
    z = dx * math.cos(pose[2]) + dy * math.sin(pose[2])
    x = dx * math.sin(pose[2]) - dy * math.cos(pose[2])
    safe = np.where(z > 0, z, 1.0)
    u = cx + f * x / safe
    in_fov = (z > 0) & (u >= -0.5) & (u <= spec.width - 0.5)
    column = np.clip(np.round(u), 0, spec.width - 1).astype(np.int64)
    return in_fov & (z <= free[column]), np.arctan2(x, safe)


def fuse_numpy(spec: MapSpec, grid: np.ndarray, depth: np.ndarray, semantic: np.ndarray, pose: np.ndarray):
    """uint8 [C, N, M] map -> the map after one observation (a new array).

    The free-space cone is evaluated over the bounding box of the sensor range (as VLFM's
    fog-of-war update does over its local crop), everything else over the full map."""
    grid = grid.copy()
    f = spec.focal_px
    cx, cy = (spec.width - 1) / 2.0, (spec.height - 1) / 2.0
    pose = np.asarray(pose, np.float64)
    v, u = np.mgrid[0 : spec.height, 0 : spec.width]
    with np.errstate(invalid="ignore"):
        hit = np.isfinite(depth) & (depth > 0) & (depth < spec.max_depth_m)
    z = depth[hit].astype(np.float64)
    x_cam = (u[hit] - cx) * z / f
    height = spec.camera_height_m + (cy - v[hit]) * z / f
    label = semantic[hit]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    wx = pose[0] + z * c + x_cam * s
    wy = pose[1] + z * s - x_cam * c
    row = np.floor(spec.rows // 2 - wy / spec.resolution_m).astype(np.int64)
    col = np.floor(spec.cols // 2 + wx / spec.resolution_m).astype(np.int64)
    inside = (row >= 0) & (row < spec.rows) & (col >= 0) & (col < spec.cols)
    row, col, height, label = row[inside], col[inside], height[inside], label[inside]
    grid[EXPLORED, row, col] = 1
    obstacle = (height >= spec.obstacle_min_height_m) & (height <= spec.obstacle_max_height_m)
    grid[OBSTACLE, row[obstacle], col[obstacle]] = 1
    labelled = (label >= 1) & (label <= spec.num_channels - CATEGORY_OFFSET) & (height > spec.floor_band_m)
    grid[CATEGORY_OFFSET + label[labelled] - 1, row[labelled], col[labelled]] = 1

    # the agent's cell in float32 with a multiply by 1 / res, as XLA computes it, so that poses
    # on an exact cell boundary (y = 1.2 m) fall in the same cell
    inv = np.float32(1.0 / spec.resolution_m)
    agent_r = int(np.floor(np.float32(spec.rows // 2) - np.float32(pose[1]) * inv))
    agent_c = int(np.floor(np.float32(spec.cols // 2) + np.float32(pose[0]) * inv))
    reach = math.ceil(spec.max_depth_m / math.cos(math.radians(spec.hfov_deg) / 2) / spec.resolution_m) + 2
    box = (
        max(agent_r - reach, 0),
        min(agent_r + reach + 1, spec.rows),
        max(agent_c - reach, 0),
        min(agent_c + reach + 1, spec.cols),
    )
    seen, _ = view_cone_numpy(spec, depth, pose, box)
    grid[EXPLORED, box[0] : box[1], box[2] : box[3]] |= seen.astype(np.uint8)

    lr = spec.location_radius_cells
    grid[CURRENT] = 0
    rs = slice(max(agent_r - lr, 0), max(agent_r + lr + 1, 0))
    cs = slice(max(agent_c - lr, 0), max(agent_c + lr + 1, 0))
    grid[CURRENT, rs, cs] = 1
    grid[VISITED, rs, cs] = 1
    return grid


class TorchSemExpFusion:
    """Batched fusion in the style of SemExp's ``Semantic_Mapping`` (torch, CPU or GPU).

    Per batch: the point cloud of every pixel in the agent's egocentric frame; a nearest-voxel
    splat (``index_add_``; SemExp splats trilinearly, which is costlier) into a
    [B, 2 + K, F, L, Z] grid (F forward cells to max_depth_m, L lateral cells across the field of
    view, Z height bins up to twice the camera height); obstacle = the sum over the
    obstacle band's bins, explored = the sum over all bins, categories likewise; the egocentric
    view pasted into a full-size canvas, rotated and translated onto the map with two
    ``grid_sample`` calls; then the channel-wise max with the previous map. SemExp adds no
    free space along the rays, so neither does this reference: it is a speed reference, its
    output matches :func:`fuse_numpy` only roughly.
    """

    def __init__(self, spec: MapSpec, device: str = "cpu"):
        import torch

        self.torch = torch
        self.spec = spec
        self.device = device
        self.forward = math.ceil(spec.max_depth_m / spec.resolution_m)
        half_width = spec.max_depth_m * math.tan(math.radians(spec.hfov_deg) / 2)
        self.lateral = 2 * math.ceil(half_width / spec.resolution_m)
        self.z_bins = math.ceil(2.0 * spec.camera_height_m / spec.resolution_m) + 1
        f = spec.focal_px
        cx, cy = (spec.width - 1) / 2.0, (spec.height - 1) / 2.0
        self.right = ((torch.arange(spec.width, dtype=torch.float32) - cx) / f).to(device)
        self.up = ((cy - torch.arange(spec.height, dtype=torch.float32)) / f).to(device)

    def __call__(self, grid, depth, semantic, pose):
        """grid u8 [B, C, N, M], depth f32 [B, H, W], semantic i64 [B, H, W], pose f32 [B, 3] (torch)
        -> the new grid u8 [B, C, N, M]."""
        torch, spec = self.torch, self.spec
        F = torch.nn.functional
        b, ch, n, m = grid.shape
        k = ch - CATEGORY_OFFSET
        v_f, v_l, z_bins = self.forward, self.lateral, self.z_bins
        hit = torch.isfinite(depth) & (depth > 0) & (depth < spec.max_depth_m)
        z = torch.where(hit, depth, torch.zeros_like(depth))
        x = z * self.right[None, None, :]
        h = spec.camera_height_m + z * self.up[None, :, None]
        # egocentric voxel coordinates: agent at lateral cell v_l // 2, forward cell 0
        xi = torch.floor(v_l / 2 + x / spec.resolution_m).long()
        zi = torch.floor(z / spec.resolution_m).long()
        hi = torch.floor(h / spec.resolution_m).long()
        ok = hit & (xi >= 0) & (xi < v_l) & (zi >= 0) & (zi < v_f) & (hi >= 0) & (hi < z_bins)
        label = semantic.long().clamp(0, k)
        label = torch.where(label > 0, label, torch.full_like(label, k + 1)) - 1  # 0..k-1, k = none
        voxel = ((zi * v_l + xi) * z_bins + hi).clamp(0, v_f * v_l * z_bins - 1)
        feats = torch.zeros(b, k + 2, v_f * v_l * z_bins, device=self.device)
        flat_ok = ok.reshape(b, -1).float()
        for i in range(b):
            feats[i, 0].index_add_(0, voxel[i].reshape(-1), flat_ok[i])
            idx = label[i].reshape(-1) * (v_f * v_l * z_bins) + voxel[i].reshape(-1)
            feats[i, 1:].view(-1).index_add_(0, idx, flat_ok[i])
        feats = feats.view(b, k + 2, v_f, v_l, z_bins)
        lo = int(spec.obstacle_min_height_m / spec.resolution_m)
        hi_bin = int(spec.obstacle_max_height_m / spec.resolution_m) + 1
        floor_bin = int(spec.floor_band_m / spec.resolution_m) + 1
        obstacle = feats[:, 0, :, :, lo:hi_bin].sum(-1)
        explored = feats[:, 0].sum(-1)
        objects = feats[:, 1 : k + 1, :, :, floor_bin:].sum(-1)
        view = torch.cat([obstacle[:, None], explored[:, None], torch.zeros_like(explored)[:, None].repeat(1, 2, 1, 1), objects], 1)
        view = (view > 0).float()  # [B, C, forward, lateral]
        # egocentric canvas of the map size, agent at the centre, forward = up (row decreasing)
        canvas = torch.zeros(b, ch, n, m, device=self.device)
        ego = view.flip(2)  # forward along -row, right along +col
        r0, c0 = n // 2 - v_f, m // 2 - v_l // 2
        canvas[:, :, r0 : r0 + v_f, c0 : c0 + v_l] = ego
        theta = pose[:, 2] - math.pi / 2  # canvas looks along -row (+y): rotate to the heading
        cos, sin = torch.cos(theta), torch.sin(theta)
        zeros = torch.zeros_like(cos)
        rot = torch.stack([torch.stack([cos, -sin, zeros], 1), torch.stack([sin, cos, zeros], 1)], 1)
        tx = pose[:, 0] / spec.resolution_m / (m / 2)
        ty = -pose[:, 1] / spec.resolution_m / (n / 2)
        ones = torch.ones_like(cos)
        trans = torch.stack([torch.stack([ones, zeros, -tx], 1), torch.stack([zeros, ones, -ty], 1)], 1)
        rotated = F.grid_sample(canvas, F.affine_grid(rot, canvas.shape, align_corners=False), align_corners=False)
        moved = F.grid_sample(rotated, F.affine_grid(trans, canvas.shape, align_corners=False), align_corners=False)
        new = (moved > 0.5).to(torch.uint8)
        out = torch.maximum(grid, new)
        out[:, CURRENT] = 0
        ar = (n // 2 - pose[:, 1] / spec.resolution_m).long()
        ac = (m // 2 + pose[:, 0] / spec.resolution_m).long()
        lr = spec.location_radius_cells
        for i in range(b):
            out[i, CURRENT, ar[i] - lr : ar[i] + lr + 1, ac[i] - lr : ac[i] + lr + 1] = 1
            out[i, VISITED, ar[i] - lr : ar[i] + lr + 1, ac[i] - lr : ac[i] + lr + 1] = 1
        return out


def synthetic_observation(spec: MapSpec, rng: np.random.Generator, bad_fraction: float = 0.01):
    """A room-like observation: (depth f32 [H, W], semantic i32 [H, W], pose f32 [3]).

    The floor below the horizon, walls at a smoothly varying distance per column (beyond
    max_depth_m through 'doorways': those pixels read max_depth_m), a few labelled boxes, and a
    ``bad_fraction`` of pixels set to 0, NaN or inf."""
    h, w, f = spec.height, spec.width, spec.focal_px
    cy = (h - 1) / 2.0
    up = (cy - np.arange(h)) / f
    walls = 1.0 + (spec.max_depth_m + 1.0) * np.abs(np.sin(np.linspace(0, rng.uniform(1, 4), w) + rng.uniform(0, 6)))
    floor = np.where(up < 0, spec.camera_height_m / np.maximum(-up, 1e-6), np.inf)
    depth = np.minimum(walls[None, :], floor[:, None])
    semantic = np.zeros((h, w), np.int32)
    for _ in range(4):
        u0, u1 = np.sort(rng.integers(0, w, 2))
        z = rng.uniform(spec.min_depth_m + 0.5, spec.max_depth_m - 0.5)
        top = rng.uniform(0.3, 1.2)
        rows = (spec.camera_height_m + z * up >= 0.0) & (spec.camera_height_m + z * up <= top)
        box = np.zeros((h, w), bool)
        box[np.ix_(rows, np.arange(u0, u1 + 1))] = True
        box &= depth > z
        depth[box] = z
        semantic[box] = rng.integers(1, 17)
    depth = np.clip(depth, spec.min_depth_m, spec.max_depth_m).astype(np.float32)
    bad = rng.random((h, w)) < bad_fraction
    depth[bad] = rng.choice(np.array([0.0, np.nan, np.inf], np.float32), int(bad.sum()))
    pose = np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi)], np.float32)
    return depth, semantic, pose
