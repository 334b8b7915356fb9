"""A procedural home (``sim.procedural.scene.Scene``) as a triangle mesh, in world coordinates.

The built-in simulator's scene is a grid of solid columns standing on the floor under a flat
ceiling. The mesh has exactly the visible surfaces of those columns:

* the floor (y = 0) over every cell of height 0, facing up;
* the top of every column lower than the ceiling (furniture, clutter), facing up;
* the ceiling (y = ``CEILING_M``) over every cell lower than it, facing down;
* a vertical face on every cell edge where the two columns differ in height, from the lower
  column's height to the higher one's, facing the lower cell.

Merged runs meet at T-junctions, where rasterisation leaves sub-pixel cracks (habitat-sim
rendered depth 0 through them, or, in the semantic mesh, the id of an object behind a wall):
:func:`grow_quads` moves every quad's edges ``OVERLAP_M`` (1 mm) outwards so that neighbours
overlap; the exporter does so for both meshes. habitat-sim boxes an object by the largest
connected piece of its vertices, and grown quads share no corners: :func:`linked_indices` adds
zero-area triangles that chain each object's quads into one piece (they draw no pixels).

Nothing is under a column, so the navmesh that habitat-sim computes from this mesh has no
islands inside furniture. Every face belongs to one cell (the higher one for a vertical
face) and is painted with that cell's colour: ``render_rgb`` is the built-in renderer's
palette before its shading (``render.CLASS_RGB``, ``FLOOR_RGB``, ``CEILING_RGB``), and
``semantic_rgb`` the cell's instance colour (:func:`instance_colour`; floor, ceiling, walls and
clutter are instance 0, black), which habitat-sim maps back to the instance id through the
``.semantic.txt``. Faces of one kind are merged along runs of equal cells (one quad per run).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from objnav_jax.sim.procedural.render import CEILING_RGB, CLASS_RGB, FLOOR_RGB, cell_colours
from objnav_jax.sim.procedural.scene_types import CEILING_M, CELL_M, X_MIN, Z_MIN, Scene

__all__ = ["OVERLAP_M", "SceneMesh", "grow_quads", "instance_colour", "linked_indices", "scene_mesh"]

OVERLAP_M = 0.001  # how far each quad reaches past its edges (metres)


class SceneMesh(NamedTuple):
    """Triangles with two colourings of the same vertices.

    positions     float32 [V, 3]  world xyz, metres (V = 4 per quad)
    render_rgb    uint8   [V, 3]  sRGB colour of the vertex's face
    semantic_rgb  uint8   [V, 3]  sRGB instance colour of the vertex's face
    indices       uint32  [T * 3] counter-clockwise seen from the side the face looks at
    """

    positions: np.ndarray
    render_rgb: np.ndarray
    semantic_rgb: np.ndarray
    indices: np.ndarray


def instance_colour(instance_id: np.ndarray) -> np.ndarray:
    """int64 0xRRGGBB colour of instance ids (0 -> 0, black): a bijection of the 24-bit ids
    (multiplication by an odd constant modulo 2^24), so distinct ids get distinct colours."""
    return (np.asarray(instance_id, dtype=np.int64) * 0x9E3779B1) & 0xFFFFFF


def _rgb_bytes(packed: np.ndarray) -> np.ndarray:
    packed = np.asarray(packed, dtype=np.int64)
    return np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=-1).astype(np.uint8)


def _runs(key: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Maximal runs of equal values along axis 1 of int64 [R, L] ``key``, ignoring -1:
    (row, start, end) int arrays, the run covering ``key[row, start:end]``."""
    pad = np.full((key.shape[0], 1), -1, np.int64)
    k = np.concatenate([pad, key, pad], axis=1)
    start = (k[:, 1:-1] != -1) & (k[:, 1:-1] != k[:, :-2])
    end = (k[:, 1:-1] != -1) & (k[:, 1:-1] != k[:, 2:])
    rows, s = np.nonzero(start)
    _, e = np.nonzero(end)
    return rows, s, e + 1


class _Quads:
    """Quads gathered as corners [Q, 4, 3], wanted normals [Q, 3] and colours [Q, 3] x2."""

    def __init__(self) -> None:
        self.corners: list[np.ndarray] = []
        self.normals: list[np.ndarray] = []
        self.render: list[np.ndarray] = []
        self.semantic: list[np.ndarray] = []

    def add(self, corners: np.ndarray, normal: tuple[float, float, float], render: np.ndarray,
            semantic: np.ndarray) -> None:
        q = len(corners)
        if q == 0:
            return
        self.corners.append(corners.astype(np.float32))
        self.normals.append(np.broadcast_to(np.asarray(normal, np.float32), (q, 3)))
        self.render.append(np.broadcast_to(render, (q, 3)).astype(np.uint8))
        self.semantic.append(np.broadcast_to(semantic, (q, 3)).astype(np.uint8))

    def mesh(self) -> SceneMesh:
        corners = np.concatenate(self.corners)  # [Q, 4, 3]
        normals = np.concatenate(self.normals)
        q = len(corners)
        p0, p1, p2 = corners[:, 0], corners[:, 1], corners[:, 2]
        ccw = np.einsum("qi,qi->q", np.cross(p1 - p0, p2 - p0), normals) > 0
        tri = np.where(ccw[:, None], np.array([0, 1, 2, 0, 2, 3]), np.array([0, 2, 1, 0, 3, 2]))
        indices = (tri + 4 * np.arange(q)[:, None]).astype(np.uint32).reshape(-1)
        render, semantic = (np.repeat(np.concatenate(c), 4, axis=0) for c in (self.render, self.semantic))
        return SceneMesh(corners.reshape(-1, 3), render, semantic, indices)


def _horizontal(quads: _Quads, mask: np.ndarray, y: np.ndarray, render: np.ndarray, semantic: np.ndarray,
                up: bool) -> None:
    """Quads over the cells of ``mask`` [N, M], merged along rows where y, render and
    semantic colours agree; heights ``y`` f32 [N, M], colours int64 0xRRGGBB [N, M]."""
    y_cm = np.rint(y * 100).astype(np.int64)
    key = np.where(mask, (y_cm << 48) | (render << 24) | semantic, -1)
    rows, c0, c1 = _runs(key)
    hy = y[rows, c0]
    x0, x1 = X_MIN + c0 * CELL_M, X_MIN + c1 * CELL_M
    z0, z1 = Z_MIN + rows * CELL_M, Z_MIN + (rows + 1) * CELL_M
    corners = np.stack([np.stack([x0, hy, z0], 1), np.stack([x1, hy, z0], 1),
                        np.stack([x1, hy, z1], 1), np.stack([x0, hy, z1], 1)], axis=1)
    quads.add(corners, (0.0, 1.0 if up else -1.0, 0.0), _rgb_bytes(render[rows, c0]), _rgb_bytes(semantic[rows, c0]))


def _vertical(quads: _Quads, h: np.ndarray, render: np.ndarray, semantic: np.ndarray, transposed: bool) -> None:
    """Faces on the edges between rows r-1 and r of ``h`` [R, L] (columns of the scene when
    ``transposed``), where the heights differ; each faces the lower cell."""
    h_cm = np.rint(h * 100).astype(np.int64)
    for sign in (1, -1):  # +1: the cell before the edge is the higher one
        a, b = (slice(None, -1), slice(1, None)) if sign == 1 else (slice(1, None), slice(None, -1))
        hi, lo = h_cm[a], h_cm[b]  # [R - 1, L]: edge e lies between rows e and e + 1
        face = hi > lo
        groups = np.unique(np.stack([hi, lo, render[a], semantic[a]], -1).reshape(-1, 4), axis=0,
                           return_inverse=True)[1].reshape(hi.shape)  # equal faces, equal group
        key = np.where(face, groups, -1)
        edges, s, e = _runs(key)
        src = (edges, s) if sign == 1 else (edges + 1, s)
        y0, y1 = h[b][edges, s], h[a][edges, s]
        line = (edges + 1) * CELL_M  # edge position along the row axis
        u0, u1 = s * CELL_M, e * CELL_M
        if not transposed:  # rows are z, the edge is at z = Z_MIN + line, the run goes along x
            z = Z_MIN + line
            x0, x1 = X_MIN + u0, X_MIN + u1
            corners = np.stack([np.stack([x0, y0, z], 1), np.stack([x1, y0, z], 1),
                                np.stack([x1, y1, z], 1), np.stack([x0, y1, z], 1)], axis=1)
            normal = (0.0, 0.0, float(sign))
        else:  # rows are x (the scene transposed), the edge is at x = X_MIN + line, the run along z
            x = X_MIN + line
            z0, z1 = Z_MIN + u0, Z_MIN + u1
            corners = np.stack([np.stack([x, y0, z0], 1), np.stack([x, y0, z1], 1),
                                np.stack([x, y1, z1], 1), np.stack([x, y1, z0], 1)], axis=1)
            normal = (float(sign), 0.0, 0.0)
        quads.add(corners, normal, _rgb_bytes(render[src]), _rgb_bytes(semantic[src]))


def grow_quads(positions: np.ndarray, margin_m: float = OVERLAP_M) -> np.ndarray:
    """float32 [V, 3]: the quads of ``positions`` (4 vertices per axis-aligned quad, as
    :func:`scene_mesh` returns them) with every edge moved ``margin_m`` outwards in the quad's plane."""
    quads = np.asarray(positions, np.float32).reshape(-1, 4, 3)
    centre = quads.mean(axis=1, keepdims=True)
    return (quads + np.sign(np.round(quads - centre, 6)) * np.float32(margin_m)).reshape(-1, 3)


def linked_indices(mesh: SceneMesh) -> np.ndarray:
    """uint32 [T' * 3]: ``mesh.indices`` plus one zero-area triangle (a, b, b) between the first
    vertices of consecutive quads of the same non-black semantic colour, so that each object's
    quads form one connected piece."""
    rgb = mesh.semantic_rgb[::4].astype(np.int64)  # one colour per quad
    colour = (rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]
    order = np.argsort(colour, kind="stable")
    same = (colour[order][1:] == colour[order][:-1]) & (colour[order][1:] != 0)
    a, b = 4 * order[:-1][same], 4 * order[1:][same]
    extra = np.stack([a, b, b], axis=1).astype(np.uint32).reshape(-1)
    return np.concatenate([mesh.indices, extra])


def scene_mesh(scene: Scene) -> SceneMesh:
    """The visible surfaces of ``scene`` as coloured triangles (see the module docstring)."""
    h = scene.height.astype(np.float32)
    pal = CLASS_RGB.astype(np.int64)
    packed_pal = (pal[:, 0] << 16) | (pal[:, 1] << 8) | pal[:, 2]
    render = packed_pal[cell_colours(scene)]
    semantic = instance_colour(scene.instance)
    ceiling = round(CEILING_M * 100)
    h_cm = np.rint(h * 100)
    floor_rgb = np.full(h.shape, (FLOOR_RGB[0] << 16) | (FLOOR_RGB[1] << 8) | FLOOR_RGB[2], np.int64)
    ceil_rgb = np.full(h.shape, (CEILING_RGB[0] << 16) | (CEILING_RGB[1] << 8) | CEILING_RGB[2], np.int64)
    black = np.zeros(h.shape, np.int64)
    quads = _Quads()
    _horizontal(quads, h_cm == 0, np.zeros_like(h), floor_rgb, black, up=True)
    _horizontal(quads, (h_cm > 0) & (h_cm < ceiling), h, render, semantic, up=True)
    _horizontal(quads, h_cm < ceiling, np.full_like(h, CEILING_M), ceil_rgb, black, up=False)
    _vertical(quads, h, render, semantic, transposed=False)
    _vertical(quads, h.T, render.T, semantic.T, transposed=True)
    return quads.mesh()
