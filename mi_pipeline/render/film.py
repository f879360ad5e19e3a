"""The pixel filter of a film: supersampled images -> anti-aliased pixels.

Looking maps up at one point per pixel aliases texture detail, and the aliasing moves with
the camera: a consistent asset then shimmers from frame to frame. Filtering several
sub-pixel samples per pixel with a smooth, nearly band-limiting kernel removes most of that,
as a renderer's reconstruction filter does.
"""

from __future__ import annotations

import numpy as np

# Mitsuba's ``gaussian`` reconstruction filter: standard deviation 0.5 px, radius 4 of them.
GAUSSIAN_STDDEV_PX = 0.5
GAUSSIAN_RADIUS_PX = 2.0


def _filter_axis(samples: np.ndarray, factor: int, axis: int) -> np.ndarray:
    """Gaussian-weighted sum along ``axis`` of ``factor`` samples per pixel (edge-extended)."""
    n_in = samples.shape[axis]
    n_out = n_in // factor
    # Sample m of pixel i sits at i * factor + m + 0.5 on the sample grid, the pixel centre at
    # (i + 0.5) * factor: offset d = m + 0.5 - factor / 2 sample units.
    reach = int(np.ceil(GAUSSIAN_RADIUS_PX * factor))
    m = np.arange(-reach, factor + reach)
    d = (m + 0.5 - 0.5 * factor) / factor
    keep = np.abs(d) < GAUSSIAN_RADIUS_PX
    m, d = m[keep], d[keep]
    w = np.exp(-0.5 * (d / GAUSSIAN_STDDEV_PX) ** 2)
    w /= w.sum()
    # Edge extension by padding; every tap is then a strided view, not a copy.
    pad = [(0, 0)] * samples.ndim
    pad[axis] = (reach, reach)
    padded = np.pad(samples, pad, mode="edge")
    out = np.zeros(samples.shape[:axis] + (n_out,) + samples.shape[axis + 1:], np.float32)
    index = [slice(None)] * samples.ndim
    for mk, wk in zip(m, w):
        index[axis] = slice(reach + mk, reach + mk + factor * n_out, factor)
        out += np.float32(wk) * padded[tuple(index)]
    return out


def gaussian_film(samples: np.ndarray, factor: int) -> np.ndarray:
    """Pixels of a regular ``factor`` x ``factor`` sub-pixel sample grid, Gaussian-filtered.

    samples: (factor H, factor W) or (factor H, factor W, C) float values at the sub-pixel
    centres ((i + 0.5) / factor of a pixel); returns (H, W) or (H, W, C) float32, each pixel
    the normalised Gaussian (stddev 0.5 px, radius 2 px, as Mitsuba's ``gaussian`` rfilter)
    of the samples around its centre, with the outermost samples repeated past the edges.
    """
    if factor < 1 or samples.shape[0] % factor or samples.shape[1] % factor:
        raise ValueError(f"samples {samples.shape[:2]} are not a whole number of {factor} x {factor} pixel grids")
    a = np.asarray(samples, np.float32)
    return _filter_axis(_filter_axis(a, factor, 0), factor, 1)
