"""Triangle-mesh primitives for procedural scenes.

Every builder returns (vertices (V,3), faces (F,3), normals (V,3)) in world meters with
outward-facing, counter-clockwise triangles. Flat faces get their own vertices so that
shading normals stay sharp at creases.
"""

from __future__ import annotations

import math

import numpy as np

Mesh = tuple[np.ndarray, np.ndarray, np.ndarray]


def _rot_y(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def transform(mesh: Mesh, translate=(0.0, 0.0, 0.0), rotate_y_deg: float = 0.0) -> Mesh:
    """Rotate a mesh about +Y by ``rotate_y_deg`` then translate it."""
    v, f, n = mesh
    r = _rot_y(rotate_y_deg)
    return (v @ r.T + np.asarray(translate), f, n @ r.T)


def box(center, size, rotate_y_deg: float = 0.0) -> Mesh:
    """An axis-aligned (before rotation about Y) box of full extents ``size``."""
    c, s = np.asarray(center, float), np.asarray(size, float) / 2.0
    verts, faces, norms = [], [], []
    # One quad per face: (normal axis, sign); corners ordered counter-clockwise from outside.
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u_ax, v_ax = [(1, 2), (2, 0), (0, 1)][axis]
            if sign < 0:
                u_ax, v_ax = v_ax, u_ax
            quad = []
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis] = sign
                p[u_ax], p[v_ax] = du, dv
                quad.append(p * s)
            k = len(verts)
            verts.extend(quad)
            nrm = np.zeros(3)
            nrm[axis] = sign
            norms.extend([nrm] * 4)
            faces.extend([(k, k + 1, k + 2), (k, k + 2, k + 3)])
    mesh = (np.array(verts), np.array(faces), np.array(norms))
    return transform(mesh, c, rotate_y_deg)


def cylinder(center, radius: float, height: float, segments: int = 32, caps: bool = True) -> Mesh:
    """A Y-aligned cylinder whose base centre is ``center``; smooth side normals."""
    c = np.asarray(center, float)
    a = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    ring = np.stack([np.sin(a), np.zeros_like(a), np.cos(a)], axis=1)
    verts = np.concatenate([ring * radius, ring * radius + [0.0, height, 0.0]])
    norms = np.concatenate([ring, ring])
    n1 = segments + 1
    faces = [(i, i + 1, n1 + i + 1) for i in range(segments)] + [(i, n1 + i + 1, n1 + i) for i in range(segments)]
    parts = [(verts, np.array(faces), norms)]
    if caps:
        for y, sign in ((0.0, -1.0), (height, 1.0)):
            cv = np.concatenate([[[0.0, y, 0.0]], ring[:-1] * radius + [0.0, y, 0.0]])
            cn = np.tile([0.0, sign, 0.0], (segments + 1, 1))
            cf = [(0, 1 + (i + 1) % segments, 1 + i) if sign < 0 else (0, 1 + i, 1 + (i + 1) % segments) for i in range(segments)]
            parts.append((cv, np.array(cf), cn))
    v, f, n = concat(parts)
    return v + c, f, n


def lathe(center, profile: list[tuple[float, float]], segments: int = 32) -> Mesh:
    """A surface of revolution about +Y of a (radius, height) profile, bottom to top.

    Used for vases, bowls, lamp shades; smooth normals from the profile's slope.
    """
    c = np.asarray(center, float)
    prof = np.asarray(profile, float)
    a = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    ring = np.stack([np.sin(a), np.zeros_like(a), np.cos(a)], axis=1)
    # Profile tangent (dr, dh) → outward normal (dh, -dr) in the (radial, up) plane.
    d = np.gradient(prof, axis=0)
    pn = np.stack([d[:, 1], -d[:, 0]], axis=1)
    pn /= np.maximum(np.linalg.norm(pn, axis=1, keepdims=True), 1e-12)
    verts = (prof[:, None, 0:1] * ring[None] + prof[:, None, 1:2] * np.array([0.0, 1.0, 0.0])).reshape(-1, 3)
    norms = (pn[:, None, 0:1] * ring[None] + pn[:, None, 1:2] * np.array([0.0, 1.0, 0.0])).reshape(-1, 3)
    m = segments + 1
    faces = []
    for j in range(len(prof) - 1):
        for i in range(segments):
            a0, a1, b0, b1 = j * m + i, j * m + i + 1, (j + 1) * m + i, (j + 1) * m + i + 1
            faces += [(a0, a1, b1), (a0, b1, b0)]
    return verts + c, np.array(faces), norms


def uv_sphere(center, radius: float, segments: int = 24, rings: int = 12) -> Mesh:
    """A sphere with smooth normals."""
    t = np.linspace(0.0, math.pi, rings + 1)
    profile = [(radius * math.sin(x), -radius * math.cos(x)) for x in t]
    v, f, n = lathe((0.0, 0.0, 0.0), profile, segments)
    # The poles of the profile have zero slope in radius; use the radial direction instead.
    n = v / radius
    keep = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1) > 1e-12
    return v + np.asarray(center, float), f[keep], n


def concat(meshes: list[Mesh]) -> Mesh:
    """Concatenate meshes into one."""
    vs, fs, ns, k = [], [], [], 0
    for v, f, n in meshes:
        vs.append(v)
        fs.append(np.asarray(f) + k)
        ns.append(n)
        k += len(v)
    return np.concatenate(vs), np.concatenate(fs), np.concatenate(ns)


def subdivide_box(center, size, cell: float, rotate_y_deg: float = 0.0) -> Mesh:
    """A box whose faces are tessellated into quads no larger than ``cell`` meters.

    Large surfaces (floor, walls) are tessellated so that texel-space rasterization and
    visibility work with reasonably sized triangles.
    """
    c, s = np.asarray(center, float), np.asarray(size, float) / 2.0
    parts = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u_ax, v_ax = [(1, 2), (2, 0), (0, 1)][axis]
            if sign < 0:
                u_ax, v_ax = v_ax, u_ax
            nu = max(1, int(math.ceil(2 * s[u_ax] / cell)))
            nv = max(1, int(math.ceil(2 * s[v_ax] / cell)))
            gu, gv = np.meshgrid(np.linspace(-1, 1, nu + 1), np.linspace(-1, 1, nv + 1), indexing="ij")
            p = np.zeros((nu + 1, nv + 1, 3))
            p[..., axis] = sign
            p[..., u_ax], p[..., v_ax] = gu, gv
            verts = (p * s).reshape(-1, 3)
            idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
            a, b, cc, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
            faces = np.concatenate([np.stack([a, b, cc], -1).reshape(-1, 3), np.stack([a, cc, d], -1).reshape(-1, 3)])
            nrm = np.zeros(3)
            nrm[axis] = sign
            parts.append((verts, faces, np.tile(nrm, (len(verts), 1))))
    return transform(concat(parts), c, rotate_y_deg)
