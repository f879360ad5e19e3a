"""The progressive multi-view loop: generate view 0, then reproject + inpaint each next view.

For view i > 0 every earlier view is warped into it (depth-tested, in linear space); the
pixels no earlier view covers, dilated by a few pixels so seams are regenerated, are
inpainted by the generator, and the known pixels are kept. The loop knows nothing about
which generator it drives.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from mi_pipeline.generate.protocol import Generator, ViewConditions
from mi_pipeline.io.images import linear_to_srgb, srgb_to_linear


@dataclass
class GeneratedView:
    """One generated view: rgb (H, W, 3) sRGB in [0, 1] and known (H, W) bool (kept from earlier views)."""

    rgb: np.ndarray
    known: np.ndarray


def known_region(covered: np.ndarray, mask: np.ndarray, dilate_px: int) -> np.ndarray:
    """(H, W) bool pixels kept from earlier views.

    A pixel is kept when reprojection ``covered`` it, it lies at least ``dilate_px`` pixels
    from every uncovered pixel (so seams are regenerated), and it has a surface (``mask``).
    """
    holes = ndimage.binary_dilation(~covered, iterations=dilate_px) if dilate_px > 0 else ~covered
    return ~holes & mask


def run_progressive(
    generator: Generator,
    views: list[ViewConditions],
    dilate_px: int = 4,
    depth_tol: float = 0.02,
    on_view: Callable[[int, GeneratedView], None] | None = None,
) -> list[GeneratedView]:
    """Generate ``views`` in order.

    Args:
        generator: any :class:`Generator`.
        views: the views' conditions, in generation order.
        dilate_px: how far the uncovered region grows before inpainting (pixels).
        depth_tol: relative depth tolerance of the reprojection's visibility test.
        on_view: called after each view (e.g. to save it or report progress).
    """
    from mi_pipeline.reproject.warp import reproject

    out: list[GeneratedView] = []
    for i, view in enumerate(views):
        if i == 0:
            result = GeneratedView(np.clip(generator.first(view), 0.0, 1.0), np.zeros(view.gbuffers.depth.shape, bool))
        else:
            sources = [(v.camera, srgb_to_linear(o.rgb), v.gbuffers.depth) for v, o in zip(views[:i], out)]
            warp = reproject(view.camera, view.gbuffers.depth, sources, depth_tol=depth_tol)
            known = known_region(warp.known, view.gbuffers.mask, dilate_px)
            warped = linear_to_srgb(warp.image)
            generated = np.clip(generator.inpaint(view, warped, known), 0.0, 1.0)
            result = GeneratedView(np.where(known[..., None], warped, generated).astype(np.float32), known)
        out.append(result)
        if on_view is not None:
            on_view(i, result)
    return out
