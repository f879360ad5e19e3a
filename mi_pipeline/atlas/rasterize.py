"""Texel rasterization of the UV atlas: every texel's triangle, 3D point, normal, part and chart.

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
from mi_pipeline.scene.unwrap import _connected_charts


@dataclass
class TexelMap:
    """Rasterized atlas of size (S, S); texel (i, j) has centre uv ((j+.5)/S, (i+.5)/S).

    Attributes:
        face: (S, S) int32 triangle index, -1 outside every chart.
        bary: (S, S, 3) float32 barycentric weights of the texel in its triangle.
        position: (S, S, 3) float32 world position, meters.
        normal: (S, S, 3) float32 unit world shading normal.
        part: (S, S) int32 part id (index + 1; 0 outside charts).
        chart: (S, S) int32 chart id (one UV island of one part, :func:`face_charts`; -1 outside charts).
    """

    face: np.ndarray
    bary: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    part: np.ndarray
    chart: np.ndarray

    @property
    def inside(self) -> np.ndarray:
        """(S, S) bool: texels covered by a chart."""
        return self.face >= 0

    @property
    def size(self) -> int:
        return self.face.shape[0]


def face_charts(faces: np.ndarray, face_part: np.ndarray) -> np.ndarray:
    """(F,) int32 chart id per face: faces joined through shared vertices (one UV island), within one part.

    Args:
        faces: (F, 3) vertex indices of a UV-mapped mesh (vertices split at UV seams).
        face_part: (F,) part index per face.
    """
    corner_face = np.repeat(np.arange(len(faces)), 3)
    vertex = np.asarray(faces).reshape(-1)
    # Each face is joined to the first face that uses each of its vertices.
    first = np.full(int(vertex.max()) + 1 if len(vertex) else 0, len(faces), np.int64)
    np.minimum.at(first, vertex, corner_face)
    return _connected_charts(first[vertex], corner_face, np.asarray(face_part)).astype(np.int32)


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

    ray = mi.Ray3f(mi.Point3f(backend.jit_array(u), backend.jit_array(v), 1.0), mi.Vector3f(0.0, 0.0, -1.0))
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


def _near(hit: np.ndarray) -> np.ndarray:
    """(S, S) bool texels that miss but touch a hit texel (8-neighbourhood)."""
    p = np.pad(hit, 1)
    s = hit.shape[0]
    near = np.zeros_like(hit)
    for di in (0, 1, 2):
        for dj in (0, 1, 2):
            near |= p[di:di + s, dj:dj + s]
    return near & ~hit


def _interpolate(scene: Scene, face: np.ndarray, bary: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions (N, 3) and unit normals (N, 3) at barycentrics (N, 3) of triangles ``face`` (N,)."""
    tri = scene.faces[face]
    position = np.einsum("nk,nkc->nc", bary, scene.vertices[tri])
    nrm = np.einsum("nk,nkc->nc", bary, scene.normals[tri]) if scene.normals is not None else scene.face_normals()[face]
    return position, nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)


def _centre_pass(mi_scene, scene: Scene, size: int) -> tuple[np.ndarray, ...]:
    """One Dr.Jit kernel over every texel centre: face, barycentrics, position and normal.

    Returns (face (N,) int, bary (N, 3), position (N, 3), normal (N, 3)), zeros where no hit.
    """
    mi = backend.mitsuba()
    import drjit as dr

    idx = dr.arange(mi.UInt32, size * size)
    u = (mi.Float(idx % size) + 0.5) / size
    v = (mi.Float(idx // size) + 0.5) / size
    pi = mi_scene.ray_intersect_preliminary(mi.Ray3f(mi.Point3f(u, v, 1.0), mi.Vector3f(0.0, 0.0, -1.0)), True)
    hit = pi.is_valid()
    f = dr.select(hit, pi.prim_index, 0)
    b1, b2 = pi.prim_uv[0], pi.prim_uv[1]
    b0 = 1.0 - b1 - b2
    faces = mi.UInt32(scene.faces.astype(np.uint32).ravel())
    verts = mi.Float(scene.vertices.ravel())
    norms = mi.Float((scene.normals if scene.normals is not None else np.zeros_like(scene.vertices)).ravel())
    p = mi.Vector3f(0.0)
    n = mi.Vector3f(0.0)
    # Gather the three corners of each texel's triangle and blend them with the barycentrics.
    for k, w in enumerate((b0, b1, b2)):
        vi = dr.gather(mi.UInt32, faces, f * 3 + k, hit)
        p += w * dr.gather(mi.Vector3f, verts, vi, hit)
        n += w * dr.gather(mi.Vector3f, norms, vi, hit)
    face = dr.select(hit, mi.Int32(pi.prim_index), -1)
    bary = mi.Vector3f(dr.select(hit, b0, 0.0), dr.select(hit, b1, 0.0), dr.select(hit, b2, 0.0))
    p = dr.select(hit, p, 0.0)
    n = dr.select(hit, dr.normalize(n), 0.0)
    dr.eval(face, bary, p, n)
    face_np = np.asarray(face).astype(np.int64)
    normal_np = np.asarray(n).T
    if scene.normals is None:
        inside = face_np >= 0
        normal_np[inside] = scene.face_normals()[face_np[inside]]
    return face_np, np.asarray(bary).T, np.asarray(p).T, normal_np


def rasterize(scene: Scene, size: int) -> TexelMap:
    """Rasterize ``scene``'s UV atlas at ``size`` x ``size`` texels (see module docstring)."""
    if scene.uv is None:
        raise ValueError("rasterize needs a scene with a UV atlas (run the unwrap first)")
    mi_scene = _uv_mesh(scene)
    face, bary, position, normal = _centre_pass(mi_scene, scene, size)
    found: list[np.ndarray] = []
    # Conservative pass: missed texels next to a chart retry at the corners and edge midpoints of their footprint.
    band = np.flatnonzero(_near((face >= 0).reshape(size, size)).ravel())
    bu, bv = ((band % size + 0.5) / size).astype(np.float32), ((band // size + 0.5) / size).astype(np.float32)
    for du, dv in ((-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5), (0.0, -0.5), (0.0, 0.5), (-0.5, 0.0), (0.5, 0.0)):
        todo = face[band] < 0
        if not todo.any():
            break
        f2, _ = _cast(mi_scene, bu[todo] + du / size, bv[todo] + dv / size)
        idx = band[todo][f2 >= 0]
        face[idx] = f2[f2 >= 0]
        found.append(idx)
    # Triangles thinner than a texel may still own no texel: give each its centroid's texel.
    owned = np.zeros(len(scene.faces), bool)
    owned[face[face >= 0]] = True
    lonely = np.flatnonzero(~owned)
    if lonely.size:
        cen = scene.uv[scene.faces[lonely]].mean(axis=1)
        ij = np.clip(np.floor(cen * size).astype(np.int64), 0, size - 1)
        idx = ij[:, 1] * size + ij[:, 0]
        free = face[idx] < 0
        face[idx[free]] = lonely[free]
        found.append(idx[free])
    # Texels found off-centre: barycentrics of their centre clamped into the triangle.
    if found:
        idx = np.concatenate(found)
        uv = np.stack([(idx % size + 0.5) / size, (idx // size + 0.5) / size], axis=1)
        bary[idx] = _barycentric(uv, scene.uv[scene.faces[face[idx]]].astype(np.float64))
        position[idx], normal[idx] = _interpolate(scene, face[idx], bary[idx])
    inside = face >= 0
    part = np.where(inside, scene.face_part[np.maximum(face, 0)] + 1, 0)
    chart = np.where(inside, face_charts(scene.faces, scene.face_part)[np.maximum(face, 0)], -1)
    return TexelMap(
        face=face.reshape(size, size).astype(np.int32),
        bary=bary.reshape(size, size, 3).astype(np.float32),
        position=position.reshape(size, size, 3).astype(np.float32),
        normal=normal.reshape(size, size, 3).astype(np.float32),
        part=part.reshape(size, size).astype(np.int32),
        chart=chart.reshape(size, size).astype(np.int32),
    )
