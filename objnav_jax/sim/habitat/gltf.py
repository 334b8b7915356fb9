"""A minimal binary glTF 2.0 (``.glb``) writer for flat-coloured triangle meshes (numpy only).

One mesh, one primitive (triangles), one unlit material (``KHR_materials_unlit``, base colour
white), per-vertex ``POSITION`` (float32 VEC3, metres) and ``COLOR_0`` (float32 VEC3, linear
RGB in [0, 1], as glTF defines vertex colours). glTF is y-up, right-handed, metres: the same
axes as habitat's world frame, so vertices are written in world coordinates.

habitat-sim reads the semantic mesh's ``COLOR_0`` back through ``Color3::toSrgb`` and matches
the bytes against the hex colours of the ``.semantic.txt``; :func:`srgb_to_linear` is the
exact inverse of Magnum's conversion, so an sRGB byte colour survives the round trip.
"""

from __future__ import annotations

import json
import os
import struct
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["read_glb_json", "srgb_to_linear", "write_glb"]

_GLB_MAGIC, _GLB_VERSION = 0x46546C67, 2  # b"glTF"
_CHUNK_JSON, _CHUNK_BIN = 0x4E4F534A, 0x004E4942
_FLOAT, _UINT = 5126, 5125  # glTF accessor component types
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_TRIANGLES = 4


def srgb_to_linear(rgb_u8: np.ndarray) -> np.ndarray:
    """float32 [..., 3] linear colour of sRGB bytes uint8 [..., 3] (Magnum's ``fromSrgb``)."""
    c = np.asarray(rgb_u8, dtype=np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def _pad(data: bytes, fill: bytes) -> bytes:
    return data + fill * (-len(data) % 4)


def write_glb(path: str | Path, positions: np.ndarray, colors: np.ndarray, indices: np.ndarray) -> Path:
    """Write a ``.glb`` of triangles (atomically); returns ``path``.

    positions  float32 [V, 3]  world xyz, metres
    colors     float32 [V, 3]  linear RGB in [0, 1]
    indices    uint32  [T * 3] counter-clockwise triangles (front faces)
    """
    pos = np.ascontiguousarray(positions, dtype=np.float32).reshape(-1, 3)
    col = np.ascontiguousarray(colors, dtype=np.float32).reshape(-1, 3)
    idx = np.ascontiguousarray(indices, dtype=np.uint32).reshape(-1)
    if len(pos) != len(col):
        raise ValueError(f"write_glb: {len(pos)} positions but {len(col)} colours")
    if len(idx) % 3 or (len(idx) and int(idx.max()) >= len(pos)):
        raise ValueError("write_glb: indices must be triangles referring to existing vertices")
    blobs = [pos.tobytes(), col.tobytes(), idx.tobytes()]
    views, offset = [], 0
    for blob, target in zip(blobs, (_ARRAY_BUFFER, _ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER)):
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(blob), "target": target})
        offset += len(blob)  # every blob is a multiple of 4 bytes
    doc = {
        "asset": {"version": "2.0", "generator": "objnav-jax export-habitat"},
        "extensionsUsed": ["KHR_materials_unlit"],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "COLOR_0": 1}, "indices": 2,
                                    "material": 0, "mode": _TRIANGLES}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0.0,
                                                "roughnessFactor": 1.0},
                       "extensions": {"KHR_materials_unlit": {}}}],
        "accessors": [
            {"bufferView": 0, "componentType": _FLOAT, "count": len(pos), "type": "VEC3",
             "min": pos.min(0).tolist() if len(pos) else [0, 0, 0], "max": pos.max(0).tolist() if len(pos) else [0, 0, 0]},
            {"bufferView": 1, "componentType": _FLOAT, "count": len(col), "type": "VEC3"},
            {"bufferView": 2, "componentType": _UINT, "count": len(idx), "type": "SCALAR"},
        ],
        "bufferViews": views,
        "buffers": [{"byteLength": offset}],
    }
    json_chunk = _pad(json.dumps(doc, separators=(",", ":")).encode(), b" ")
    bin_chunk = _pad(b"".join(blobs), b"\0")
    total = 12 + 8 + len(json_chunk) + 8 + len(bin_chunk)
    data = b"".join([
        struct.pack("<III", _GLB_MAGIC, _GLB_VERSION, total),
        struct.pack("<II", len(json_chunk), _CHUNK_JSON), json_chunk,
        struct.pack("<II", len(bin_chunk), _CHUNK_BIN), bin_chunk,
    ])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_glb_json(path: str | Path) -> dict:
    """The JSON chunk of a ``.glb`` (for checks; ValueError if it is not a glTF 2 binary)."""
    data = Path(path).read_bytes()
    if len(data) < 20:
        raise ValueError(f"{path}: too short for a .glb")
    magic, version, total = struct.unpack_from("<III", data, 0)
    length, kind = struct.unpack_from("<II", data, 12)
    if magic != _GLB_MAGIC or version != _GLB_VERSION or total != len(data) or kind != _CHUNK_JSON:
        raise ValueError(f"{path}: not a glTF 2.0 binary")
    return json.loads(data[20:20 + length])
