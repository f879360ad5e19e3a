"""Network inputs and outputs: the single source of truth shared by predictors and the Dataset.

Input channels per architecture (all (C, H, W) float32):
  - ``unet-rgb``:        RGB (sRGB-encoded, mapped to [-1, 1]), depth (1), normals (3) = 7
  - ``unet-rgb-nogeom``: RGB = 3
  - ``unet-hf``:         grayscale (Rec. 709 luma of the sRGB values, in [-1, 1]), depth, normals = 5
Depth is normalized per image: depth / max(depth over valid pixels), 0 where invalid (no
surface or outside the mask). Normals are camera-space unit vectors, 0 where invalid.

Output / target channels (5, H, W) in [0, 1]: basecolor **sRGB-encoded** (3) — the space the
PNG targets are stored in, and closer to perceptually uniform — then perceptual roughness,
then metallic. Predictors decode basecolor to linear with :func:`split_output`.
"""

from __future__ import annotations

import numpy as np

from mi_pipeline.io.images import LUMINANCE, srgb_to_linear

IN_CHANNELS: dict[str, int] = {"unet-rgb": 7, "unet-rgb-nogeom": 3, "unet-hf": 5}


def in_channels(arch: str) -> int:
    """Number of input channels of ``arch``; unknown architectures raise ValueError."""
    if arch not in IN_CHANNELS:
        raise ValueError(f"unknown architecture {arch!r}; known: {', '.join(IN_CHANNELS)}")
    return IN_CHANNELS[arch]


def normalize_depth(depth: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """(H, W) depth in meters -> (H, W) depth / max over valid pixels, 0 where invalid."""
    depth = np.asarray(depth, dtype=np.float32)
    valid = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        valid &= np.asarray(mask, dtype=bool)
    if not valid.any():
        return np.zeros_like(depth)
    return np.where(valid, depth / depth[valid].max(), 0.0).astype(np.float32)


def make_input(
    rgb: np.ndarray,
    depth: np.ndarray | None,
    normals: np.ndarray | None,
    arch: str,
    mask: np.ndarray | None = None,
) -> np.ndarray:
    """Build the (C, H, W) float32 network input of ``arch``.

    rgb: (H, W, 3) sRGB in [0, 1] (or uint8); depth: (H, W) camera z in meters, 0 = no surface;
    normals: (H, W, 3) camera-space unit normals; mask: optional (H, W) bool coverage.
    depth and normals may be None only for ``unet-rgb-nogeom``.
    """
    n = in_channels(arch)
    rgb = np.asarray(rgb)
    rgb = rgb.astype(np.float32) / 255.0 if rgb.dtype == np.uint8 else rgb.astype(np.float32)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"rgb must be (H, W, 3), got {rgb.shape}")
    image = np.clip(rgb, 0.0, 1.0) * 2.0 - 1.0
    if arch == "unet-hf":
        image = (image @ LUMINANCE)[..., None]
    if n == 3:
        return np.ascontiguousarray(image.transpose(2, 0, 1))
    if depth is None or normals is None:
        raise ValueError(f"architecture {arch!r} needs depth and normals")
    d = normalize_depth(depth, mask)
    nrm = np.nan_to_num(np.asarray(normals, dtype=np.float32))
    nrm = np.where((d > 0)[..., None], nrm, 0.0)
    x = np.concatenate([image, d[..., None], nrm], axis=2)
    return np.ascontiguousarray(x.transpose(2, 0, 1), dtype=np.float32)


def make_target(basecolor_srgb: np.ndarray, roughness: np.ndarray, metallic: np.ndarray) -> np.ndarray:
    """(H, W, 3) sRGB basecolor, (H, W) roughness, (H, W) metallic (floats in [0, 1] or uint8) -> (5, H, W)."""

    def f(a: np.ndarray) -> np.ndarray:
        a = np.asarray(a)
        return a.astype(np.float32) / 255.0 if a.dtype == np.uint8 else a.astype(np.float32)

    t = np.concatenate([f(basecolor_srgb), f(roughness)[..., None], f(metallic)[..., None]], axis=2)
    return np.ascontiguousarray(t.transpose(2, 0, 1))


def split_output(out: np.ndarray) -> dict[str, np.ndarray]:
    """(5, H, W) output in [0, 1] -> basecolor (H, W, 3) linear, roughness (H, W), metallic (H, W), float32."""
    out = np.asarray(out, dtype=np.float32)
    return {
        "basecolor": srgb_to_linear(out[:3].transpose(1, 2, 0)),
        "roughness": np.ascontiguousarray(out[3]),
        "metallic": np.ascontiguousarray(out[4]),
    }
