"""The folder exchanged with outside tools: per-view inputs out, per-view SVBRDF maps back in.

Layout, one folder per view named as in cameras.json (``00``, ``01``, ...; benchmark
frames ``<scene>-<frame>``)::

    DIR/<view>/rgb.png        the view's image, sRGB 8-bit            (written by --export-inputs)
               depth.exr      camera-space z in meters, 0 = no surface (written)
               normal.exr     camera-space unit normals, +x left, +y up, +z forward (written)
               mask.png       255 where the view hits the scene       (written)
               basecolor.png|.exr  roughness.png|.exr  metallic.png|.exr   (read by --predictor maps)

Maps read back: PNG 8 or 16 bit (basecolor PNG is sRGB-encoded, roughness / metallic
linear), EXR linear; roughness is perceptual (alpha = r^2). Grey maps may be stored as grey
RGB. A map whose size differs from the view's is resized when the aspect ratio is the same.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mi_pipeline.io.images import read_exr, srgb_to_linear, write_exr, write_png

MAP_NAMES = ("basecolor", "roughness", "metallic")
# Values this far outside [0, 1] are refused; closer ones (EXR rounding) are clipped.
RANGE_TOL = 1e-3


def write_inputs(folder: str | Path, rgb: np.ndarray, depth: np.ndarray, normals: np.ndarray, mask: np.ndarray) -> None:
    """One view's inputs for an outside tool: rgb (H, W, 3) sRGB, depth (H, W) m, normals (H, W, 3) camera frame, mask (H, W)."""
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    write_png(d / "rgb.png", rgb)
    write_exr(d / "depth.exr", depth)
    write_exr(d / "normal.exr", normals)
    write_png(d / "mask.png", np.asarray(mask, bool))


def _read_png_any_depth(path: Path) -> np.ndarray:
    """A PNG of 8 or 16 bits per channel as float32 in [0, 1], (H, W) or (H, W, 3); alpha dropped."""
    import cv2

    a = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if a is None:
        raise ValueError(f"{path}: not a readable PNG")
    scale = 65535.0 if a.dtype == np.uint16 else 255.0
    if a.ndim == 3:
        # OpenCV stores BGR(A).
        a = a[..., 2::-1] if a.shape[2] >= 3 else a[..., 0]
    return a.astype(np.float32) / scale


def _find(d: Path, name: str) -> tuple[Path | None, str | None]:
    """The one file of map ``name`` in ``d``, or (None, why not)."""
    found = [d / f"{name}.{ext}" for ext in ("png", "exr") if (d / f"{name}.{ext}").is_file()]
    if not found:
        return None, f"no {name}.png or {name}.exr"
    if len(found) == 2:
        return None, f"both {name}.png and {name}.exr (keep one)"
    return found[0], None


def _resize(a: np.ndarray, h: int, w: int) -> np.ndarray:
    """(H', W'[, C]) -> (h, w[, C]), bilinear with antialiasing when shrinking."""
    import torch
    from torch.nn import functional as F

    t = torch.from_numpy(np.ascontiguousarray(a if a.ndim == 3 else a[..., None])).permute(2, 0, 1)[None]
    shrink = h < a.shape[0] or w < a.shape[1]
    out = F.interpolate(t, size=(h, w), mode="bilinear", align_corners=False, antialias=shrink)[0].permute(1, 2, 0).numpy()
    return out if a.ndim == 3 else out[..., 0]


def read_map(d: Path, name: str, height: int, width: int) -> tuple[np.ndarray | None, str | None]:
    """Map ``name`` of the view folder ``d`` at (height, width), linear float32 in [0, 1], or (None, the problem in a few words).

    basecolor comes back (H, W, 3), roughness and metallic (H, W).
    """
    path, why = _find(d, name)
    if path is None:
        return None, why
    try:
        a = _read_png_any_depth(path) if path.suffix == ".png" else read_exr(path)
    except Exception as e:  # any decoder failure is one problem of this view
        return None, f"{path.name} is not readable ({e.__class__.__name__})"
    if name == "basecolor":
        if a.ndim == 2:
            a = np.repeat(a[..., None], 3, axis=-1)
        elif a.shape[2] != 3:
            return None, f"{path.name} has {a.shape[2]} channels, basecolor needs 3 (or 1)"
    elif a.ndim == 3:
        if a.shape[2] != 3 or np.abs(a - a[..., :1]).max() > 1e-6:
            return None, f"{path.name} is a colour image, {name} must be grey"
        a = a[..., 0]
    if not np.isfinite(a).all():
        return None, f"{path.name} holds NaN or infinite values"
    lo, hi = float(a.min()), float(a.max())
    if lo < -RANGE_TOL or hi > 1 + RANGE_TOL:
        return None, f"{path.name} has values in [{lo:.3g}, {hi:.3g}], outside [0, 1]"
    h0, w0 = a.shape[:2]
    if (h0, w0) != (height, width):
        if abs(w0 * height - h0 * width) > max(h0, height):
            return None, f"{path.name} is {w0}x{h0}, the view is {width}x{height} (another aspect ratio)"
        a = _resize(a, height, width)
    a = np.clip(a, 0.0, 1.0).astype(np.float32)
    if name == "basecolor" and path.suffix == ".png":
        a = srgb_to_linear(a)
    return a, None


def read_view_maps(folder: str | Path, view: str, height: int, width: int) -> tuple[dict[str, np.ndarray], list[str]]:
    """All three maps of ``view`` under ``folder`` ({name: array}, shapes as :func:`read_map`), and its problems ("view 01: ...")."""
    d = Path(folder) / view
    if not d.is_dir():
        return {}, [f"view {view}: no folder {d}"]
    maps, problems = {}, []
    for name in MAP_NAMES:
        a, why = read_map(d, name, height, width)
        if a is None:
            problems.append(f"view {view}: {why}")
        else:
            maps[name] = a
    return maps, problems
