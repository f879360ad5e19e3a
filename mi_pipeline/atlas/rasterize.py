"""Texel rasterization of the UV atlas: every texel's triangle, 3D point, normal and part.

The scene's triangles are laid flat in UV space as a Mitsuba mesh at z = 0 and every
texel centre shoots one ray straight down at it: the hit's triangle and barycentrics give
the texel's world position and normal. Rasterization is conservative: texels whose centre
misses every chart but whose footprint touches one are retried at sub-texel offsets, with
the hit point clamped into its triangle, so no texel that a chart covers is missed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mi_pipeline import backend
from mi_pipeline.scene.mesh import Scene


@dataclass
class TexelMap:
    """Rasterized atlas of size (S, S); texel (i, j) has centre uv ((j+.5)/S, (i+.5)/S).

    Attributes:
        face: (S, S) int32 triangle index, -1 outside every chart.
        bary: (S, S, 3) float32 barycentric weights of the texel in its triangle.
        position: (S, S, 3) float32 world position, meters.
        normal: (S, S, 3) float32 unit world shading normal.
        part: (S, S) int32 part id (index + 1; 0 outside charts).
    """

    face: np.ndarray
    bary: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    part: np.ndarray

    @property
    def inside(self) -> np.ndarray:
        """(S, S) bool: texels covered by a chart."""
        return self.face >= 0

    @property
    def size(self) -> int:
        return self.face.shape[0]


def _uv_mesh(scene: Scene):
    mi = backend.mitsuba()
    uv = scene.uv.astype(np.float32)
    m = mi.Mesh("uv", len(uv), len(scene.faces))
    params = mi.traverse(m)
    params["vertex_positions"] = mi.Float(np.concatenate([uv, np.zeros((len(uv), 1), np.float32)], axis=1).ravel())
    params["faces"] = mi.UInt32(scene.faces.astype(np.uint32).ravel())
    params.update()
    return mi.load_dict({"type": "scene", "uv": m})


def _cast(mi_scene, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rays straight down at (u, v); returns (face (N,), barycentrics (N, 2) as prim_uv)."""
    mi = backend.mitsuba()
    import drjit as dr

    ray = mi.Ray3f(mi.Point3f(mi.Float(u), mi.Float(v), 1.0), mi.Vector3f(0.0, 0.0, -1.0))
    pi = mi_scene.ray_intersect_preliminary(ray, True)
    face = dr.select(pi.is_valid(), mi.Int32(pi.prim_index), -1)
    dr.eval(face, pi.prim_uv)
    return np.asarray(face), np.asarray(pi.prim_uv).T


def _barycentric(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(N, 3) barycentrics of 2D points p (N, 2) in triangles (N, 3, 2), clamped into the triangle."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
    den = np.where(np.abs(d00 * d11 - d01 * d01) > 1e-20, d00 * d11 - d01 * d01, 1e-20)
    w1 = (d11 * d20 - d01 * d21) / den
    w2 = (d00 * d21 - d01 * d20) / den
    w = np.stack([1.0 - w1 - w2, w1, w2], axis=1)
    w = np.clip(w, 0.0, None)
    return w / np.maximum(w.sum(1, keepdims=True), 1e-12)


def rasterize(scene: Scene, size: int) -> TexelMap:
    """Rasterize ``scene``'s UV atlas at ``size`` x ``size`` texels (see module docstring)."""
    if scene.uv is None:
        raise ValueError("rasterize needs a scene with a UV atlas (run the unwrap first)")
    mi_scene = _uv_mesh(scene)
    n = size * size
    jj, ii = np.meshgrid(np.arange(size), np.arange(size))
    u = ((jj.ravel() + 0.5) / size).astype(np.float32)
    v = ((ii.ravel() + 0.5) / size).astype(np.float32)
    face, prim_uv = _cast(mi_scene, u, v)
    bary = np.zeros((n, 3), np.float32)
    hit = face >= 0
    bary[hit] = np.stack([1.0 - prim_uv[hit, 0] - prim_uv[hit, 1], prim_uv[hit, 0], prim_uv[hit, 1]], axis=1)
    # Conservative pass: missed texels retry at the corners and edge midpoints of their footprint.
    for du, dv in ((-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5), (0.0, -0.5), (0.0, 0.5), (-0.5, 0.0), (0.5, 0.0)):
        miss = np.flatnonzero(face < 0)
        if miss.size == 0:
            break
        f2, _ = _cast(mi_scene, u[miss] + du / size, v[miss] + dv / size)
        got = f2 >= 0
        idx, f2 = miss[got], f2[got]
        face[idx] = f2
        tri_uv = scene.uv[scene.faces[f2]].astype(np.float64)
        bary[idx] = _barycentric(np.stack([u[idx], v[idx]], axis=1).astype(np.float64), tri_uv)
    # Triangles thinner than a texel may still own no texel: give each its centroid's texel.
    owned = np.zeros(len(scene.faces), bool)
    owned[face[face >= 0]] = True
    lonely = np.flatnonzero(~owned)
    if lonely.size:
        cen = scene.uv[scene.faces[lonely]].mean(axis=1)
        ij = np.clip(np.floor(cen * size).astype(np.int64), 0, size - 1)
        idx = ij[:, 1] * size + ij[:, 0]
        free = face[idx] < 0
        idx, lonely = idx[free], lonely[free]
        face[idx] = lonely
        bary[idx] = _barycentric(np.stack([u[idx], v[idx]], axis=1).astype(np.float64), scene.uv[scene.faces[lonely]].astype(np.float64))
    inside = face >= 0
    f = np.where(inside, face, 0)
    tri = scene.faces[f]
    position = np.einsum("nk,nkc->nc", bary, scene.vertices[tri])
    if scene.normals is not None:
        normal = np.einsum("nk,nkc->nc", bary, scene.normals[tri])
    else:
        normal = scene.face_normals()[f]
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    position[~inside] = 0.0
    normal[~inside] = 0.0
    part = np.where(inside, scene.face_part[f] + 1, 0)
    return TexelMap(
        face=np.where(inside, face, -1).reshape(size, size).astype(np.int32),
        bary=np.where(inside[:, None], bary, 0.0).reshape(size, size, 3).astype(np.float32),
        position=position.reshape(size, size, 3).astype(np.float32),
        normal=normal.reshape(size, size, 3).astype(np.float32),
        part=part.reshape(size, size).astype(np.int32),
    )
