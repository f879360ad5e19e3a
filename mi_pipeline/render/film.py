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
    # The taps as weights on the samples of pixel i + k: row k - k_lo of a (K, factor) matrix.
    k_lo = int(np.floor(m.min() / factor))
    taps = np.zeros((int(np.floor(m.max() / factor)) - k_lo + 1, factor), np.float32)
    np.add.at(taps, (m // factor - k_lo, m % factor), w.astype(np.float32))
    # One matrix product weighs each pixel's own samples for every offset k: (K, ..., n_out, ...).
    blocks = samples.reshape(samples.shape[:axis] + (n_out, factor) + samples.shape[axis + 1:])
    sums = np.tensordot(taps, blocks, axes=([1], [axis + 1]))
    out = np.zeros(sums.shape[1:], np.float32)

    def rows(lo: int, hi: int) -> tuple:
        return (slice(None),) * axis + (slice(lo, hi),)

    # Views of the edge rows: np.take copied them out of the strided stacks the lookups hand in, 6 ms a call.
    first, last = samples[rows(0, 1)], samples[rows(n_in - 1, n_in)]

    for j, part in enumerate(sums):
        # Pixel i takes offset k from pixel i + k; taps past the edges read the outermost sample.
        k = k_lo + j
        lo, hi = max(0, -k), min(n_out, n_out - k)
        out[rows(lo, hi)] += part[rows(lo + k, hi + k)]
        out[rows(0, lo)] += taps[j].sum() * first
        out[rows(hi, n_out)] += taps[j].sum() * last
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
