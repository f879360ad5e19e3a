"""The generator protocol: what the progressive loop asks of a view generator.

Images handed to and returned by generators are (H, W, 3) float32 sRGB-encoded display
values in [0, 1] (what an image model sees); the loop warps in linear space.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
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

    def save_view(self, view: ViewConditions, folder: Path) -> None:
        """Write the view's extra files into ``folder`` (e.g. ground-truth buffers, HDR, features)."""
        ...

    def save_run(self, folder: Path) -> None:
        """Write files that belong to the whole generation into the run folder ``folder`` (e.g. the GT atlas)."""
        ...


class GeneratorBase:
    """Defaults for the optional parts of :class:`Generator`: no extra files."""

    def save_view(self, view: ViewConditions, folder: Path) -> None:
        """No extra files per view."""

    def save_run(self, folder: Path) -> None:
        """No extra files per run."""
