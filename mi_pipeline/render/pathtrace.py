"""Denoised path tracing: the one renderer of every path-traced picture.

Mitsuba's ``path`` integrator renders the colour; with denoising, a second pass of the
``aov`` integrator alone, through the same sensor with the same seed, gives the first hit's
albedo and shading normal from the same camera samples. Intel Open Image Denoise
(``pyoidn``) then filters the HDR colour, guided by those two buffers. Two passes, because
wrapping ``path`` in ``aov`` gave bit-identical guides but more than doubled the colour
pass's time, while the guide pass alone costs a tenth of it (bench/pathtime.py). The raw
colour is kept beside the denoised one: it is the unbiased Monte Carlo estimate, bit for
bit what rendering without denoising gives.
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
# (README, "Rendering"). Samples per pixel when denoised: SPP for the views that predictors
# and the benchmark read (it beats raw 64 spp in each room measured), FRAME_SPP for many-frame
# outputs, the relit turntables and the dataset (it matches raw 64 spp on average at 1/8 of its
# time). MAX_DEPTH: the longest path in bounces (fewer cost more quality than they save time).
# RR_DEPTH: the bounce from which Russian roulette may end a path, with the survival
# probability of its throughput (unbiased; Mitsuba's default is 5): dim paths stop early and
# the denoiser absorbs the extra variance.
SPP = 8
FRAME_SPP = 4
MAX_DEPTH = 6
RR_DEPTH = 2

# OIDN filters the outermost pixels poorly (a clean ramp came back up to 0.9 off at a
# corner): it denoises a mirror-padded image, cropped after (0.01 off with 8 px).
_PAD_PX = 8

_INTEGRATORS: dict[tuple[str, int, int], Any] = {}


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


def integrator(kind: str = "path", max_depth: int = MAX_DEPTH, rr_depth: int = RR_DEPTH) -> Any:
    """A cached Mitsuba integrator: ``path`` of ``max_depth`` with Russian roulette from bounce
    ``rr_depth``, ``guides`` (the albedo and normal AOVs alone) or ``wrapped`` (``aov`` around
    ``path``: colour and guides in one pass)."""
    # The guides do not depend on the path: one of them serves every max_depth and rr_depth.
    key = (kind, 0, 0) if kind == "guides" else (kind, int(max_depth), int(rr_depth))
    if key not in _INTEGRATORS:
        path = {"type": "path", "max_depth": int(max_depth), "rr_depth": int(rr_depth)}
        specs = {"path": path, "guides": {"type": "aov", "aovs": _AOVS},
                 "wrapped": {"type": "aov", "aovs": _AOVS, "integrator": path}}
        _INTEGRATORS[key] = backend.mitsuba().load_dict(specs[kind])
    return _INTEGRATORS[key]


def denoise_hdr(color: np.ndarray, albedo: np.ndarray | None = None, normal: np.ndarray | None = None,
                clean_aux: bool = False, quality: str = "high") -> np.ndarray:
    """(H, W, 3) float32 denoised linear HDR radiance (finite, >= 0).

    Args:
        color: (H, W, 3) linear HDR radiance (NaN and negative samples are zeroed first, +Inf
            clipped to the largest float32).
        albedo: (H, W, 3) first-hit albedo in [0, 1], or None.
        normal: (H, W, 3) first-hit normals in [-1, 1] (world or camera frame), or None;
            needs ``albedo``.
        clean_aux: the guides are noise-free (OIDN then does not prefilter them). Guides
            averaged over a few jittered samples are not: edges and texture detail are noisy.
        quality: OIDN's filter quality, "high", "balanced" or "fast" (bench/denoise.py --oidn
            measures them).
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
                         clean_aux=clean_aux and albedo is not None, quality=quality)
    out = np.asarray(out, np.float32)[_PAD_PX:_PAD_PX + h, _PAD_PX:_PAD_PX + w]
    # OIDN's network may undershoot slightly next to black pixels.
    return np.ascontiguousarray(np.maximum(np.nan_to_num(out, nan=0.0, posinf=0.0), 0.0))


def trace(mi_scene: Any, cam: Camera, spp: int = SPP, seed: int = 0, denoise: bool = True,
          max_depth: int = MAX_DEPTH, rr_depth: int = RR_DEPTH, sampler: str = mitsuba_scene.SAMPLER,
          quality: str = "high") -> Traced:
    """Path-trace ``cam`` at ``spp`` samples per pixel drawn by ``sampler`` (Mitsuba ``path``,
    ``max_depth``, Russian roulette from ``rr_depth``), denoised at OIDN's ``quality`` or not.

    One sensor per image size is kept and re-posed, so Dr.Jit reuses its kernels.
    """
    mi = backend.mitsuba()
    sensor = mitsuba_scene.posed_sensor(cam, spp, sampler)

    def render(kind: str) -> np.ndarray:
        return np.asarray(mi.render(mi_scene, sensor=sensor, integrator=integrator(kind, max_depth, rr_depth),
                                    seed=int(seed), spp=int(spp)), dtype=np.float32)

    raw = np.ascontiguousarray(render("path")[..., :3])
    if not denoise:
        return Traced(raw, raw)
    # The same seed draws the same pixel positions, so the guides cover the colour's samples.
    guides = render("guides")
    albedo, normal = np.ascontiguousarray(guides[..., -6:-3]), np.ascontiguousarray(guides[..., -3:])
    return Traced(raw, denoise_hdr(raw, albedo, normal, quality=quality), albedo, normal)
