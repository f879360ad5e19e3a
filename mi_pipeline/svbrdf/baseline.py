"""A training-free classical SVBRDF estimate, to anchor the bottom of every comparison.

Basecolor: single-scale retinex. Illumination is a masked Gaussian blur of log luminance
(normalized convolution, so uncovered pixels do not leak in); dividing it out leaves
reflectance, which keeps each pixel's chromaticity and is rescaled to a plausible mean
albedo. Roughness: one value per image from the strength of specular highlights (pixels far
brighter than their surroundings). Metallic: 0, except where highlights are both strong
and strongly coloured (metals tint their reflections).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter

from mi_pipeline.io.images import LUMINANCE, srgb_to_linear

MEAN_ALBEDO = 0.3  # linear luminance the reflectance is rescaled to (typical of indoor materials)
SIGMA_FRACTION = 0.08  # illumination blur, as a fraction of the larger image side
EPS = 1e-4


def masked_blur(x: np.ndarray, mask: np.ndarray, sigma: float) -> np.ndarray:
    """(H, W) Gaussian blur of ``x`` over ``mask`` only (normalized convolution)."""
    m = mask.astype(np.float32)
    num = gaussian_filter(x * m, sigma, mode="constant")
    den = gaussian_filter(m, sigma, mode="constant")
    return num / np.maximum(den, EPS)


def estimate(rgb: np.ndarray, mask: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """(H, W, 3) sRGB image in [0, 1] and optional (H, W) bool mask -> SVBRDF maps.

    Returns basecolor (H, W, 3) linear, roughness (H, W), metallic (H, W), all float32 in [0, 1].
    """
    lin = srgb_to_linear(rgb)
    h, w = lin.shape[:2]
    mask = np.ones((h, w), bool) if mask is None else np.asarray(mask, bool)
    if not mask.any():
        mask = np.ones((h, w), bool)
    lum = lin @ LUMINANCE + EPS
    log_lum = np.log(lum)

    # Illumination = smooth part of log luminance; reflectance ratio = what it leaves.
    log_illum = masked_blur(log_lum, mask, SIGMA_FRACTION * max(h, w))
    log_ratio = log_lum - log_illum

    # Highlights: pixels well above their surroundings; they are clipped out of the basecolor.
    excess = np.clip(log_ratio - 0.5, 0.0, None)
    log_albedo = np.minimum(log_ratio, 0.5)
    log_albedo -= log_albedo[mask].mean()
    albedo_lum = MEAN_ALBEDO * np.exp(log_albedo)
    basecolor = np.clip(lin * (albedo_lum / lum)[..., None], 0.0, 1.0)

    # Roughness: 0.9 for matte images, down to 0.3 as highlight energy grows.
    highlight = float(excess[mask].mean())
    roughness = np.full((h, w), np.clip(0.9 - 4.0 * highlight, 0.3, 0.9), np.float32)

    # Metallic: strong highlights whose colour is saturated (max - min over channels).
    saturation = (lin.max(axis=2) - lin.min(axis=2)) / (lin.max(axis=2) + EPS)
    metallic = np.clip(excess / 0.5, 0.0, 1.0) * np.clip((saturation - 0.6) / 0.3, 0.0, 1.0)
    return {
        "basecolor": basecolor.astype(np.float32),
        "roughness": roughness,
        "metallic": metallic.astype(np.float32),
    }
