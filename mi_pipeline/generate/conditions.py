"""ControlNet conditions of the views: depth and line-art control images and inpaint masks.

The same images drive the ``diffusers`` generator and can be exported as PNG files for
external tools (ComfyUI, AUTOMATIC1111's ControlNet extension) that make the views elsewhere;
the ``images`` generator then reads the results back.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mi_pipeline.generate.progressive import known_region
from mi_pipeline.generate.protocol import ViewConditions
from mi_pipeline.io.images import write_png

README = """\
ControlNet conditions of every view, in generation order (NN is the view's folder name in RUN/views/).

NN_depth.png    depth control for ControlNet v1.1 depth (control_v11f1p_sd15_depth):
                1 - depth / max(depth) over the pixels that see a surface, so near is white;
                pixels with no surface are black.
NN_lineart.png  line-art control for ControlNet v1.1 lineart (control_v11p_sd15_lineart):
                the scene's contours as white lines on black; use it as is (no preprocessor).
NN_mask.png     inpaint mask for view NN (white = to generate, black = keep): the pixels that no
                earlier view covers after reprojection, grown by {dilate_px} px, plus the pixels
                with no surface. View {first} has no earlier view: its mask is all white.

Workflow: generate view {first} from its depth + lineart (ControlNet weights 1.0 and 0.8), then for
each next view reproject the earlier images into it, inpaint the white region of its mask
(ControlNet v1.1 inpaint + depth + lineart), and pass the images, view {first} first, to
`mi-pipeline generate RUN --generator images --images ...`.
All images have the view's resolution; the PNGs are 8-bit RGB (masks 8-bit gray).
"""


def depth_control(depth: np.ndarray) -> np.ndarray:
    """(H, W) camera z in meters (0 = no surface) -> (H, W, 3) float32 control image in [0, 1].

    ``1 - depth / max`` over the pixels with a surface (near is bright), 0 elsewhere.
    """
    valid = depth > 0
    far = float(depth[valid].max()) if valid.any() else 1.0
    img = np.where(valid, 1.0 - depth / far, 0.0).astype(np.float32)
    return np.repeat(img[..., None], 3, axis=-1)


def lineart_control(contour: np.ndarray) -> np.ndarray:
    """(H, W) contour map (1 on lines) -> (H, W, 3) float32 white lines on black."""
    return np.repeat(np.clip(contour, 0.0, 1.0).astype(np.float32)[..., None], 3, axis=-1)


def known_masks(views: Sequence[ViewConditions], dilate_px: int = 4, depth_tol: float = 0.02) -> list[np.ndarray]:
    """(H, W) bool known region of each view, as :func:`~mi_pipeline.generate.progressive.run_progressive` computes it.

    A pixel of view i is known when an earlier view sees its point (depth-tested reprojection)
    and it lies at least ``dilate_px`` pixels away from every uncovered pixel; pixels with no
    surface are never known. View 0 knows nothing.
    """
    from mi_pipeline.reproject.warp import reproject

    out = [np.zeros(views[0].gbuffers.depth.shape, bool)] if views else []
    for i in range(1, len(views)):
        # Coverage does not depend on the colours: warp a constant image.
        sources = [(v.camera, np.ones((*v.gbuffers.depth.shape, 1), np.float32), v.gbuffers.depth) for v in views[:i]]
        warp = reproject(views[i].camera, views[i].gbuffers.depth, sources, depth_tol=depth_tol)
        out.append(known_region(warp.known, views[i].gbuffers.mask, dilate_px))
    return out


def export_conditions(
    views: Sequence[ViewConditions], out_dir: str | Path, dilate_px: int = 4, depth_tol: float = 0.02
) -> list[Path]:
    """Write NN_depth.png, NN_lineart.png, NN_mask.png per view and a README.txt into ``out_dir``.

    Args:
        views: the views' conditions, in generation order (NN = ``view.camera.name``).
        out_dir: the folder to write (created if needed).
        dilate_px, depth_tol: as in :func:`~mi_pipeline.generate.progressive.run_progressive`.
    Returns:
        The written paths, README.txt last.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for view, known in zip(views, known_masks(views, dilate_px, depth_tol)):
        n = view.camera.name
        for suffix, img in (("depth", depth_control(view.gbuffers.depth)),
                            ("lineart", lineart_control(view.gbuffers.contour)),
                            ("mask", ~known)):
            path = out / f"{n}_{suffix}.png"
            write_png(path, img)
            written.append(path)
    readme = out / "README.txt"
    readme.write_text(README.format(dilate_px=dilate_px, first=views[0].camera.name if views else "00"))
    written.append(readme)
    return written
