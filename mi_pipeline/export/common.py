"""Shared checks and texture encoding for the exporters.

Mesh arrays: vertices (V, 3) float32 world meters (Y up), faces (F, 3) int32, uv (V, 2)
float32 in [0, 1] with v = 0 the top row of the texture image (glTF convention), normals
(V, 3). Atlas maps: basecolor (H, W, 3) linear in [0, 1], roughness (H, W) perceptual
(alpha = r^2), metallic (H, W), both linear.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from mi_pipeline.io.images import linear_to_srgb, to_uint8, write_png

TEXTURE_NAMES = ("basecolor.png", "roughness.png", "metallic.png")


def check_mesh(
    vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray, normals: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Validate shapes and return (vertices f32, faces i32, uv f32, unit normals f32).

    Missing normals are computed as area-weighted vertex normals.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float32)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    t = np.ascontiguousarray(uv, dtype=np.float32)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"vertices must be (V, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError(f"faces must be (F, 3), got {f.shape}")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError("faces index vertices out of range")
    if t.shape != (len(v), 2):
        raise ValueError(f"uv must be ({len(v)}, 2), got {t.shape}")
    n = vertex_normals(v, f) if normals is None else np.asarray(normals, dtype=np.float32)
    if n.shape != v.shape:
        raise ValueError(f"normals must be ({len(v)}, 3), got {n.shape}")
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    return v, f.astype(np.int32), t, np.ascontiguousarray(n, dtype=np.float32)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (V, 3) of a triangle mesh (counter-clockwise front)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    # The cross product's length is twice the triangle area, so summing it weights by area.
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 1e-20, n / np.maximum(length, 1e-20), np.array([0.0, 1.0, 0.0]))
    return n.astype(np.float32)


def check_atlas(
    basecolor: np.ndarray, roughness: np.ndarray, metallic: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate atlas shapes: basecolor (H, W, 3), roughness and metallic (H, W); float32 copies."""
    b = np.asarray(basecolor, dtype=np.float32)
    r = np.asarray(roughness, dtype=np.float32)
    m = np.asarray(metallic, dtype=np.float32)
    if b.ndim != 3 or b.shape[2] != 3:
        raise ValueError(f"basecolor must be (H, W, 3), got {b.shape}")
    if r.shape != b.shape[:2] or m.shape != b.shape[:2]:
        raise ValueError(f"roughness {r.shape} and metallic {m.shape} must match basecolor {b.shape[:2]}")
    return b, r, m


def png_bytes(image_u8: np.ndarray) -> bytes:
    """Encode an (H, W) or (H, W, C) uint8 array as PNG bytes."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image_u8)).save(buf, format="PNG")
    return buf.getvalue()


def basecolor_png(basecolor: np.ndarray) -> bytes:
    """sRGB-encoded 8-bit RGB PNG of a linear (H, W, 3) basecolor."""
    return png_bytes(to_uint8(linear_to_srgb(basecolor)))


def metallic_roughness_png(roughness: np.ndarray, metallic: np.ndarray) -> bytes:
    """glTF metallicRoughness PNG (linear): R = 255 (unused), G = roughness, B = metallic."""
    g = to_uint8(roughness)
    return png_bytes(np.stack([np.full_like(g, 255), g, to_uint8(metallic)], axis=-1))


def write_texture_pngs(
    folder: str | Path, basecolor: np.ndarray, roughness: np.ndarray, metallic: np.ndarray
) -> tuple[Path, Path, Path]:
    """Write basecolor.png (sRGB), roughness.png and metallic.png (linear, 8-bit gray) into folder."""
    b, r, m = check_atlas(basecolor, roughness, metallic)
    bc_path, r_path, m_path = (Path(folder) / name for name in TEXTURE_NAMES)
    write_png(bc_path, linear_to_srgb(b))
    write_png(r_path, r)
    write_png(m_path, m)
    return bc_path, r_path, m_path
