"""Fit a baked SVBRDF atlas to the views' images with Mitsuba's differentiable path tracer.

The atlas is rendered from the generation views (two-sided principled BSDF, the same
material model as the ``render`` generator and ``relight``) with ``prb``, path replay
backpropagation: its memory does not grow with path length, and with fixed geometry only
BSDF and emitter parameters need gradients, so the projective (visibility) terms of
``prb_projective`` would cost without helping.

What is optimised, per part of the scene (the predictor's spatial detail inside a part is
kept, its level is corrected): a part some view saw is corrected on all its texels, the
ones no view saw too (the bake filled them from the part's seen texels, so they carry the
same error of level); the texels of parts no view saw keep their baked values:

- roughness ``r = clip(r0 + dr[part], 0.03, 1)``;
- metallic ``m = m0 + sigmoid(logit(m0) + k dm[part]) - sigmoid(logit(m0))`` (``m0`` clamped
  to [0.02, 0.98] inside the logit, ``k`` = ``metallic_step``): near 0 or 1 a part only moves
  when many pixels agree, so noise does not turn dielectrics slightly metallic;
- basecolor ``b = clip(b0 * exp(g[part]), 0, 1)`` per channel; with estimated lighting the
  gains are rescaled so that the seen texels' mean basecolor stays the prediction's (light
  and albedo trade one for the other);
- with ``estimate``: the lighting (:mod:`mi_pipeline.refine.lighting`) and, for views whose
  targets are decoded sRGB rather than HDR, a per-view log exposure (the first such view's
  fixed at 0 when the lighting is estimated, which carries the overall scale).

A metallic logit has to climb by ~8 to turn a dielectric prediction into metal, which a
few dozen noisy gradient steps do not do. So after a quarter of the iterations a per-part
search (:mod:`mi_pipeline.refine.search`) renders a grid of roughness levels, dielectric
and metal, each with all parts set to it at once (a dielectric level on the largest parts
alone first, :data:`SEARCH_ALONE`), and moves each part to the candidate
its own pixels fit best with its basecolor gain fitted (to the whole radiance for a metal,
to what is left without the specular lobes for a dielectric), when that beats its current
state so fitted by a margin (for a roughness level, by more than the renders' noise too,
:data:`SEARCH_Z`); gradient steps then go on from there.

Loss: squared error of the compressed radiance ``x / (1 + x)`` on the views' covered
pixels, with a *decorrelated* gradient: the residual comes from one render and the
derivative from another with an independent seed. With one few-sample render for both,
the gradient also descends the render's own variance, which drags roughness and metallic
towards whatever renders with the least noise. A quadratic prior ``prior * sum_p w_p d_p^2``
keeps the corrections small where the images say little; each part's weight ``w_p`` is its
share of the views' covered pixels, as its data term is, so that a small part (a vase, a
handle) is held back no more than a wall; after the search it holds each part near the
searched state.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mi_pipeline import backend
from mi_pipeline.camera import Camera
from mi_pipeline.refine.lighting import LightingFit
from mi_pipeline.refine.search import clearly_lower, part_scores
from mi_pipeline.render import mitsuba_scene
from mi_pipeline.render.gbuffers import render_gbuffers
from mi_pipeline.render.groundtruth import MaterialAtlas
from mi_pipeline.scene.mesh import Scene
from mi_pipeline.scene.parts import part_mean, part_sums

R_MIN = 0.03
_EPS_M = 0.02  # metallic is kept in [eps, 1 - eps] before its logit
ROUGHNESS_LEVELS = (0.1, 0.25, 0.45, 0.7, 0.95)
"""Mean roughness of a part tried by the per-part search as a dielectric."""
METAL_ROUGHNESS_LEVELS = (0.15, 0.35)
"""... and as a metal (rough metals look like dark dielectrics; the search does not tell them apart)."""
SEARCH_ALONE = 2
"""The search tries each roughness level on this many of the largest parts (by pixel share) alone, then on the rest."""
ROUGHNESS_MARGIN = 0.97
"""A part moves to another roughness level only where that cuts its loss below this fraction of its current loss:
a wall's or a fabric's loss hardly depends on roughness, and the scores' noise would pick a level at random."""
SEARCH_Z = 3.0
"""A part moves to another roughness level only where its loss falls by more than this many standard errors of
the two renders' Monte Carlo noise as well (:func:`~mi_pipeline.refine.search.product_variance`): a glossy part's
highlight covers few pixels, and started from the GT atlas, the margin alone moved parts of a held-out room
off their true levels (README, "Refinement")."""
METAL_MARGIN = 0.7
"""A part turns metal only where that cuts its loss (basecolor gain fitted) below this fraction of the best
dielectric's (gain fitted too): a rough metal and a dark dielectric look alike, and a wrong metal costs the
metallic map far more than a missed one."""


@dataclass(frozen=True)
class FitView:
    """One view to fit: camera, (H, W, 3) float32 linear target radiance, (H, W) bool covered pixels.

    ``hdr``: the target is the renderer's radiance; otherwise decoded sRGB of unknown exposure.
    """

    camera: Camera
    target: np.ndarray
    mask: np.ndarray
    hdr: bool = True


@dataclass
class FitResult:
    """The refined atlas and how the fit went.

    Attributes:
        atlas: refined maps (texels outside ``changed`` are the input's values exactly).
        changed: (S, S) bool texels the fit may have moved: those of the parts some view saw.
        loss: mean data loss per iteration (over the views), length = iterations; the coarse
            iterations' is that of the half-size views (averaged targets: a lower noise floor).
        seconds_per_iter: wall time per iteration (all views), the search included.
        corrections: per part id: {"roughness": dr, "metallic_logit": dm, "basecolor_gain": [3]}, and
            "searched": the (roughness, metallic) candidate the search moved it to, where it did.
        exposure: per view, the linear exposure applied to renders (1 for HDR views).
        envmap: (h, w, 3) float32 fitted environment map (linear radiance), None with known lighting.
        emitters: fitted RGB power of each estimated emitter (empty with known lighting).
    """

    atlas: MaterialAtlas
    changed: np.ndarray
    loss: list[float]
    seconds_per_iter: float
    corrections: dict[int, dict[str, Any]]
    exposure: list[float]
    envmap: np.ndarray | None = None
    emitters: dict[str, list[float]] = field(default_factory=dict)


def _texture(a: np.ndarray) -> dict:
    """A float32 bitmap texture holding linear data, so that it can be optimised."""
    mi = backend.mitsuba()
    a = np.asarray(a, np.float32)
    a = a if a.ndim == 3 else a[..., None]
    return {"type": "bitmap", "bitmap": mi.Bitmap(np.ascontiguousarray(a)), "raw": True, "filter_type": "bilinear",
            "wrap_mode": "clamp"}


def fit_bsdf(atlas: MaterialAtlas) -> dict:
    """The two-sided principled BSDF dict of ``atlas`` (linear float32 bitmaps, ``<name>.data`` optimisable)."""
    return {"type": "twosided", "bsdf": {"type": "principled", "base_color": _texture(atlas.basecolor),
                                         "roughness": _texture(atlas.roughness), "metallic": _texture(atlas.metallic)}}


def _clamp(dr: Any, x: Any, lo: float, hi: float) -> Any:
    """``x`` limited to [lo, hi], with the gradient of ``x`` kept where it sits exactly on a bound.

    ``dr.clip`` passes no gradient at a bound, so a baked metallic of exactly 0 (most
    dielectrics) could never move, whatever the images said.
    """
    return dr.select(x < lo, lo, dr.select(x > hi, hi, x))


def _key(params: Any, suffix: str) -> str:
    return next(k for k in params.keys() if k.endswith(suffix))


def image_loss(x: Any, target: Any, mask: Any) -> Any:
    """Mean squared error of compressed radiance over the mask: Dr.Jit (H, W, 3) render ``x``,
    compressed target ``t / (1 + t)`` and 0/1 mask; a Dr.Jit Float (differentiable in ``x``)."""
    import drjit as dr

    return dr.sum(dr.square(x / (1.0 + x) - target) * mask) / dr.sum(mask)


def half_size(view: FitView) -> FitView:
    """``view`` at half its size, for the coarse iterations: 2 x 2 pixel means of the target,
    covered where all four pixels are. A view of odd width or height is returned as it is
    (cropping it would change its field of view)."""
    h, w = view.mask.shape
    if h % 2 or w % 2:
        return view
    target = view.target.reshape(h // 2, 2, w // 2, 2, 3).mean(axis=(1, 3))
    mask = view.mask.reshape(h // 2, 2, w // 2, 2).all(axis=(1, 3))
    return FitView(view.camera.with_size(w // 2, h // 2), target.astype(np.float32), mask, view.hdr)


def corrected_texels(seen: np.ndarray, part: np.ndarray) -> np.ndarray:
    """(S, S) bool texels the fit corrects: every texel of a part with a texel in (S, S) bool ``seen``.

    ``part``: (S, S) int part id per texel (0 outside charts, never corrected).
    """
    return np.isin(part, np.unique(part[seen])) & (part > 0)


def search_groups(share: np.ndarray, alone: int = SEARCH_ALONE) -> list[np.ndarray]:
    """(n_parts,) bool masks of the parts the search sets to a level together, from each part's (n_parts,)
    pixel ``share`` (part 0 is no part): each of the ``alone`` largest seen parts by itself, then all other
    parts at once. An unseen part is never alone, and a group without a seen part is left out (its renders
    would score nothing)."""
    ids = np.arange(len(share))
    seen = ids[(ids > 0) & (share > 0)]
    largest = seen[np.argsort(-share[seen], kind="stable")][:alone]
    rest = (ids > 0) & ~np.isin(ids, largest)
    return [ids == k for k in largest] + ([rest] if (rest & (share > 0)).any() else [])


def fit_atlas(scene: Scene, atlas: MaterialAtlas, seen: np.ndarray, part: np.ndarray, views: list[FitView],
              emitters: dict, iters: int = 40, spp: int = 4, lr: float = 0.05, prior: float = 0.05,
              max_depth: int = 5, metallic_step: float = 1.0, seed: int = 0, estimate: bool = False,
              light_lr: float = 0.1, search: bool = True, coarse: float = 0.0,
              on_iter: Callable[[int, float], None] | None = None, search_z: float = SEARCH_Z) -> FitResult:
    """Fit ``atlas`` to ``views`` lit by ``emitters`` (see the module docstring).

    Args:
        scene: the UV-mapped scene. atlas: the baked maps, (S, S[, 3]).
        seen: (S, S) bool texels some view saw (the part means and the basecolor rescale read
            them; every texel of their parts changes).
        part: (S, S) int part id per texel (0 outside charts).
        views: the images to fit.
        emitters: Mitsuba emitter dicts of their lighting; with ``estimate``, those of
            :func:`~mi_pipeline.refine.lighting.estimate_emitters`, whose powers are fitted.
        iters: optimisation steps (each renders every view twice). spp: samples per render.
        lr: Adam step of the material corrections (in their units). prior: weight of the quadratic prior.
        max_depth: longest path of the differentiable renderer.
        metallic_step: Adam moves each parameter by about ``lr`` per step; the metallic logit
            moves ``metallic_step`` times that. seed: render seeds.
        estimate: fit the lighting too (log powers and log exposures move by about ``light_lr`` per step).
        search: run the per-part search after a quarter of the iterations.
        coarse: fraction of the iterations, the first ones, that render the views at half their
            size (:func:`half_size`, a quarter of the cost); the search and the rest render them whole.
        on_iter: called with (iteration, loss) after every step.
        search_z: the search's noise test in standard errors (:data:`SEARCH_Z`; 0: the margin alone).
    """
    mi = backend.mitsuba()
    import drjit as dr

    s = atlas.roughness.shape[0]
    n_parts = int(part.max()) + 1
    seen = np.asarray(seen, bool)
    changed = corrected_texels(seen, part)
    mis = mitsuba_scene.scene(scene, fit_bsdf(atlas), emitters, {"type": "prb", "max_depth": int(max_depth)})
    params = mi.traverse(mis)
    kb, kr, km = (_key(params, f"{n}.data") for n in ("base_color", "roughness", "metallic"))
    ks = _key(params, ".specular")
    specular = float(params[ks][0])
    lights = LightingFit.bind(params) if estimate else None
    # Per-texel constants: the baked values, the part index and the texels to correct.
    changed_f = changed.ravel()
    idx = mi.UInt32(part.astype(np.uint32).ravel())
    idx3 = mi.UInt32((np.repeat(part.ravel(), 3) * 3 + np.tile(np.arange(3), s * s)).astype(np.uint32))
    changed1, changed3 = mi.Bool(changed_f), mi.Bool(np.repeat(changed_f, 3))
    r0 = mi.Float(atlas.roughness.astype(np.float32).ravel())
    b0 = mi.Float(atlas.basecolor.astype(np.float32).ravel())
    # Seen basecolor summed per part and channel: the gains' mean-preserving rescale needs no texel pass.
    b_sum = part_sums(atlas.basecolor[seen], part[seen], n_parts)
    b_sum_f = mi.Float(b_sum.astype(np.float32).ravel())
    chan = mi.UInt32(np.tile(np.arange(3), n_parts).astype(np.uint32))
    m_base = atlas.metallic.astype(np.float32).copy()
    metal: dict[str, Any] = {}

    def set_metallic_base(m: np.ndarray) -> None:
        m_in = np.clip(m.ravel(), _EPS_M, 1.0 - _EPS_M)
        metal.update(m0=mi.Float(m.ravel()), logit=mi.Float(np.log(m_in / (1.0 - m_in))), sig=mi.Float(m_in))

    set_metallic_base(m_base)
    opt = mi.ad.Adam(lr=lr)
    opt["dr"], opt["dm"], opt["g"] = dr.zeros(mi.Float, n_parts), dr.zeros(mi.Float, n_parts), dr.zeros(mi.Float, 3 * n_parts)
    free_exposure = [i for i, v in enumerate(views) if not v.hdr]
    if estimate and free_exposure:
        free_exposure = free_exposure[1:]
    if free_exposure:
        opt["exposure"] = dr.zeros(mi.Float, len(free_exposure))

    def gains() -> Any:
        """Per part and channel ``exp(g)``, rescaled with estimated lighting so the seen basecolor mean is kept."""
        gain = dr.exp(opt["g"])
        if lights is None:
            return gain
        kept = [dr.sum(dr.select(chan == c, b_sum_f, 0.0)) / dr.sum(dr.select(chan == c, gain * b_sum_f, 0.0))
                for c in range(3)]
        return gain * dr.select(chan == 0, kept[0], dr.select(chan == 1, kept[1], kept[2]))

    def apply(r_level: float | None = None, m_level: float | None = None, diffuse: bool = False,
              only: np.ndarray | None = None) -> None:
        """Write the maps (and lights) into the scene; ``r_level`` / ``m_level`` set every seen part's mean roughness /
        metallic, or only those of the parts ``only`` (n_parts,) bool marks (the others keep their state);
        ``diffuse`` turns every dielectric's specular lobe off (the light its basecolor scales)."""
        r_shift = dr.gather(mi.Float, opt["dr"], idx)
        moved = 1.0 / (1.0 + dr.exp(-(metal["logit"] + metallic_step * dr.gather(mi.Float, opt["dm"], idx)))) - metal["sig"]
        m = metal["m0"] + moved

        def candidate(level: Any, current: Any) -> Any:
            return level if only is None else dr.select(mi.Bool(only[part.ravel()]), level, current)

        # Only the search passes levels: the gradient steps' calls build no per-texel masks.
        if r_level is not None:
            level = mi.Float((r_level - part_mean(atlas.roughness, part, seen, n_parts))[part.ravel()].astype(np.float32))
            r_shift = candidate(level, r_shift)
        if m_level is not None:
            m = candidate(mi.Float(np.full(s * s, m_level, np.float32)), m)
        r = dr.select(changed1, _clamp(dr, r0 + r_shift, R_MIN, 1.0), r0)
        m = dr.select(changed1, _clamp(dr, m, 0.0, 1.0), metal["m0"])
        b = dr.select(changed3, _clamp(dr, b0 * dr.gather(mi.Float, gains(), idx3), 0.0, 1.0), b0)
        params[kr], params[km], params[kb] = mi.TensorXf(r, (s, s, 1)), mi.TensorXf(m, (s, s, 1)), mi.TensorXf(b, (s, s, 3))
        params[ks] = 0.0 if diffuse else specular
        if lights is not None:
            lights.apply(opt, params)
        params.update()

    def exposure(i: int) -> Any:
        return dr.exp(dr.gather(mi.Float, opt["exposure"], free_exposure.index(i))) if i in free_exposure else mi.Float(1.0)

    # Each pixel's part, and each part's share of the covered pixels (what its prior is weighed by).
    geometry = mitsuba_scene.scene(scene)
    pix = [render_gbuffers(geometry, scene, v.camera).part for v in views]
    share = sum(np.bincount(p[v.mask], minlength=n_parts)[:n_parts] for p, v in zip(pix, views)).astype(np.float32)
    share_f = mi.Float(share / max(float(share.sum()), 1.0))
    share3_f = mi.Float(np.repeat(share / max(float(share.sum()), 1.0), 3))
    anchor = {k: dr.zeros(mi.Float, n) for k, n in (("dr", n_parts), ("dm", n_parts), ("g", 3 * n_parts))}

    def level(views_: list[FitView]) -> tuple[list[Any], list[Any], list[Any]]:
        """Sensors, compressed targets and (H, W, 3) masks of ``views_``, as the loss reads them."""
        return ([mitsuba_scene.sensor(v.camera, spp) for v in views_],
                [mi.TensorXf(np.ascontiguousarray(v.target / (1.0 + v.target), dtype=np.float32)) for v in views_],
                [mi.TensorXf(np.repeat(v.mask[..., None], 3, -1).astype(np.float32)) for v in views_])

    fine = level(views)
    sensors = fine[0]
    n_coarse = int(round(coarse * iters))
    coarse_level = level([half_size(v) for v in views]) if n_coarse else fine

    def render_views(spp_: int, seed_: int) -> list[np.ndarray]:
        """Every view rendered (no gradient) at ``spp_`` samples, exposure applied: (H, W, 3) float32 each."""
        with dr.suspend_grad():
            return [np.asarray(mi.render(mis, params, sensor=sens, spp=spp_, seed=seed_ + i) * exposure(i), np.float32)
                    for i, sens in enumerate(sensors)]

    if lights is not None:
        # The views are linear in the lights' powers: render each light alone at unit power and start
        # from the non-negative least-squares powers (a point lamp and a whole sky differ by orders).
        from scipy.optimize import nnls

        columns = []
        for k in range(lights.count):
            for name, v in lights.initial(np.eye(lights.count)[k]).items():
                opt[name] = v
            apply()
            columns.append(np.concatenate([x[v.mask].ravel() for x, v in zip(render_views(spp, 7919 * (seed + 1)), views)]))
        rhs = np.concatenate([v.target[v.mask].ravel() for v in views])
        levels = nnls(np.stack(columns, -1).astype(np.float64), rhs.astype(np.float64))[0]
        unknowns = lights.initial(np.maximum(levels, 1e-3 * max(float(levels.max()), 1e-6)))
        for k, v in unknowns.items():
            opt[k] = v
        opt.set_learning_rate({k: light_lr for k in [*unknowns, *(["exposure"] if free_exposure else [])]})
    elif free_exposure:
        opt.set_learning_rate({"exposure": light_lr})

    searched: dict[int, tuple[float, float]] = {}

    def part_search() -> None:
        """Move each seen part to the (roughness, metallic) candidate its pixels fit best, when it beats its current state."""
        tgt = [v.target for v in views]
        msk = [v.mask for v in views]
        seed_s = 104729 * (seed + 1)

        def pair(spp_: int) -> list[tuple[np.ndarray, np.ndarray]]:
            return list(zip(render_views(spp_, seed_s), render_views(spp_, seed_s + 50000)))

        def score(r_level: float | None = None, m_level: float | None = None,
                  only: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            """Each part's loss with its basecolor gain fitted under the candidate, that gain and the loss's variance."""
            apply(r_level, m_level, only=only)
            if m_level == 1.0:
                # A metal's highlights are its evidence and its noisiest pixels: twice the samples.
                return part_scores(tgt, msk, pix, pair(2 * spp), n_parts)[1:]
            renders = pair(spp)
            apply(r_level, m_level, diffuse=True, only=only)
            specular_light = [(a - da, b - db) for (a, b), (da, db) in zip(renders, pair(spp))]
            # The metal search is judged against the dielectric with its whole radiance scaled, as a metal's is.
            dielectric_fitted[:] = np.minimum(dielectric_fitted, part_scores(tgt, msk, pix, renders, n_parts)[1])
            return part_scores(tgt, msk, pix, renders, n_parts, fixed=specular_light)[1:]

        dielectric_fitted = np.full(n_parts, np.inf)
        # A level is judged with each part's basecolor gain fitted to it: a predicted basecolor that is too dark
        # or too bright would otherwise pick the roughness whose shading makes up for it.
        best, _, best_var = score()
        choice: dict[int, tuple[float, float, np.ndarray]] = {}
        # Under an estimated environment map alone (no point or area light) a highlight's width says nothing
        # about roughness: a map of a few texels blurs every light, so the dielectric levels are not tried.
        # The largest parts are tried alone, the others together: a glossy floor set to a level with the walls
        # it reflects would be judged by a room of that gloss.
        groups = search_groups(share)
        for r_level in ROUGHNESS_LEVELS if lights is None or lights.keys else ():
            fitted, gain, var = np.zeros(n_parts), np.ones((n_parts, 3)), np.zeros(n_parts)
            for group in groups:
                fitted_g, gain_g, var_g = score(r_level, 0.0, group)
                fitted[group], gain[group], var[group] = fitted_g[group], gain_g[group], var_g[group]
            for p in np.nonzero(clearly_lower(fitted, var, best, best_var, ROUGHNESS_MARGIN, search_z))[0]:
                best[p], best_var[p] = fitted[p] / ROUGHNESS_MARGIN, var[p]
                choice[int(p)] = (r_level, 0.0, gain[p])
        # Metal against dielectric, both with their gain fitted (a fair match). Its wide margin is its only test:
        # tried on it too, the noise test kept the demo bedroom's copper lamp shade dielectric.
        metal_best = METAL_MARGIN * dielectric_fitted
        for r_level in METAL_ROUGHNESS_LEVELS:
            fitted, gain, _ = score(r_level, 1.0)
            for p in np.nonzero(fitted < metal_best)[0]:
                metal_best[p] = fitted[p]
                choice[int(p)] = (r_level, 1.0, gain[p])
        r_mean = part_mean(atlas.roughness, part, seen, n_parts)
        d_r, d_m, g = np.asarray(opt["dr"]).copy(), np.asarray(opt["dm"]).copy(), np.asarray(opt["g"]).copy()
        for p, (r_level, m_level, gain) in choice.items():
            if p == 0:
                continue
            d_r[p], d_m[p] = r_level - r_mean[p], 0.0
            g[3 * p:3 * p + 3] += np.log(gain)
            m_base[part == p] = m_level
            searched[p] = (r_level, m_level)
        set_metallic_base(m_base)
        opt["dr"], opt["dm"], opt["g"] = mi.Float(d_r), mi.Float(d_m), mi.Float(g.astype(np.float32))
        # The prior now holds each part near what the search chose.
        anchor.update(dr=mi.Float(d_r), dm=mi.Float(d_m), g=mi.Float(g.astype(np.float32)))

    # Estimated lights are wrong at first, and roughness or metal would absorb their error: the materials'
    # roughness and metallic wait for half the iterations (the gains and lights move), then the search runs.
    search_at = iters // 2 if lights is not None else iters // 4
    if lights is not None:
        opt.set_learning_rate({"dr": 0.0, "dm": 0.0})
    losses: list[float] = []
    t0 = time.perf_counter()
    for it in range(iters):
        if it == search_at and lights is not None:
            opt.set_learning_rate({"dr": lr, "dm": lr})
        if search and it == search_at:
            part_search()
        total = 0.0
        for i, (sensor, target, mask) in enumerate(zip(*(coarse_level if it < n_coarse else fine))):
            apply()
            base_seed = 2 * (seed * 100003 + it * len(views) + i)
            k = exposure(i)
            with dr.suspend_grad():
                a = mi.render(mis, params, sensor=sensor, spp=spp, seed=base_seed) * dr.detach(k)
            b = mi.render(mis, params, sensor=sensor, spp=spp, seed=base_seed + 1) * k
            residual = a / (1.0 + a) - target
            n_px = dr.sum(mask).array[0]
            # d/dθ of sum(residual^2) with the derivative taken through the independent render b.
            data = dr.sum(dr.detach(2.0 * residual * mask) * (b / (1.0 + b))) / n_px
            reg = prior * (dr.sum(share_f * dr.square(opt["dr"] - anchor["dr"])) + dr.sum(share_f * dr.square(opt["dm"] - anchor["dm"]))
                           + dr.sum(share3_f * dr.square(opt["g"] - anchor["g"])) / 3.0)
            dr.backward(data + reg / len(views))
            total += image_loss(a, target, mask).array[0]
        opt.step()
        losses.append(total / len(views))
        if on_iter is not None:
            on_iter(it, losses[-1])
    apply()
    seconds = (time.perf_counter() - t0) / max(iters, 1)
    out = MaterialAtlas(np.asarray(params[kb], np.float32).reshape(s, s, 3), np.asarray(params[kr], np.float32).reshape(s, s),
                        np.asarray(params[km], np.float32).reshape(s, s))
    d_r, d_m, g = np.asarray(opt["dr"]), np.asarray(opt["dm"]), np.log(np.asarray(gains()))
    corrections = {p: {"roughness": float(d_r[p]), "metallic_logit": metallic_step * float(d_m[p]),
                       "basecolor_gain": np.exp(g[3 * p:3 * p + 3]).tolist()} for p in np.unique(part[seen]).tolist()}
    for p, (r_level, m_level) in searched.items():
        corrections.setdefault(p, {})["searched"] = [r_level, m_level]
    with dr.suspend_grad():
        exposures = [float(exposure(i).array[0]) for i in range(len(views))]
    envmap, powers = lights.result(opt) if lights is not None else (None, {})
    return FitResult(out, changed, losses, seconds, corrections, exposures, envmap, powers)
