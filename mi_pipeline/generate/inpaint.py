"""Classical inpainting for the ``images`` generator (OpenCV's Telea, with a numpy fallback)."""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def inpaint(image: np.ndarray, known: np.ndarray, radius: int = 5) -> np.ndarray:
    """Fill unknown pixels of ``image`` (H, W, 3) in [0, 1] where ``known`` (H, W) is False.

    Uses OpenCV's Telea fast-marching inpainter when OpenCV is installed, else fills each
    hole from its nearest known pixel and smooths the filled region.
    """
    holes = ~np.asarray(known, bool)
    if not holes.any():
        return image.copy()
    if not (~holes).any():
        return np.full_like(image, 0.5)
    try:
        import cv2
    except ImportError:
        idx = ndimage.distance_transform_edt(holes, return_distances=False, return_indices=True)
        filled = image[idx[0], idx[1]]
        blurred = np.stack([ndimage.gaussian_filter(filled[..., c], 2.0) for c in range(image.shape[2])], -1)
        return np.where(holes[..., None], blurred, image).astype(np.float32)
    u8 = np.clip(np.rint(image * 255.0), 0, 255).astype(np.uint8)
    out = cv2.inpaint(u8, holes.astype(np.uint8), radius, cv2.INPAINT_TELEA)
    return np.where(holes[..., None], out.astype(np.float32) / 255.0, image).astype(np.float32)
