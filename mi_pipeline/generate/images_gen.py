"""The ``images`` generator: images the user made elsewhere, holes filled classically."""

from __future__ import annotations

import numpy as np

from mi_pipeline.generate.inpaint import inpaint
from mi_pipeline.generate.protocol import ViewConditions


class ImagesGenerator:
    """View i uses the user's image i when given, else inpaints the reprojected image.

    Args:
        images: (H, W, 3) sRGB images in [0, 1]; at least one (view 0), at most one per view.
    """

    name = "images"

    def __init__(self, images: list[np.ndarray]):
        if not images:
            raise ValueError("the images generator needs at least one image (for view 00)")
        self.images = images

    def _check(self, view: ViewConditions, img: np.ndarray) -> np.ndarray:
        h, w = view.camera.height, view.camera.width
        if img.shape[:2] != (h, w):
            raise ValueError(f"image for view {view.camera.name} is {img.shape[1]}x{img.shape[0]}, the view is {w}x{h}")
        return img[..., :3].astype(np.float32)

    def first(self, view: ViewConditions) -> np.ndarray:
        return self._check(view, self.images[0])

    def inpaint(self, view: ViewConditions, image: np.ndarray, known: np.ndarray) -> np.ndarray:
        if view.index < len(self.images):
            return self._check(view, self.images[view.index])
        return inpaint(image, known)
