"""Geometry buffers of a view, from one ray per pixel centre.

Rays are built from our own :class:`~mi_pipeline.camera.Camera` (origin at the camera
centre, not on the near plane), intersected with Mitsuba, and the hits turned into
camera-space z depth, world shading normals, world positions, UV, part ids, coverage and a
line-art contour map.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mi_pipeline import backend
from mi_pipeline.camera import Camera
from mi_pipeline.scene.mesh import Scene


@dataclass
class GBuffers:
    """Per-pixel geometry of one view; (H, W) images, row 0 at the top.

    Attributes:
        depth: (H, W) float32 camera-space z, meters; 0 where no surface.
        normal: (H, W, 3) float32 world shading normals, turned towards the camera (unit; 0 where no surface).
        position: (H, W, 3) float32 world positions, meters.
        uv: (H, W, 2) float32 atlas coordinates (v = 0 is the atlas' top row).
        part: (H, W) int32 part id (index into Scene.part_names + 1; 0 = no surface).
        contour: (H, W) float32 line art in [0, 1] (1 on lines).
    """

    depth: np.ndarray
    normal: np.ndarray
    position: np.ndarray
    uv: np.ndarray
    part: np.ndarray
    contour: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        """(H, W) bool coverage."""
        return self.depth > 0


def pixel_rays(cam: Camera) -> tuple[Any, Any]:
    """Dr.Jit rays through every pixel centre, in row-major pixel order.

    Returns:
        ``mi.Ray3f`` with origins at the camera centre and unit world directions, and
        ``z_per_t`` (``mi.Float``), the camera-space z travelled per unit ray distance.
    """
    mi = backend.mitsuba()
    import drjit as dr

    idx = dr.arange(mi.UInt32, cam.width * cam.height)
    # Camera constants are opaque so one compiled kernel serves every camera of a size.
    f = dr.opaque(mi.Float, cam.focal_px)
    half_w, half_h = dr.opaque(mi.Float, 0.5 * cam.width), dr.opaque(mi.Float, 0.5 * cam.height)
    u = mi.Float(idx % cam.width) + 0.5
    v = mi.Float(idx // cam.width) + 0.5
    # Camera +x is image left and +y is up, so u and v run against them.
    d = mi.Vector3f((half_w - u) / f, (half_h - v) / f, 1.0)
    z_per_t = dr.rsqrt(dr.squared_norm(d))
    m = cam.to_world
    axes = [mi.Vector3f(*[dr.opaque(mi.Float, float(m[r, c])) for r in range(3)]) for c in range(3)]
    origin = mi.Point3f(*[dr.opaque(mi.Float, float(x)) for x in cam.origin])
    d = d * z_per_t
    # World direction: the camera axes (left, up, forward) weighted by the camera-space direction.
    return mi.Ray3f(origin, axes[0] * d.x + axes[1] * d.y + axes[2] * d.z), z_per_t


def intersect(mi_scene: Any, origins: np.ndarray, directions: np.ndarray) -> Any:
    """``scene.ray_intersect`` for (N, 3) or (3,) origins and (N, 3) unit directions (numpy)."""
    mi = backend.mitsuba()
    o = np.broadcast_to(np.asarray(origins, np.float32), directions.shape)
    ray = mi.Ray3f(mi.Point3f(*[backend.jit_array(o[:, i]) for i in range(3)]),
                   mi.Vector3f(*[backend.jit_array(directions[:, i]) for i in range(3)]))
    return mi_scene.ray_intersect(ray)


def _np(x: Any, k: int) -> np.ndarray:
    """A Dr.Jit array of ``k`` components as (N, k) numpy (or (N,) for k == 1)."""
    a = np.asarray(x)
    return a.T if k > 1 else a


def render_gbuffers(mi_scene: Any, scene: Scene, cam: Camera) -> GBuffers:
    """All geometry buffers of ``cam`` (one sample at each pixel centre)."""
    mi = backend.mitsuba()
    import drjit as dr

    h, w = cam.height, cam.width
    ray, z_per_t = pixel_rays(cam)
    flags = mi.RayFlags.Minimal | mi.RayFlags.ShadingFrame | mi.RayFlags.UV
    si = mi_scene.ray_intersect(ray, flags, True)
    valid = si.is_valid()
    depth = dr.select(valid, si.t * z_per_t, 0.0)
    # Normals face the viewer whatever the winding: the geometric normal is turned against
    # the ray, then the shading normal onto the geometric normal's side.
    facing = dr.select(dr.dot(si.n, ray.d) > 0, -si.n, si.n)
    shading = dr.select(dr.dot(si.sh_frame.n, facing) < 0, -si.sh_frame.n, si.sh_frame.n)
    normal = dr.select(valid, shading, 0.0)
    position = dr.select(valid, si.p, 0.0)
    uv = dr.select(valid, si.uv, 0.0)
    prim = dr.select(valid, si.prim_index, 0)
    dr.eval(depth, normal, position, uv, prim)
    valid_np = _np(valid, 1).astype(bool)
    part = np.where(valid_np, scene.face_part[_np(prim, 1)] + 1, 0).astype(np.int32).reshape(h, w)
    depth_np = _np(depth, 1).astype(np.float32).reshape(h, w)
    normal_np = _np(normal, 3).astype(np.float32).reshape(h, w, 3)
    uv_np = _np(uv, 2).astype(np.float32).reshape(h, w, 2)
    if scene.uv is None:
        uv_np[:] = 0.0
    return GBuffers(depth_np, normal_np, _np(position, 3).astype(np.float32).reshape(h, w, 3), uv_np, part,
                    contours(depth_np, normal_np, part))


def contours(
    depth: np.ndarray, normal: np.ndarray, part: np.ndarray, depth_rel: float = 0.02, normal_deg: float = 35.0
) -> np.ndarray:
    """One-pixel line art from depth jumps, normal creases and part boundaries.

    Depth jumps are found on inverse depth, which is affine across the image for a plane:
    a step between two pixels counts when it exceeds ``depth_rel`` of the inverse depth
    and three times the smaller of the neighbouring steps, so receding planes seen at
    grazing angles draw no lines. An edge is drawn on the nearer pixel (the occluding
    side), so silhouettes hug the foreground object like ControlNet lineart input.

    Args:
        depth: (H, W) z depth, 0 = background. normal: (H, W, 3) unit normals.
        part: (H, W) part ids. depth_rel: relative inverse-depth step of a discontinuity.
        normal_deg: angle between normals that counts as a crease.
    Returns:
        (H, W) float32, 1 on lines, 0 elsewhere.
    """
    lines = np.zeros(depth.shape, bool)
    cos_t = np.cos(np.radians(normal_deg))
    inv = np.where(depth > 0, 1.0 / np.maximum(depth, 1e-12), 0.0)
    for axis in (0, 1):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        a, b = tuple(a), tuple(b)
        za, zb = depth[a], depth[b]
        cover_a, cover_b = za > 0, zb > 0
        both = cover_a & cover_b
        step = np.abs(np.diff(inv, axis=axis))
        pad = [(0, 0), (0, 0)]
        pad[axis] = (1, 1)
        sp = np.pad(step, pad, mode="edge")
        n = step.shape[axis]
        prev, nxt = np.take(sp, range(0, n), axis=axis), np.take(sp, range(2, n + 2), axis=axis)
        jump = both & (step > depth_rel * np.maximum(inv[a], inv[b])) & (step > 3.0 * np.minimum(prev, nxt))
        crease = both & (np.sum(normal[a] * normal[b], axis=-1) < cos_t)
        boundary = (part[a] != part[b]) | (cover_a != cover_b)
        edge = jump | crease | boundary
        # Draw on the nearer (or the only covered) side of the edge.
        a_near = (cover_a & ~cover_b) | (both & (za <= zb))
        lines[a] |= edge & a_near
        lines[b] |= edge & ~a_near
    return lines.astype(np.float32)

