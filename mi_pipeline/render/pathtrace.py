"""Denoised path tracing: the one renderer of every path-traced picture.

Mitsuba's ``aov`` integrator wraps the path tracer, so one pass gives the colour and, from
the same camera samples, the first hit's albedo and shading normal. Intel Open Image
Denoise (``pyoidn``) then filters the HDR colour, guided by those two buffers. The raw
colour of that pass is kept beside the denoised one: it is the unbiased Monte Carlo
estimate, bit for bit the plain path tracer's (the wrapper draws no random numbers).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mi_pipeline import backend
from mi_pipeline.camera import Camera
from mi_pipeline.render import mitsuba_scene

# Albedo and shading normal of the first hit, named as the film's channels.
_AOVS = "albedo:albedo,nn:sh_normal"

# Defaults of every path-traced picture, chosen from bench/denoise.py and bench/pathtime.py
# (README, "Rendering"): samples per pixel when denoised, and the longest path in bounces.
SPP = 8
MAX_DEPTH = 6

# OIDN filters the outermost pixels poorly (a clean ramp came back up to 0.9 off at a
# corner): it denoises a mirror-padded image, cropped after (0.01 off with 8 px).
_PAD_PX = 8

_INTEGRATORS: dict[tuple[int, bool], Any] = {}


@dataclass
class Traced:
    """One path-traced view.

    Attributes:
        raw: (H, W, 3) float32 linear HDR radiance, the unbiased spp-sample estimate.
        image: (H, W, 3) float32 linear HDR radiance for display: ``raw`` denoised, or
            ``raw`` itself when rendered with ``denoise=False``.
        albedo: (H, W, 3) float32 first-hit albedo averaged over the pixel's samples (the
            denoiser's guide), None without denoising.
        normal: (H, W, 3) float32 first-hit world shading normal averaged likewise, or None.
    """

    raw: np.ndarray
    image: np.ndarray
    albedo: np.ndarray | None = None
    normal: np.ndarray | None = None


def integrator(max_depth: int, aovs: bool) -> Any:
    """A cached Mitsuba ``path`` integrator of ``max_depth``, wrapped by ``aov`` when ``aovs``."""
    key = (int(max_depth), bool(aovs))
    if key not in _INTEGRATORS:
        path = {"type": "path", "max_depth": int(max_depth)}
        spec = {"type": "aov", "aovs": _AOVS, "integrator": path} if aovs else path
        _INTEGRATORS[key] = backend.mitsuba().load_dict(spec)
    return _INTEGRATORS[key]


def denoise_hdr(color: np.ndarray, albedo: np.ndarray | None = None, normal: np.ndarray | None = None,
            clean_aux: bool = False) -> np.ndarray:
    """(H, W, 3) float32 denoised linear HDR radiance (finite, >= 0).

    Args:
        color: (H, W, 3) linear HDR radiance (NaN / Inf / negative samples are zeroed first).
        albedo: (H, W, 3) first-hit albedo in [0, 1], or None.
        normal: (H, W, 3) first-hit normals in [-1, 1] (world or camera frame), or None;
            needs ``albedo``.
        clean_aux: the guides are noise-free (OIDN then does not prefilter them). Guides
            averaged over a few jittered samples are not: edges and texture detail are noisy.
    """
    import pyoidn

    def prep(a: np.ndarray | None, lo: float, hi: float) -> np.ndarray | None:
        if a is None:
            return None
        a = np.clip(np.nan_to_num(np.asarray(a, np.float32), nan=0.0, posinf=hi, neginf=lo), lo, hi)
        return np.ascontiguousarray(np.pad(a, ((_PAD_PX, _PAD_PX), (_PAD_PX, _PAD_PX), (0, 0)), mode="symmetric"))

    h, w = np.shape(color)[:2]
    c = prep(color, 0.0, float(np.finfo(np.float32).max))
    out = pyoidn.denoise(c, prep(albedo, 0.0, 1.0), prep(normal, -1.0, 1.0), hdr=True,
                         clean_aux=clean_aux and albedo is not None)
    out = np.asarray(out, np.float32)[_PAD_PX:_PAD_PX + h, _PAD_PX:_PAD_PX + w]
    # OIDN's network may undershoot slightly next to black pixels.
    return np.ascontiguousarray(np.maximum(np.nan_to_num(out, nan=0.0, posinf=0.0), 0.0))


def trace(mi_scene: Any, cam: Camera, spp: int = SPP, seed: int = 0, denoise: bool = True,
          max_depth: int = MAX_DEPTH) -> Traced:
    """Path-trace ``cam`` at ``spp`` samples per pixel (Mitsuba ``path``, ``max_depth``), denoised or not.

    With ``denoise`` False the colour alone is rendered, exactly as a plain ``path``
    integrator of ``max_depth`` would; with it, albedo and normals come from the same pass and
    guide OIDN. One sensor per image size is kept and re-posed, so Dr.Jit reuses its kernel.
    """
    mi = backend.mitsuba()
    sensor = mitsuba_scene.posed_sensor(cam, spp)
    img = np.asarray(mi.render(mi_scene, sensor=sensor, integrator=integrator(max_depth, denoise),
                               seed=int(seed), spp=int(spp)), dtype=np.float32)
    raw = np.ascontiguousarray(img[..., :3])
    if not denoise:
        return Traced(raw, raw)
    # Channels: the path tracer's RGB, then albedo RGB, then the normal XYZ.
    albedo, normal = np.ascontiguousarray(img[..., -6:-3]), np.ascontiguousarray(img[..., -3:])
    return Traced(raw, denoise_hdr(raw, albedo, normal), albedo, normal)
