"""Shading left in a predicted basecolor, taken out per part: a part's slow luminance changes are light, not paint.

A network's basecolor keeps some of the image's shading: a wall darkens towards a corner, a bathtub's
side away from the lamp, a floor in a cabinet's shadow. Within one part of the scene's object
structure, a change of brightness over a large part of the image is far more often the light than the
material (paint, plaster and upholstery are one colour over a part; wood grain, tiles and speckles
change over a few pixels). :func:`flatten_part_shading` divides each part's basecolor by its
low-frequency luminance, normalised to the part's mean, and keeps its fine texture (a Retinex-style
split: shading smooth, albedo edges sharp). A pixel darkened keeps its chromaticity; the light added to
a pixel brightened is of the part's mean colour, so the hue the network gives a deep shadow (often off,
and invisible while dark) is not brightened with it.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter

from mi_pipeline.io.images import LUMINANCE
from mi_pipeline.scene.parts import part_sums

_CELLS = 64  # cells per image height of the grid the blur is taken on (SHADING_SIGMA spans one)
_FLOOR = 1e-4
SHADING_SIGMA = 1 / 64
"""The calibrated unet predictors' ``sigma`` (4 pixels of a 256-pixel view), chosen on the val split (model card)."""


def flatten_part_shading(basecolor: np.ndarray, parts: np.ndarray, sigma: float) -> np.ndarray:
    """(H, W, 3) linear ``basecolor`` with each part's luminance changes slower than ``sigma`` removed.

    ``parts``: (H, W) int part ids, 0 no surface (those pixels are returned as they are). ``sigma``: the
    Gaussian scale of "slow", as a fraction of the image height (0 returns the basecolor unchanged).
    Per part, the log luminance is blurred by normalised convolution over the part's own pixels (other
    parts and empty pixels carry no weight) and each pixel's luminance is divided by exp(blurred), then the
    part is scaled back to its mean linear luminance: a part keeps its mean luminance and the texture finer
    than ``sigma`` (values clipped to 1). A pixel whose gain g is below 1 is scaled by it; one brightened
    becomes ``rgb + (g - 1) * luminance * hue``, ``hue`` the part's sum of rgb over its sum of luminance,
    so its departure from the part's colour stays what it was. The blur is taken on a grid of about 64
    cells per image height and read back bilinearly.
    """
    out = np.array(basecolor, np.float32)
    parts = np.asarray(parts)
    on = parts > 0
    if sigma <= 0 or not on.any():
        return out
    h, w = parts.shape
    cell = max(1, h // _CELLS)
    gh, gw = -(-h // cell), -(-w // cell)
    # Parts renumbered 1..K by a lookup table (0 stays the empty pixels), so the grid holds only the parts present.
    present = np.bincount(parts.ravel()) > 0
    present[0] = True
    part = (np.cumsum(present) - 1).astype(np.int32)[parts]
    k = int(present.sum())
    log_lum = np.log(np.maximum(out @ LUMINANCE, _FLOOR))
    cells = (part * gh + (np.arange(h, dtype=np.int32) // cell)[:, None]) * gw + np.arange(w, dtype=np.int32) // cell
    # Weight and weighted log luminance of each (part, cell), interleaved as (K, gh, gw, 2), blurred by one call.
    grid = np.stack([np.bincount(cells.ravel(), minlength=k * gh * gw),
                     np.bincount(cells.ravel(), weights=log_lum.ravel(), minlength=k * gh * gw)], axis=1)
    grid = gaussian_filter(grid.astype(np.float32).reshape(k, gh, gw, 2), (0, sigma * h / cell, sigma * h / cell, 0),
                           mode="constant").reshape(-1, 2)
    # Bilinear read at the pixel centres in grid coordinates, weight and numerator apart, then divided.
    gy = np.clip((np.arange(h, dtype=np.float32) + 0.5) / cell - 0.5, 0, gh - 1)
    gx = np.clip((np.arange(w, dtype=np.float32) + 0.5) / cell - 0.5, 0, gw - 1)
    y0, x0 = gy.astype(np.int32), gx.astype(np.int32)
    fy, fx = (gy - y0)[:, None, None], (gx - x0)[None, :, None]
    row0 = part * (gh * gw) + (y0 * gw)[:, None] + x0
    down, right = (np.where(y0 + 1 < gh, gw, 0)[:, None], np.where(x0 + 1 < gw, 1, 0))
    top = np.take(grid, row0, axis=0) * (1 - fx) + np.take(grid, row0 + right, axis=0) * fx
    bottom = np.take(grid, row0 + down, axis=0) * (1 - fx) + np.take(grid, row0 + down + right, axis=0) * fx
    read = top * (1 - fy) + bottom * fy
    slow = read[..., 1] / np.maximum(read[..., 0], 1e-12)
    # Each part's gain scaled so that its mean linear luminance is what it was (its albedo's energy kept).
    lum, relative = np.exp(log_lum), np.exp(-slow)
    part_lum = np.bincount(part.ravel(), lum.ravel(), k)
    scale = part_lum / np.maximum(np.bincount(part.ravel(), (lum * relative).ravel(), k), 1e-12)
    gain = (relative * scale.astype(np.float32)[part])[..., None]
    # Light added where a pixel is brightened is of the part's mean colour (luminance-weighted), so a
    # shadow's unreliable hue is not brightened with it; where it is darkened, the colour is scaled.
    hue = part_sums(out.reshape(-1, 3), part.ravel(), k)
    hue = (hue / np.maximum(part_lum, 1e-12)[:, None]).astype(np.float32)[part]
    flat = out * np.minimum(gain, 1) + np.maximum(gain - 1, 0) * lum[..., None] * hue
    return np.where(on[..., None], np.minimum(flat, 1.0), out)
