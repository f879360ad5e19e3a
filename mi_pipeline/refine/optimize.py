"""Fit a baked SVBRDF atlas to the views' images with Mitsuba's differentiable path tracer.

The atlas is rendered from the generation views (principled BSDF, the same material model
as the ``render`` generator and ``relight``) with ``prb``, path replay backpropagation: its
memory does not grow with path length, and with fixed geometry only BSDF parameters need
gradients, so the projective (visibility) terms of ``prb_projective`` would cost without
helping.

What is optimised, per part of the scene (the predictor's spatial detail inside a part is
kept, its level is corrected; every unseen texel keeps its baked value):

- roughness ``r = clip(r0 + dr[part], 0.03, 1)``;
- metallic ``m = m0 + sigmoid(logit(m0) + k dm[part]) - sigmoid(logit(m0))`` (``m0`` clamped
  to [0.02, 0.98] inside the logit, ``k`` = ``metallic_step``): near 0 or 1 a part only moves
  when many pixels agree, so noise does not turn dielectrics slightly metallic;
- basecolor ``b = clip(b0 * exp(g[part]), 0, 1)`` per channel.

Loss: squared error of the compressed radiance ``x / (1 + x)`` on the views' covered
pixels, with a *decorrelated* gradient: the residual comes from one render and the
derivative from another with an independent seed. With one few-sample render for both,
the gradient also descends the render's own variance, which drags roughness and metallic
towards whatever renders with the least noise. A quadratic prior ``prior * mean(d^2)``
keeps the corrections small where the images say little.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mi_pipeline import backend
from mi_pipeline.camera import Camera
from mi_pipeline.render import mitsuba_scene
from mi_pipeline.render.groundtruth import MaterialAtlas
from mi_pipeline.scene.mesh import Scene

R_MIN = 0.03
_EPS_M = 0.02  # metallic is kept in [eps, 1 - eps] before its logit


@dataclass(frozen=True)
class FitView:
    """One view to fit: camera, (H, W, 3) float32 linear HDR target radiance, (H, W) bool covered pixels."""

    camera: Camera
    target: np.ndarray
    mask: np.ndarray


@dataclass
class FitResult:
    """The refined atlas and how the fit went.

    Attributes:
        atlas: refined maps (unseen texels are the input's values exactly).
        loss: mean data loss per iteration (over the views), length = iterations.
        seconds_per_iter: wall time per iteration (all views).
        corrections: per part id: {"roughness": dr, "metallic_logit": dm, "basecolor_gain": [3]}.
    """

    atlas: MaterialAtlas
    loss: list[float]
    seconds_per_iter: float
    corrections: dict[int, dict[str, Any]]


def _texture(a: np.ndarray) -> dict:
    """A float32 bitmap texture holding linear data, so that it can be optimised."""
    mi = backend.mitsuba()
    a = np.asarray(a, np.float32)
    a = a if a.ndim == 3 else a[..., None]
    return {"type": "bitmap", "bitmap": mi.Bitmap(np.ascontiguousarray(a)), "raw": True, "filter_type": "bilinear",
            "wrap_mode": "clamp"}


def _clamp(dr: Any, x: Any, lo: float, hi: float) -> Any:
    """``x`` limited to [lo, hi], with the gradient of ``x`` kept where it sits exactly on a bound.

    ``dr.clip`` passes no gradient at a bound, so a baked metallic of exactly 0 (most
    dielectrics) could never move, whatever the images said.
    """
    return dr.select(x < lo, lo, dr.select(x > hi, hi, x))


def _key(params: Any, suffix: str) -> str:
    return next(k for k in params.keys() if k.endswith(suffix))


def fit_atlas(scene: Scene, atlas: MaterialAtlas, seen: np.ndarray, part: np.ndarray, views: list[FitView],
              emitters: dict, iters: int = 40, spp: int = 4, lr: float = 0.05, prior: float = 0.05,
              max_depth: int = 5, metallic_step: float = 1.0, seed: int = 0,
              on_iter: Callable[[int, float], None] | None = None) -> FitResult:
    """Fit ``atlas`` to ``views`` lit by ``emitters`` (see the module docstring).

    Args:
        scene: the UV-mapped scene. atlas: the baked maps, (S, S[, 3]).
        seen: (S, S) bool texels some view saw (only they change).
        part: (S, S) int part id per texel (0 outside charts).
        views: the images to fit. emitters: Mitsuba emitter dicts of their lighting.
        iters: optimisation steps (each renders every view twice). spp: samples per render.
        lr: Adam step (in the parameters' units). prior: weight of the quadratic prior.
        max_depth: longest path of the differentiable renderer.
        metallic_step: Adam moves each parameter by about ``lr`` per step; the metallic logit
            moves ``metallic_step`` times that. seed: render seeds.
        on_iter: called with (iteration, loss) after every step.
    """
    mi = backend.mitsuba()
    import drjit as dr

    s = atlas.roughness.shape[0]
    n_parts = int(part.max()) + 1
    bsdf = {"type": "principled", "base_color": _texture(atlas.basecolor), "roughness": _texture(atlas.roughness),
            "metallic": _texture(atlas.metallic)}
    mis = mitsuba_scene.scene(scene, bsdf, emitters, {"type": "prb", "max_depth": int(max_depth)})
    params = mi.traverse(mis)
    kb, kr, km = (_key(params, f"{n}.data") for n in ("base_color", "roughness", "metallic"))
    # Per-texel constants: the baked values, the part index and the seen mask.
    seen_f = np.asarray(seen, bool).ravel()
    idx = mi.UInt32(part.astype(np.uint32).ravel())
    idx3 = mi.UInt32((np.repeat(part.ravel(), 3) * 3 + np.tile(np.arange(3), s * s)).astype(np.uint32))
    seen1, seen3 = mi.Bool(seen_f), mi.Bool(np.repeat(seen_f, 3))
    r0 = mi.Float(atlas.roughness.astype(np.float32).ravel())
    b0 = mi.Float(atlas.basecolor.astype(np.float32).ravel())
    m0 = mi.Float(atlas.metallic.astype(np.float32).ravel())
    m0_in = np.clip(atlas.metallic.astype(np.float32).ravel(), _EPS_M, 1.0 - _EPS_M)
    logit_m0, sig_m0 = mi.Float(np.log(m0_in / (1.0 - m0_in))), mi.Float(m0_in)

    opt = mi.ad.Adam(lr=lr)
    opt["dr"], opt["dm"], opt["g"] = dr.zeros(mi.Float, n_parts), dr.zeros(mi.Float, n_parts), dr.zeros(mi.Float, 3 * n_parts)

    def apply() -> None:
        r = dr.select(seen1, _clamp(dr, r0 + dr.gather(mi.Float, opt["dr"], idx), R_MIN, 1.0), r0)
        moved = 1.0 / (1.0 + dr.exp(-(logit_m0 + metallic_step * dr.gather(mi.Float, opt["dm"], idx)))) - sig_m0
        m = dr.select(seen1, _clamp(dr, m0 + moved, 0.0, 1.0), m0)
        b = dr.select(seen3, _clamp(dr, b0 * dr.exp(dr.gather(mi.Float, opt["g"], idx3)), 0.0, 1.0), b0)
        params[kr], params[km], params[kb] = mi.TensorXf(r, (s, s, 1)), mi.TensorXf(m, (s, s, 1)), mi.TensorXf(b, (s, s, 3))
        params.update()

    sensors = [mitsuba_scene.sensor(v.camera, spp) for v in views]
    targets = [mi.TensorXf(np.ascontiguousarray(v.target / (1.0 + v.target), dtype=np.float32)) for v in views]
    masks = [mi.TensorXf(np.repeat(v.mask[..., None], 3, -1).astype(np.float32)) for v in views]
    losses: list[float] = []
    t0 = time.perf_counter()
    for it in range(iters):
        total = 0.0
        for i, (sensor, target, mask) in enumerate(zip(sensors, targets, masks)):
            apply()
            base_seed = 2 * (seed * 100003 + it * len(views) + i)
            with dr.suspend_grad():
                a = mi.render(mis, params, sensor=sensor, spp=spp, seed=base_seed)
            b = mi.render(mis, params, sensor=sensor, spp=spp, seed=base_seed + 1)
            residual = dr.detach(a / (1.0 + a)) - target
            n_px = dr.sum(mask).array[0]
            # d/dθ of sum(residual^2) with the derivative taken through the independent render b.
            data = dr.sum(dr.detach(2.0 * residual * mask) * (b / (1.0 + b))) / n_px
            reg = prior * (dr.mean(dr.square(opt["dr"])) + dr.mean(dr.square(opt["dm"])) + dr.mean(dr.square(opt["g"])))
            dr.backward(data + reg / len(views))
            total += (dr.sum(dr.square(residual) * mask) / n_px).array[0]
        opt.step()
        losses.append(total / len(views))
        if on_iter is not None:
            on_iter(it, losses[-1])
    apply()
    seconds = (time.perf_counter() - t0) / max(iters, 1)
    out = MaterialAtlas(np.asarray(params[kb], np.float32).reshape(s, s, 3), np.asarray(params[kr], np.float32).reshape(s, s),
                        np.asarray(params[km], np.float32).reshape(s, s))
    d_r, d_m, g = (np.asarray(opt[k]) for k in ("dr", "dm", "g"))
    corrections = {p: {"roughness": float(d_r[p]), "metallic_logit": metallic_step * float(d_m[p]),
                       "basecolor_gain": np.exp(g[3 * p:3 * p + 3]).tolist()} for p in np.unique(part[seen]).tolist()}
    return FitResult(out, losses, seconds, corrections)
