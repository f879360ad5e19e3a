"""glTF 2.0 binary (.glb) export with PBR metallic-roughness textures, written with struct + json.

One mesh primitive (POSITION, NORMAL, TEXCOORD_0, uint32 indices), one material whose
baseColorTexture is an sRGB PNG and whose metallicRoughnessTexture is a linear PNG
(G = roughness, B = metallic), both embedded in the BIN chunk. glTF's uv convention
(v = 0 is the top image row) is the project's, so uv is written unchanged.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Sequence

import numpy as np

from mi_pipeline import camera
from mi_pipeline.export.common import basecolor_png, check_atlas, check_mesh, metallic_roughness_png

# glTF enums (glTF 2.0 spec, section 5).
_FLOAT, _UINT = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_LINEAR, _LINEAR_MIPMAP_LINEAR, _CLAMP_TO_EDGE = 9729, 9987, 33071
_GLB_MAGIC, _CHUNK_JSON, _CHUNK_BIN = 0x46546C67, 0x4E4F534A, 0x004E4942

Camera = tuple[str, np.ndarray, float, float]
"""(name, node matrix (4, 4) camera-to-world in glTF's camera frame (-z forward, +y up), yfov radians, aspect w/h)."""


def gltf_cameras(cams: Sequence["camera.Camera"]) -> list[Camera]:
    """:func:`write_glb`'s camera tuples of mi_pipeline cameras (:func:`mi_pipeline.camera.to_gltf`)."""
    out = []
    for c in cams:
        node, persp = camera.to_gltf(c)
        out.append((c.name, node, persp["yfov"], persp["aspectRatio"]))
    return out


class _BinBuilder:
    """Accumulates 4-byte-aligned bufferViews in one BIN buffer."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict] = []

    def add(self, payload: bytes, target: int | None = None) -> int:
        """Append payload as a new bufferView and return its index."""
        self.data += b"\x00" * (-len(self.data) % 4)
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(payload)}
        if target is not None:
            view["target"] = target
        self.data += payload
        self.views.append(view)
        return len(self.views) - 1


def _pad(chunk: bytes, fill: bytes) -> bytes:
    return chunk + fill * (-len(chunk) % 4)


def write_glb(
    path: str | Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    uv: np.ndarray,
    basecolor: np.ndarray,
    roughness: np.ndarray,
    metallic: np.ndarray,
    normals: np.ndarray | None = None,
    cameras: Sequence[Camera] | None = None,
) -> None:
    """Write a textured mesh to a glTF 2.0 binary file.

    vertices (V, 3) world meters Y up, faces (F, 3), uv (V, 2) with v = 0 the top image row,
    normals (V, 3) or None (area-weighted normals are computed); basecolor (H, W, 3) linear,
    roughness (H, W) perceptual, metallic (H, W). ``cameras`` are (name, node matrix (4, 4),
    yfov radians, aspect) written as perspective cameras on their own nodes.
    """
    v, f, t, n = check_mesh(vertices, faces, uv, normals)
    b, r, m = check_atlas(basecolor, roughness, metallic)
    binb = _BinBuilder()
    attributes = {}
    accessors: list[dict] = []
    for name, arr, kind in (("POSITION", v, "VEC3"), ("NORMAL", n, "VEC3"), ("TEXCOORD_0", t, "VEC2")):
        acc = {"bufferView": binb.add(arr.tobytes(), _ARRAY_BUFFER), "componentType": _FLOAT,
               "count": len(arr), "type": kind}
        if name == "POSITION":
            # POSITION accessors must carry bounds (glTF 2.0 spec, 3.6.2.4).
            acc["min"] = v.min(axis=0).tolist()
            acc["max"] = v.max(axis=0).tolist()
        attributes[name] = len(accessors)
        accessors.append(acc)
    indices = f.astype("<u4").ravel()
    accessors.append({"bufferView": binb.add(indices.tobytes(), _ELEMENT_ARRAY_BUFFER), "componentType": _UINT,
                      "count": int(indices.size), "type": "SCALAR",
                      "min": [int(indices.min())], "max": [int(indices.max())]})
    images = [
        {"bufferView": binb.add(basecolor_png(b)), "mimeType": "image/png", "name": "basecolor"},
        {"bufferView": binb.add(metallic_roughness_png(r, m)), "mimeType": "image/png", "name": "metallicRoughness"},
    ]
    doc: dict = {
        "asset": {"version": "2.0", "generator": "mi_pipeline"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "scene"}],
        "meshes": [{"name": "scene", "primitives": [{"attributes": attributes, "indices": len(accessors) - 1,
                                                     "material": 0, "mode": 4}]}],
        "materials": [{
            "name": "atlas",
            "doubleSided": True,
            "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "baseColorTexture": {"index": 0},
                                     "metallicRoughnessTexture": {"index": 1},
                                     "metallicFactor": 1.0, "roughnessFactor": 1.0},
        }],
        "samplers": [{"magFilter": _LINEAR, "minFilter": _LINEAR_MIPMAP_LINEAR,
                      "wrapS": _CLAMP_TO_EDGE, "wrapT": _CLAMP_TO_EDGE}],
        "textures": [{"sampler": 0, "source": 0}, {"sampler": 0, "source": 1}],
        "images": images,
        "accessors": accessors,
        "bufferViews": binb.views,
        "buffers": [{"byteLength": len(binb.data)}],
    }
    if cameras:
        doc["cameras"] = []
        for name, matrix, yfov, aspect in cameras:
            mat = np.asarray(matrix, dtype=np.float64)
            if mat.shape != (4, 4):
                raise ValueError(f"camera '{name}' matrix must be (4, 4), got {mat.shape}")
            doc["cameras"].append({"name": name, "type": "perspective",
                                   "perspective": {"yfov": float(yfov), "aspectRatio": float(aspect), "znear": 0.01}})
            # glTF node matrices are stored column-major.
            doc["nodes"].append({"name": name, "camera": len(doc["cameras"]) - 1, "matrix": mat.T.ravel().tolist()})
            doc["scenes"][0]["nodes"].append(len(doc["nodes"]) - 1)
    json_chunk = _pad(json.dumps(doc, separators=(",", ":")).encode("utf-8"), b" ")
    bin_chunk = _pad(bytes(binb.data), b"\x00")
    total = 12 + 8 + len(json_chunk) + 8 + len(bin_chunk)
    with open(path, "wb") as fh:
        fh.write(struct.pack("<III", _GLB_MAGIC, 2, total))
        fh.write(struct.pack("<II", len(json_chunk), _CHUNK_JSON) + json_chunk)
        fh.write(struct.pack("<II", len(bin_chunk), _CHUNK_BIN) + bin_chunk)
