"""The ``images`` generator: images the user made elsewhere, holes filled classically."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mi_pipeline.generate.inpaint import inpaint
from mi_pipeline.generate.protocol import GeneratorBase, ViewConditions
from mi_pipeline.registry import GENERATORS

if TYPE_CHECKING:
    from mi_pipeline.configs import GenerateConfig
    from mi_pipeline.scene.mesh import Scene


@GENERATORS.register("images", inputs=("images",))
class ImagesGenerator(GeneratorBase):
    """View i uses the user's image i when given, else inpaints the reprojected image.

    Args:
        images: (H, W, 3) sRGB images in [0, 1]; at least one (view 0), at most one per view.
    """

    name = "images"

    def __init__(self, images: list[np.ndarray]):
        if not images:
            raise ValueError("the images generator needs at least one image (for view 00)")
        self.images = images

    @classmethod
    def from_config(cls, cfg: GenerateConfig, scene: Scene) -> ImagesGenerator:
        """The generator of ``cfg.images`` (read here)."""
        from mi_pipeline.io.images import read_rgb

        return cls([read_rgb(p) for p in cfg.images])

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
