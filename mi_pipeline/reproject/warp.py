"""Backward warp of source views into a target view with Dr.Jit (depth-tested).

Every target pixel's 3D point (its depth unprojected through the pixel centre) is
projected into each source camera with the pinhole model of
:meth:`mi_pipeline.camera.Camera.project`. A source contributes when the point falls
inside its image, in front of it, and the source sees it:

- **Depth test, per bilinear neighbour.** Each of the 4 source pixels around the
  projected point passes when ``|z_proj - z_src| <= depth_tol * z_proj`` (z is source
  camera-space depth; the tolerance scales with depth as in the paper, 0.02). The colour
  is the bilinear blend of the passing neighbours only, renormalised, so colour never
  leaks across a depth edge. The point is visible when the passing neighbours hold at
  least half of the bilinear weight: that puts the occlusion edge half-way between the
  source's pixel centres, the best estimate from sampled depth.
- **Cubic interpolation (optional).** ``interpolation="cubic"`` blends the 4 x 4 source
  pixels around the point with Catmull-Rom weights (Keys, a = -0.5: interpolating, exact
  on quadratics, where bilinear is exact only on linear images). Visibility is the
  bilinear depth test's, and the footprint must be planar: on a plane 1 / z is affine in
  pixel coordinates, so its second differences along every row and column of the taps
  stay within ``depth_tol`` of 1 / z. Where a depth edge crosses the footprint they do
  not, and the point is unknown: a kernel with negative lobes cannot be renormalised over
  part of its taps, and a relative depth test on taps 2 pixels away would also reject
  planes seen at grazing angles.
- **Ray test (optional).** With ``mi_scene``, visibility is decided exactly instead by
  ``mi_scene.ray_test`` from the point towards the source camera; the per-neighbour
  depth test then only selects the colours (at least one neighbour must pass).

Sources are blended in linear space with one of two weightings:

- ``"angle"``: ``w_s = ((1 + cos a_s) / 2) ** ANGLE_POWER`` where ``a_s`` is the angle at
  the point between the target's and the source's viewing rays. Without normals this is
  the proxy for "which source saw this surface most like the target does"; with
  ``ANGLE_POWER = 8`` a source 25 degrees away weighs 0.68, 50 degrees away 0.20.
- ``"first"``: the earliest valid source in the list wins (the paper's progressive
  scheme keeps what earlier views established).

Two Dr.Jit kernels run per call: one packs every source's colour and depth into 4-float
packets (one packet gather per neighbour instead of C + 1 scalar gathers), then one fused
kernel does all the per-pixel work for all sources. Camera parameters and image sizes
enter the kernels as gathered inputs, not literals, so they are compiled once per (number
of sources, channels, weighting, interpolation, ray test) and reused for any cameras and sizes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from mi_pipeline import backend
from mi_pipeline.camera import Camera

_ANGLE_SQUARINGS = 3  # the angle weight is raised to 2 ** 3 by repeated squaring in the kernel
ANGLE_POWER = 2**_ANGLE_SQUARINGS
WEIGHTINGS = ("angle", "first")
INTERPOLATIONS = ("bilinear", "cubic")
# Ray test: origin offset and shortened reach, as fractions of the point-camera distance.
_RAY_EPS = 1e-3

Source = tuple[Camera, np.ndarray, np.ndarray]


@dataclass
class ReprojectResult:
    """The warp of the sources into the target view.

    Attributes:
        image: (H, W, C) float32 linear colour, 0 where unknown (from :func:`reproject`, a
            channel-last view of planar (C, H, W) memory).
        known: (H, W) bool, True where at least one source sees the pixel's point.
        weights: (S, H, W) float32 normalised contribution of each source (sums to 1
            where known, 0 elsewhere).
    """

    image: np.ndarray
    known: np.ndarray
    weights: np.ndarray


# Per camera in the kernel's parameter array: to_world rotation (9, row major), origin (3),
# focal length f, principal point (cx, cy), width, height (pixels).
_CAM_FLOATS = 17


def _camera_params(cam: Camera) -> np.ndarray:
    """(_CAM_FLOATS,) float32 constants of ``cam`` for the kernel's parameter array."""
    return np.concatenate([cam.to_world[:3, :3].ravel(), cam.origin,
                           [cam.focal_px, 0.5 * cam.width, 0.5 * cam.height, cam.width, cam.height]]).astype(np.float32)


def _camera(mi: Any, dr: Any, params: Any, k: int) -> dict[str, Any]:
    """Camera ``k`` of the parameter array as Dr.Jit values.

    Gathered from one uploaded array, so they are kernel inputs rather than literals and
    the compiled kernel does not depend on the cameras.
    """
    c = [dr.gather(mi.Float, params, mi.UInt32(k * _CAM_FLOATS + i)) for i in range(_CAM_FLOATS)]
    return {
        "to_world": mi.Matrix3f(c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8]),
        "to_cam": mi.Matrix3f(c[0], c[3], c[6], c[1], c[4], c[7], c[2], c[5], c[8]),
        "origin": mi.Point3f(c[9], c[10], c[11]),
        "f": c[12],
        "cx": c[13],
        "cy": c[14],
        "w": c[15],
        "h": c[16],
        "wi": mi.Int32(c[15]),
    }


def check_inputs(target_cam: Camera, target_depth: np.ndarray, sources: Sequence[Source], weighting: str,
                 interpolation: str = "bilinear") -> int:
    """Validate the arguments of :func:`reproject` (shapes, weighting, interpolation); returns the channel count C."""
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
    if interpolation not in INTERPOLATIONS:
        raise ValueError(f"interpolation must be one of {INTERPOLATIONS}, got {interpolation!r}")
    if np.shape(target_depth) != (target_cam.height, target_cam.width):
        raise ValueError(f"target depth must be (H, W) = {(target_cam.height, target_cam.width)}, got {np.shape(target_depth)}")
    if not sources:
        raise ValueError("reproject needs at least one source view")
    channels = None
    for k, (cam, image, depth) in enumerate(sources):
        hw = (cam.height, cam.width)
        if np.ndim(image) != 3 or np.shape(image)[:2] != hw or np.shape(depth) != hw:
            raise ValueError(f"source {k}: image must be (H, W, C) and depth (H, W) with (H, W) = {hw}")
        if channels is None:
            channels = np.shape(image)[2]
        elif np.shape(image)[2] != channels:
            raise ValueError(f"source {k}: {np.shape(image)[2]} channels, source 0 has {channels}")
    return int(channels)


def _packets(channels: int) -> int:
    """Number of 4-float packets holding one pixel's C colour channels and its depth."""
    return (channels + 4) // 4


def _pack(mi: Any, dr: Any, image: np.ndarray, depth: np.ndarray, channels: int) -> Any:
    """One source as a flat Dr.Jit array of per-pixel [colour (C), depth, zero padding].

    Each pixel fills whole 4-float packets, so the warp kernel fetches a neighbour's
    colour and depth with one packet gather instead of C + 1 scalar gathers.
    """
    stride = 4 * _packets(channels)
    img = mi.Float(np.ascontiguousarray(image, dtype=np.float32).ravel())
    dep = mi.Float(np.ascontiguousarray(depth, dtype=np.float32).ravel())
    j = dr.arange(mi.UInt32, depth.size * stride)
    pixel, ch = j // stride, j % stride
    colour = dr.gather(mi.Float, img, pixel * channels + ch, ch < channels)
    return dr.select(ch < channels, colour, dr.gather(mi.Float, dep, pixel, ch == channels))


def _catmull_rom(f: Any) -> tuple[Any, Any, Any, Any]:
    """Weights of the taps at offsets -1, 0, 1, 2 from ``floor`` for fraction ``f`` in [0, 1) (they sum to 1)."""
    f2 = f * f
    f3 = f2 * f
    return (0.5 * (2.0 * f2 - f3 - f), 0.5 * (3.0 * f3 - 5.0 * f2 + 2.0),
            0.5 * (4.0 * f2 - 3.0 * f3 + f), 0.5 * (f3 - f2))


def _sample_source(mi: Any, dr: Any, p: Any, cam: dict[str, Any], packed: Any, channels: int,
                   tol: Any, covered: Any, interpolation: str) -> tuple[Any, list[Any], Any]:
    """Project points ``p`` into one source and sample it (Dr.Jit, traced into the kernel).

    Returns the visibility mask, the C colour channels and the mask of points whose colour
    is defined (inside the image with some passing bilinear neighbour, and for cubic a
    planar footprint).
    """
    # World -> source camera space -> continuous pixel coordinates (Camera.project).
    q = cam["to_cam"] @ (p - cam["origin"])
    z = q.z
    inv_z = dr.rcp(z)
    u = cam["cx"] - cam["f"] * q.x * inv_z
    v = cam["cy"] - cam["f"] * q.y * inv_z
    inside = covered & (z > 0) & (u >= 0) & (u < cam["w"]) & (v >= 0) & (v < cam["h"])
    # Interpolation footprint: the pixel centres around (u, v), clamped to the image.
    x, y = u - 0.5, v - 0.5
    x0, y0 = dr.floor(x), dr.floor(y)
    fx, fy = x - x0, y - y0
    cubic = interpolation == "cubic"
    offsets = (-1, 0, 1, 2) if cubic else (0, 1)
    # Edge extension: taps outside the image repeat its outermost pixels; gathers are
    # masked by ``inside`` for the rest.
    xs = [mi.Int32(dr.clip(x0 + o, 0.0, cam["w"] - 1.0)) for o in offsets]
    ys = [mi.Int32(dr.clip(y0 + o, 0.0, cam["h"] - 1.0)) for o in offsets]
    bx, by = (1.0 - fx, fx), (1.0 - fy, fy)
    cx, cy = (_catmull_rom(fx), _catmull_rom(fy)) if cubic else (None, None)
    n_packets = _packets(channels)
    wsum = mi.Float(0.0)
    acc = [mi.Float(0.0) for _ in range(channels)]  # bilinear colour, or the cubic one
    inv_depth = [[None] * len(offsets) for _ in offsets]
    surface = mi.Bool(True)
    for j, oy in enumerate(offsets):
        for i, ox in enumerate(offsets):
            idx = mi.UInt32(ys[j] * cam["wi"] + xs[i]) * n_packets
            # The neighbour's [colour, depth, pad] as packet gathers (Vector4f is just 4 floats here).
            texel = [x for k in range(n_packets) for x in dr.gather(mi.Vector4f, packed, idx + k, inside)]
            depth = texel[channels]
            if cubic:
                inv_depth[j][i] = dr.rcp(depth)
                surface = surface & (depth > 0)
                for c in range(channels):
                    acc[c] = dr.fma(cx[i] * cy[j], texel[c], acc[c])
            if ox in (0, 1) and oy in (0, 1):
                # Bilinear neighbour with its depth test (visibility for both interpolations);
                # failing ones drop out of the bilinear blend.
                w = dr.select(dr.abs(z - depth) <= tol * z, bx[ox] * by[oy], 0.0)
                wsum = wsum + w
                if not cubic:
                    for c in range(channels):
                        acc[c] = dr.fma(w, texel[c], acc[c])
    visible = inside & (wsum >= 0.5)
    if cubic:
        # On a plane 1 / z is affine in pixel coordinates: its second differences along every
        # row and column of the footprint stay small unless a depth edge crosses it.
        planar = surface
        for a in range(4):
            for b in (1, 2):
                for q0, q1, q2 in ((inv_depth[a][b - 1], inv_depth[a][b], inv_depth[a][b + 1]),
                                   (inv_depth[b - 1][a], inv_depth[b][a], inv_depth[b + 1][a])):
                    planar = planar & (dr.abs(q0 - 2.0 * q1 + q2) <= tol * q1)
        return visible & planar, acc, inside & planar & (wsum > 0)
    inv = dr.select(wsum > 0, dr.rcp(wsum), 0.0)
    return visible, [a * inv for a in acc], inside & (wsum > 0)


def reproject(
    target_cam: Camera,
    target_depth: np.ndarray,
    sources: Sequence[Source],
    depth_tol: float = 0.02,
    weighting: str = "angle",
    mi_scene: Any | None = None,
    interpolation: str = "bilinear",
) -> ReprojectResult:
    """Warp source views into ``target_cam`` (backward warp, depth-tested, linear blend).

    Args:
        target_cam: the view to fill.
        target_depth: (H, W) camera-space z of the target in meters, 0 = no surface
            (those pixels stay unknown).
        sources: (camera, image (Hs, Ws, C) float32 LINEAR, depth (Hs, Ws) camera z in
            meters, 0 = no surface) per source view, earliest first.
        depth_tol: relative depth tolerance of the visibility test (fraction of z).
        weighting: ``"angle"`` or ``"first"`` (see the module docstring).
        mi_scene: optional Mitsuba scene; when given, visibility is an exact ray test.
        interpolation: ``"bilinear"`` or ``"cubic"`` (see the module docstring).
    Returns:
        :class:`ReprojectResult` with (H, W, C) image, (H, W) known, (S, H, W) weights.
    """
    channels = check_inputs(target_cam, target_depth, sources, weighting, interpolation)
    mi = backend.mitsuba()
    import drjit as dr

    h, w = target_cam.height, target_cam.width
    n = h * w
    if n >= 2**23:
        raise ValueError(f"reproject: a {w}x{h} target has over 2^23 pixels, beyond the kernel's exact float32 indexing")
    # One upload of every constant: the cameras (target first), then the depth tolerance.
    params = mi.Float(np.concatenate([_camera_params(c) for c in [target_cam] + [s[0] for s in sources]]
                                     + [np.array([depth_tol], np.float32)]))
    tc = _camera(mi, dr, params, 0)
    tol = dr.gather(mi.Float, params, mi.UInt32(_CAM_FLOATS * (len(sources) + 1)))
    # Target pixel centres in float arithmetic: idx + 0.5 is exact below 2**23 pixels (no integer division).
    pix = dr.arange(mi.Int32, n)
    idx = mi.Float(pix)
    row = dr.floor((idx + 0.5) / tc["w"])
    u = idx - row * tc["w"] + 0.5
    v = row + 0.5
    # The pixels' 3D points (Camera.unproject) and the target's unit viewing rays.
    # Gathered rather than loaded: a direct load would bake the numpy buffer's alignment
    # into the kernel and compile a second variant for misaligned inputs.
    z_t = dr.gather(mi.Float, mi.Float(np.ascontiguousarray(target_depth, dtype=np.float32).ravel()), pix)
    d_cam = mi.Vector3f((tc["cx"] - u) / tc["f"], (tc["cy"] - v) / tc["f"], 1.0)
    p = tc["to_world"] @ (d_cam * z_t) + tc["origin"]
    covered = z_t > 0
    ray_t = tc["to_world"] @ (d_cam * dr.rsqrt(dr.squared_norm(d_cam)))

    valids, colours, raw = [], [], []
    taken = mi.Bool(False)
    packed = [_pack(mi, dr, image, np.asarray(depth), channels) for _, image, depth in sources]
    dr.eval(packed)
    for k, source in enumerate(packed, start=1):
        sc = _camera(mi, dr, params, k)
        valid, colour, defined = _sample_source(mi, dr, p, sc, source, channels, tol, covered, interpolation)
        to_src = sc["origin"] - p
        inv_dist = dr.rsqrt(dr.squared_norm(to_src))
        dir_s = to_src * inv_dist
        if mi_scene is not None:
            # Exact visibility: shadow ray from the point (offset off its surface) to the source.
            dist = dr.rcp(inv_dist)
            ray = mi.Ray3f(p + dir_s * (_RAY_EPS * dist), dir_s, dist * (1.0 - 2.0 * _RAY_EPS))
            valid = defined & ~mi_scene.ray_test(ray, defined)
        if weighting == "angle":
            # cos of the angle between the target's ray and the source's ray (-dir_s) at the point.
            t = 0.5 - 0.5 * dr.dot(ray_t, dir_s)
            for _ in range(_ANGLE_SQUARINGS):
                t = t * t
            raw.append(dr.select(valid, t, 0.0))
        else:
            raw.append(dr.select(valid & ~taken, 1.0, 0.0))
            taken = taken | valid
        valids.append(valid)
        colours.append(colour)

    # Normalise the source weights and blend in linear space.
    total = raw[0]
    for r in raw[1:]:
        total = total + r
    inv_total = dr.select(total > 0, dr.rcp(total), 0.0)
    weights = [r * inv_total for r in raw]
    known = valids[0]
    for m in valids[1:]:
        known = known | m
    out = []
    for c in range(channels):
        acc = mi.Float(0.0)
        for wgt, col in zip(weights, colours):
            acc = dr.fma(wgt, col[c], acc)
        out.append(acc)
    dr.eval(out, known, weights)

    # Channel planes are copied contiguously; the (H, W, C) image is a view of them.
    image_np = np.moveaxis(np.stack([np.asarray(a) for a in out]).reshape(channels, h, w), 0, -1)
    weights_np = np.stack([np.asarray(a) for a in weights]).reshape(len(sources), h, w)
    return ReprojectResult(image_np, np.asarray(known).reshape(h, w), weights_np)
