"""The generator protocol: what the progressive loop asks of a view generator.

Images handed to and returned by generators are (H, W, 3) float32 sRGB-encoded display
values in [0, 1] (what an image model sees); the loop warps in linear space.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mi_pipeline.camera import Camera
from mi_pipeline.render.gbuffers import GBuffers


@dataclass
class ViewConditions:
    """What a generator may condition a view on.

    Attributes:
        camera: the view's camera.
        gbuffers: its geometry buffers (depth for the depth control, contour for lineart).
        index: position in the generation order (0 = first view).
    """

    camera: Camera
    gbuffers: GBuffers
    index: int


class Generator(Protocol):
    """A view generator: the first view from conditions, later views by inpainting."""

    name: str

    def first(self, view: ViewConditions) -> np.ndarray:
        """Generate view 0: (H, W, 3) sRGB in [0, 1]."""
        ...

    def inpaint(self, view: ViewConditions, image: np.ndarray, known: np.ndarray) -> np.ndarray:
        """Fill the pixels where ``known`` (H, W) bool is False in ``image`` (H, W, 3) sRGB.

        Returns the full (H, W, 3) image; the loop keeps the known pixels afterwards.
        """
        ...
