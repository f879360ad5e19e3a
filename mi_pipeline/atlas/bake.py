"""Bake per-view maps into the UV atlas by masked photo blending (Callieri et al. 2008).

Every texel inside a chart is projected into each view. A view sees the texel when the
texel's camera z agrees with the view's depth map: the depth map is sampled as bilinearly
interpolated *inverse* depth, which is exact on planes (1/z is affine in image space) and
mixes foreground and background across a depth edge, so texels within a pixel of an
occlusion boundary fail the test instead of leaking colour across it. ``visibility="rays"``
replaces the depth test by one Mitsuba shadow ray per texel and view (a reference).

A visible observation is weighted by the product of masks:

- angle: ``|cos|`` between the texel normal and the direction to the camera, to a power;
- distance: ``(1 m / d)^p`` with ``d`` the texel-camera distance in meters;
- border: distance to the image border in pixels, a linear ramp over ``border_px``;
- depth edges: distance to the nearest depth discontinuity of the view (Euclidean
  distance transform), a linear ramp over ``edge_px``.

Weights are normalized over views per texel; basecolor is blended in linear RGB and every
map on its own. A texel no view saw takes the area-weighted mean of the seen texels of its
UV chart, else of its part (a wall's hidden half is that wall's colour, not whatever
chart the packer put beside it), plus the nearest seen texel's deviation from that mean
when it lies in the same chart, fading with distance (so the fill meets the seen texels
without a seam); texels of parts no view saw, and the gutters outside the charts, are
filled by push-pull (:mod:`.gutter`).

Maps are sampled at the nearest pixel by default: at a crease a bilinear sample mixes in
the neighbouring face. When a view also carries its G-buffer normals and part ids
(``GUIDES``), a pixel showing another surface orientation or another part than the
texel's is ignored, which removes the remaining half-pixel bands of the wrong face.

``consensus`` pools each part's (or chart's) roughness and metallic observations over all
views into a weighted median and replaces the texels' blends by it or shrinks them toward
it (:mod:`.consensus`); basecolor stays spatially varying. Inside texels keep their values
and the gutters are filled again from them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy import ndimage

from mi_pipeline import backend
from mi_pipeline.atlas.consensus import CONSENSUS_MAPS, consensus
from mi_pipeline.atlas.gutter import group_means, push_pull
from mi_pipeline.atlas.rasterize import TexelMap
from mi_pipeline.camera import Camera
from mi_pipeline.scene.mesh import Scene

MAP_CHANNELS = {"basecolor": 3, "roughness": 1, "metallic": 1}
# How far (a fraction of the atlas' side) a hole's fill keeps the nearest seen texel's deviation from its chart's mean.
FILL_FADE = 1.0 / 128.0
# Optional per-view guides in a view's maps: world normals (H, W, 3) and part ids (H, W).
GUIDES = {"normal": 3, "part": 1}

# One view: its camera, its (H, W) camera-z depth map (0 = no surface) and its maps
# (basecolor (H, W, 3) linear RGB, roughness (H, W), metallic (H, W); any subset, plus
# the optional GUIDES).
View = tuple[Camera, np.ndarray, dict[str, np.ndarray]]


@dataclass(frozen=True)
class BlendConfig:
    """Masked photo blending settings."""

    angle_power: float = 2.0
    """Exponent of the |cos| angle weight."""
    distance_power: float = 2.0
    """Exponent p of the (1 m / distance)^p weight."""
    min_cos: float = 0.05
    """Observations at more grazing angles than this |cos| are dropped."""
    border_px: float = 16.0
    """Ramp width (pixels) of the weight rising from the image border."""
    edge_px: float = 8.0
    """Ramp width (pixels) of the weight rising from depth discontinuities."""
    edge_rel: float = 0.02
    """Relative inverse-depth step between neighbouring pixels that marks a discontinuity."""
    depth_rel_tol: float = 0.005
    """Visibility tolerance as a fraction of the texel's camera z."""
    depth_abs_tol: float = 0.002
    """Visibility tolerance added in meters."""
    visibility: Literal["depth", "rays"] = "depth"
    """"depth" (depth-map test) or "rays" (Mitsuba ray tests; needs ``mi_scene``)."""
    sampling: Literal["nearest", "bilinear"] = "nearest"
    """How the views' maps are sampled: "bilinear" or "nearest" (the pixel the texel falls in)."""
    normal_cos: float = 0.8
    """With per-view "normal" maps, pixels whose normal differs more from the texel's are ignored."""
    fill: bool = True
    """Fill unseen texels (from their chart's or part's seen texels) and gutters (push-pull)."""
    consensus: Literal["off", "median", "shrink"] = "off"
    """Roughness and metallic across views: off (per-texel blend), median (each group's weighted median over all views), shrink (pulled toward it where views disagree more than the group varies)."""
    consensus_group: Literal["part", "chart"] = "part"
    """What the consensus pools: a part, or one UV chart of a part."""

    def __post_init__(self) -> None:
        if self.visibility not in ("depth", "rays"):
            raise ValueError(f"bake: visibility must be 'depth' or 'rays', got {self.visibility!r}")
        if self.sampling not in ("nearest", "bilinear"):
            raise ValueError(f"bake: sampling must be 'nearest' or 'bilinear', got {self.sampling!r}")
        if self.consensus not in ("off", "median", "shrink") or self.consensus_group not in ("part", "chart"):
            raise ValueError(f"bake: consensus must be off, median or shrink and consensus-group part or chart, "
                             f"got {self.consensus!r}, {self.consensus_group!r}")
        if not 0.0 <= self.min_cos < 1.0 or not -1.0 <= self.normal_cos <= 1.0:
            raise ValueError("bake: min-cos must lie in [0, 1) and normal-cos in [-1, 1]")
        if min(self.border_px, self.edge_px, self.depth_rel_tol, self.depth_abs_tol, self.edge_rel) < 0:
            raise ValueError("bake: ramp widths and tolerances must be >= 0")


@dataclass
class BakeResult:
    """Baked atlas textures, (S, S[, 3]) float32 over the UV atlas (row 0 is v = 0).

    Attributes:
        basecolor: (S, S, 3) linear RGB.
        roughness: (S, S) perceptual roughness.
        metallic: (S, S).
        weight: (S, S) total blending weight over all views (0 = unseen or outside).
        coverage: (S, S) bool, inside texels that some view saw.
        unseen_fraction: fraction of the charts' surface no view saw; area-weighted when
            :func:`bake` got ``texel_area``, else a fraction of inside texels.
        maps: every baked map by name (the three above when all were given).
    """

    basecolor: np.ndarray | None
    roughness: np.ndarray | None
    metallic: np.ndarray | None
    weight: np.ndarray
    coverage: np.ndarray
    unseen_fraction: float
    maps: dict[str, np.ndarray]


def texel_area(scene: Scene, texels: TexelMap) -> np.ndarray:
    """(S, S) world area in m^2 that each inside texel covers (0 outside charts).

    A texel of triangle t covers area(t) / uv_area(t) / S^2.
    """
    s = texels.size
    uv = scene.uv[scene.faces].astype(np.float64)
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    uv_area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    density = scene.face_areas() / np.maximum(uv_area, 1e-18) / (s * s)
    return np.where(texels.inside, density[np.maximum(texels.face, 0)], 0.0).astype(np.float32)


def image_weight(depth: np.ndarray, config: BlendConfig) -> np.ndarray:
    """(H, W) float32 border x depth-edge mask of one view, in [0, 1].

    A depth discontinuity lies between neighbouring pixels whose inverse depths differ by
    more than ``edge_rel`` of the larger one and by three times the smaller neighbouring
    step (so grazing planes draw none); coverage changes count too (inverse depth 0).
    Both pixels of the pair are marked.
    """
    h, w = depth.shape
    covered = depth > 0
    inv = np.where(covered, 1.0 / np.maximum(depth, 1e-12), 0.0).astype(np.float32)
    edges = np.zeros((h, w), bool)
    for axis in (0, 1):
        step = np.abs(np.diff(inv, axis=axis))
        big = np.maximum(inv[:-1], inv[1:]) if axis == 0 else np.maximum(inv[:, :-1], inv[:, 1:])
        # Steps on receding planes grow smoothly; a jump also dwarfs its neighbouring steps.
        sp = np.pad(step, [(1, 1) if i == axis else (0, 0) for i in range(2)], mode="edge")
        n = step.shape[axis]
        nb = np.minimum(np.take(sp, range(0, n), axis), np.take(sp, range(2, n + 2), axis))
        jump = (step > config.edge_rel * big) & (step > 3.0 * nb)
        lo = [slice(None)] * 2
        hi = [slice(None)] * 2
        lo[axis], hi[axis] = slice(None, -1), slice(1, None)
        edges[tuple(lo)] |= jump
        edges[tuple(hi)] |= jump
    d_edge = ndimage.distance_transform_edt(~edges) if edges.any() else np.full((h, w), np.inf)
    # Distance of each pixel centre to the nearest image border.
    jj, ii = np.arange(w) + 0.5, np.arange(h) + 0.5
    d_border = np.minimum(np.minimum(ii, h - ii)[:, None], np.minimum(jj, w - jj)[None, :])
    ramp_e = np.clip(d_edge / max(config.edge_px, 1e-6), 0.0, 1.0)
    ramp_b = np.clip(d_border / max(config.border_px, 1e-6), 0.0, 1.0)
    return np.where(covered, ramp_e * ramp_b, 0.0).astype(np.float32)


def _map_names(views: list[View]) -> list[str]:
    names = [k for k in MAP_CHANNELS if all(k in v[2] for v in views)]
    if not names:
        raise ValueError("bake: the views share none of the maps basecolor / roughness / metallic")
    return names


def _check_view(cam: Camera, depth: np.ndarray, maps: dict[str, np.ndarray], names: list[str]) -> None:
    if depth.shape != (cam.height, cam.width):
        raise ValueError(f"bake: view '{cam.name}' depth is {depth.shape}, camera is {cam.height}x{cam.width}")
    for k in names:
        want = (cam.height, cam.width) + ((3,) if MAP_CHANNELS[k] == 3 else ())
        if np.shape(maps[k]) != want:
            raise ValueError(f"bake: view '{cam.name}' {k} is {np.shape(maps[k])}, expected {want}")


def bake(
    texels: TexelMap,
    views: list[View],
    config: BlendConfig = BlendConfig(),
    texel_area: np.ndarray | None = None,
    mi_scene: Any = None,
) -> BakeResult:
    """Blend the views' maps into the atlas (see module docstring).

    Args:
        texels: the rasterized atlas (world positions and normals of its texels).
        views: (camera, depth (H, W) camera z in meters, maps) per view.
        config: blending settings.
        texel_area: (S, S) world area per texel (:func:`texel_area`) to weight the unseen
            fraction by area; None counts texels.
        mi_scene: the Mitsuba scene, needed only for ``config.visibility == "rays"``.
    Raises:
        ValueError: no views, no common map, or a view whose arrays do not match its camera.
    """
    mi = backend.mitsuba()
    import drjit as dr

    if not views:
        raise ValueError("bake needs at least one view")
    if config.visibility == "rays" and mi_scene is None:
        raise ValueError("bake: visibility='rays' needs mi_scene")
    names = _map_names(views)
    s = texels.size
    inside = texels.inside.ravel()
    idx = np.flatnonzero(inside)
    p_np = texels.position.reshape(-1, 3)[idx]
    n_np = texels.normal.reshape(-1, 3)[idx]
    p = mi.Point3f(*(mi.Float(np.ascontiguousarray(p_np[:, i])) for i in range(3)))
    n = mi.Vector3f(*(mi.Float(np.ascontiguousarray(n_np[:, i])) for i in range(3)))
    part = mi.Float(texels.part.ravel()[idx].astype(np.float32))
    n_ch = sum(MAP_CHANNELS[k] for k in names)
    w_sum = dr.zeros(mi.Float, len(idx))
    acc = [dr.zeros(mi.Float, len(idx)) for _ in range(n_ch)]
    mode = dr.FilterMode.Linear if config.sampling == "bilinear" else dr.FilterMode.Nearest
    # The channels the consensus pools, and each view's observations of them: (texel, weight, values).
    offset = dict(zip(names, np.cumsum([0] + [MAP_CHANNELS[k] for k in names]).tolist()))
    pooled = [offset[k] for k in CONSENSUS_MAPS if k in names] if config.consensus != "off" else []
    observed: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for cam, depth, maps in views:
        depth = np.asarray(depth, np.float32)
        _check_view(cam, depth, maps, names)
        h, w_px = depth.shape
        # Geometry texture (always bilinear): inverse depth and the border x edge mask.
        inv = np.where(depth > 0, 1.0 / np.maximum(depth, 1e-12), 0.0).astype(np.float32)
        tex_geo = mi.Texture2f(mi.TensorXf(np.stack([inv, image_weight(depth, config)], axis=-1)),
                               filter_mode=dr.FilterMode.Linear, wrap_mode=dr.WrapMode.Clamp)
        # Value texture: the maps' channels, then the optional guides (normal, part).
        guides = [k for k in GUIDES if k in maps]
        chans = [np.asarray(maps[k], np.float32).reshape(h, w_px, -1) for k in names + guides]
        tex_val = mi.Texture2f(mi.TensorXf(np.ascontiguousarray(np.concatenate(chans, axis=-1))),
                               filter_mode=mode, wrap_mode=dr.WrapMode.Clamp)
        # World -> camera space (the rotation's columns are the camera axes).
        r = cam.to_world[:3, :3]
        d = p - mi.Point3f(*cam.origin.tolist())
        xc, yc, zc = (dr.dot(d, mi.Vector3f(*r[:, i].tolist())) for i in range(3))
        zs = dr.maximum(zc, 1e-6)
        # Camera +x is image left and +y up, so pixel u and v run against them.
        u = 0.5 * cam.width - cam.focal_px * xc / zs
        v = 0.5 * cam.height - cam.focal_px * yc / zs
        in_frame = (zc > 1e-4) & (u >= 0) & (u <= cam.width) & (v >= 0) & (v <= cam.height)
        pos = mi.Point2f(u / cam.width, v / cam.height)
        inv_z, mask = tex_geo.eval(pos, in_frame)
        val = tex_val.eval(pos, in_frame)
        dist = dr.norm(d)
        cos = dr.abs(dr.dot(n, -d)) / dr.maximum(dist, 1e-9)
        if config.visibility == "depth":
            # |1/z_texel - 1/z_map| * z_texel: relative depth error against the interpolated map.
            tol = config.depth_rel_tol + config.depth_abs_tol / zs
            visible = in_frame & (dr.abs(inv_z * zs - 1.0) <= tol)
        else:
            # A shadow ray from the texel (offset off its surface) to the camera centre.
            eps = 1e-3 * dr.maximum(dist, 1.0)
            ray = mi.Ray3f(p + n * dr.sign(dr.dot(n, -d)) * eps, -d / dist, dist - 2.0 * eps)
            visible = in_frame & (inv_z > 0) & ~mi_scene.ray_test(ray, in_frame)
        c0 = n_ch
        if "normal" in guides:
            # The pixel must show the same surface orientation (no sampling across creases),
            # on either side: view normals face the camera, texel normals follow the winding.
            nv = mi.Vector3f(*val[c0:c0 + 3])
            visible &= dr.abs(dr.dot(nv, n)) >= config.normal_cos * dr.norm(nv)
            c0 += 3
        if "part" in guides:
            visible &= dr.abs(val[c0] - part) < 0.5
        w = dr.power(cos, config.angle_power) * dr.power(dr.rcp(dr.maximum(dist, 1e-6)), config.distance_power)
        w = dr.select(visible & (cos >= config.min_cos), w * mask, 0.0)
        w_sum += w
        for c in range(n_ch):
            acc[c] += w * val[c]
        # Evaluate per view so each kernel stays small and the view's texture can be freed.
        if pooled:
            dr.eval(w_sum, acc, w, [val[c] for c in pooled])
            w_view = np.asarray(w, np.float32)
            k = np.flatnonzero(w_view > 0).astype(np.int32)
            observed.append((k, w_view[k], np.stack([np.asarray(val[c], np.float32)[k] for c in pooled], axis=1)))
        else:
            dr.eval(w_sum, acc)
    w_np = np.asarray(w_sum, np.float32)
    seen = w_np > 0
    blended = np.stack([np.asarray(a, np.float32) for a in acc], axis=1) / np.maximum(w_np, 1e-30)[:, None]
    atlas = np.zeros((s * s, n_ch), np.float32)
    atlas[idx[seen]] = blended[seen]
    weight = np.zeros(s * s, np.float32)
    weight[idx] = w_np
    coverage = (weight > 0).reshape(s, s)
    atlas = atlas.reshape(s, s, n_ch)
    area = texels.inside.astype(np.float64) if texel_area is None else np.asarray(texel_area, np.float64)
    if config.fill:
        # A hole of a seen chart (else part) takes the group's mean plus the deviation from it of the
        # nearest seen texel of the same chart, fading over FILL_FADE of the atlas' side: no seam
        # where the seen texels end, the chart's colour away from them.
        mean, grouped = group_means(atlas, coverage, [texels.chart, texels.part - 1], area)
        dist, (ii, jj) = ndimage.distance_transform_edt(~coverage, return_indices=True)
        same = texels.chart[ii, jj] == texels.chart
        fade = np.where(same, np.exp(-dist / (FILL_FADE * s)), 0.0).astype(np.float32)[..., None]
        hole = (grouped & ~coverage)[..., None]
        atlas = np.where(hole, np.clip(mean + fade * (atlas - mean)[ii, jj], 0.0, 1.0), atlas)
        atlas = push_pull(atlas, coverage | grouped)
    if pooled:
        group = (texels.part if config.consensus_group == "part" else texels.chart).ravel()[idx]
        texel, w_obs, v_obs = (np.concatenate(x) for x in zip(*observed))
        values, applied = consensus(blended[:, pooled], texel, w_obs, v_obs, group, config.consensus)
        flat = atlas.reshape(s * s, n_ch)
        flat[np.ix_(idx[applied], pooled)] = values[applied]
        if config.fill:
            # Gutters filled again from the charts' new values; inside texels are kept.
            atlas[..., pooled] = push_pull(atlas[..., pooled], texels.inside)
    total = float(area[texels.inside].sum())
    unseen = float(area[texels.inside & ~coverage].sum()) / total if total > 0 else 1.0
    out: dict[str, np.ndarray] = {}
    c0 = 0
    for k in names:
        c = MAP_CHANNELS[k]
        out[k] = atlas[..., c0:c0 + c] if c > 1 else atlas[..., c0]
        c0 += c
    return BakeResult(out.get("basecolor"), out.get("roughness"), out.get("metallic"), weight.reshape(s, s),
                      coverage, unseen, out)
