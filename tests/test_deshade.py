"""Tests of mi_pipeline.svbrdf.deshade: a part's slow shading taken out of its basecolor, its texture and colour kept."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter

from mi_pipeline.io.images import LUMINANCE
from mi_pipeline.svbrdf.deshade import SHADING_SIGMA, flatten_part_shading
from mi_pipeline.svbrdf.modelio import build_model, save_model
from mi_pipeline.svbrdf.partmetal import metal_basecolor
from mi_pipeline.svbrdf.predictors import UNetPredictor, ViewInput
from tests.test_svbrdf import random_view

SIGMA = 1 / 64


def _halves(h: int = 128, w: int = 160) -> np.ndarray:
    """Part 3 on the left, part 7 on the right, the top rows uncovered."""
    parts = np.full((h, w), 3, np.int64)
    parts[:, w // 2:] = 7
    parts[:4] = 0
    return parts


def test_uniform_parts_unchanged_and_uncovered_pixels_kept():
    parts = _halves()
    basecolor = np.where((parts == 3)[..., None], [0.6, 0.3, 0.2], [0.05, 0.1, 0.4]).astype(np.float32)
    basecolor[parts == 0] = 7.0  # not a part: returned as it is, not clipped
    out = flatten_part_shading(basecolor, parts, SIGMA)
    # One colour per part: nothing to take out, whatever the neighbouring part's brightness (no halo).
    np.testing.assert_allclose(out, basecolor, rtol=1e-5)
    np.testing.assert_array_equal(flatten_part_shading(basecolor, parts, 0.0), basecolor)


def test_slow_ramp_removed_colour_and_mean_kept():
    parts = _halves()
    h, w = parts.shape
    albedo = np.array([0.5, 0.25, 0.1], np.float32)
    # Shading that doubles across the image: far slower than sigma.
    shading = np.exp(np.linspace(-0.35, 0.35, w, dtype=np.float32))[None, :, None] * np.ones((h, 1, 1), np.float32)
    out = flatten_part_shading(albedo * shading, parts, SIGMA)
    for pid in (3, 7):
        on = parts == pid
        lum = out[on] @ LUMINANCE
        # The part's brightness is one value (its mean luminance), to within 2 % (from 0.35 in log luminance).
        assert np.ptp(np.log(lum)) < 0.02
        np.testing.assert_allclose(lum.mean(), ((albedo * shading)[on] @ LUMINANCE).mean(), rtol=1e-5)
        # The chromaticity is the albedo's.
        np.testing.assert_allclose(out[on] / lum[:, None], np.broadcast_to(albedo / (albedo @ LUMINANCE), out[on].shape),
                                   rtol=1e-4)


def test_brightened_shadow_takes_the_parts_colour():
    """A shadow's off hue is not brightened with it: a pixel lifted keeps its departure from the part's colour."""
    parts = _halves()
    h, w = parts.shape
    basecolor = np.full((h, w, 3), 0.5, np.float32)
    # The right two thirds of part 3 in shadow (a tenth of the light) with a purple cast.
    shadow = (parts == 3) & (np.arange(w) >= w // 6)[None, :]
    basecolor[shadow] = [0.06, 0.03, 0.07]
    out = flatten_part_shading(basecolor, parts, SIGMA)
    on = parts == 3
    hue = basecolor[on].sum(0) / (basecolor[on] @ LUMINANCE).sum()
    inner = shadow & (np.arange(w) >= w // 6 + 12)[None, :]
    lifted, before = out[inner], basecolor[inner]
    assert (lifted @ LUMINANCE).min() > 3 * (before @ LUMINANCE).max()  # the shadow brightened
    # Its departure from a pixel of the part's colour at its own luminance is what it was, not several times as large.
    np.testing.assert_allclose(lifted - (lifted @ LUMINANCE)[:, None] * hue,
                               before - (before @ LUMINANCE)[:, None] * hue, atol=2e-4)


def test_fine_texture_kept():
    parts = _halves()
    h, w = parts.shape
    yy, xx = np.mgrid[:h, :w]
    # A 2-pixel checker (far finer than sigma = 2 pixels of a 128-pixel view) of 0.2 / 0.6.
    texture = np.where((yy // 2 + xx // 2) % 2 == 0, 0.2, 0.6).astype(np.float32)
    out = flatten_part_shading(np.repeat(texture[..., None], 3, axis=2), parts, SIGMA)[..., 0]
    inner = (parts == 3) & (xx > 8) & (xx < w // 2 - 8) & (yy > 12) & (yy < h - 8)
    ratio = out[inner & (texture > 0.4)].mean() / out[inner & (texture < 0.4)].mean()
    assert 2.7 < ratio < 3.3  # the checker's contrast of 3 kept


def test_agrees_with_a_full_resolution_normalised_convolution():
    """The coarse grid and its bilinear read against a per-part blur at full resolution (scipy, one part at a time)."""
    rng = np.random.default_rng(4)
    h, w = 256, 192
    parts = np.ones((h, w), np.int64)
    parts[:, 120:] = 2
    parts[60:140, 30:90] = 5
    parts[:3] = 0
    smooth = gaussian_filter(rng.normal(size=(h, w)), 24)
    basecolor = (0.3 * np.exp(smooth / smooth.std() * 0.3))[..., None] * np.array([1.0, 0.8, 0.6])
    basecolor = basecolor.astype(np.float32)
    out = flatten_part_shading(basecolor, parts, SIGMA)
    log_lum = np.log(basecolor @ LUMINANCE)
    reference = basecolor.copy()
    for pid in (1, 2, 5):
        on = (parts == pid).astype(np.float64)
        weight = gaussian_filter(on, SIGMA * h, mode="constant")
        slow = gaussian_filter(log_lum * on, SIGMA * h, mode="constant") / np.maximum(weight, 1e-12)
        gain = np.exp(-slow)[on > 0]
        lum = np.exp(log_lum[on > 0])
        reference[on > 0] *= (gain * lum.sum() / (gain * lum).sum())[:, None]
    covered = parts > 0
    assert np.abs(np.log(out[covered] / reference[covered])).max() < 0.02


def test_the_calibrated_unet_flattens_each_parts_shading(tmp_path):
    """The predictor's wiring: on a view with parts the calibrated basecolor is the kernel applied to the
    network's, then the metals' basecolor (weights without curves or heads, so nothing else moves it);
    without parts, or uncalibrated, it is the network's."""
    path = tmp_path / "w.safetensors"
    save_model(build_model("unet-rgb"), path, "unet-rgb")
    rgb, depth, normals, mask = random_view(48, 48)[:4]
    parts = np.ones((48, 48), np.int64)
    parts[:, 20:] = 2
    view = ViewInput(rgb, depth, normals, mask, parts=parts)
    raw = UNetPredictor("unet-rgb", path, calibrated=False).predict(view)
    out = UNetPredictor("unet-rgb", path).predict(view)["basecolor"]
    expected = metal_basecolor(flatten_part_shading(raw["basecolor"], parts, SHADING_SIGMA), raw["metallic"], parts)
    np.testing.assert_allclose(out, expected, atol=1e-6)
    assert np.abs(out - raw["basecolor"]).max() > 0.01
    plain = UNetPredictor("unet-rgb", path).predict(ViewInput(rgb, depth, normals, mask))["basecolor"]
    np.testing.assert_array_equal(plain, raw["basecolor"])
