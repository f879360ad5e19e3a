"""PNG and EXR reading and writing, and the sRGB transfer function.

PNG basecolor / RGB files are sRGB-encoded; EXR files hold linear values; roughness and
metallic are linear in both. Arrays are (H, W) or (H, W, C) float32 in [0, 1]
for PNG data, float32 of any range for EXR.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

LUMINANCE = np.array([0.2126, 0.7152, 0.0722], np.float32)
"""Rec. 709 weights of linear R, G, B in relative luminance."""


def srgb_to_linear(x: np.ndarray) -> np.ndarray:
    """Decode sRGB-encoded values in [0, 1] to linear (IEC 61966-2-1)."""
    x = np.clip(np.asarray(x, dtype=np.float32), 0.0, 1.0)
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    """Encode linear values to sRGB in [0, 1] (values are clipped to [0, 1] first)."""
    x = np.clip(np.asarray(x, dtype=np.float32), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055).astype(np.float32)


def to_uint8(x: np.ndarray) -> np.ndarray:
    """Quantize [0, 1] floats to uint8 with rounding."""
    return np.clip(np.rint(np.asarray(x, dtype=np.float32) * 255.0), 0, 255).astype(np.uint8)


# zlib level of every PNG written: 1 encodes a 384² frame about 4x faster than PIL's default 6
# for files about 20% larger (PNG stays lossless at any level).
PNG_COMPRESS_LEVEL = 1


def write_png(path: str | Path, image: np.ndarray, bits: int = 8) -> None:
    """Write an (H, W) or (H, W, C) image with values in [0, 1] (or uint8/uint16 as is), zlib level ``PNG_COMPRESS_LEVEL``."""
    from PIL import Image

    a = np.asarray(image)
    if a.dtype == np.bool_:
        a = a.astype(np.uint8) * 255
    elif a.dtype.kind == "f":
        a = to_uint8(a) if bits == 8 else np.clip(np.rint(a * 65535.0), 0, 65535).astype(np.uint16)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if a.dtype == np.uint16:
        if a.ndim == 3 and a.shape[2] == 3:
            _write_png16_rgb(path, a)
            return
        if a.ndim != 2:
            raise ValueError("16-bit PNG is written for one- or three-channel images only")
        Image.fromarray(a).save(str(path), compress_level=PNG_COMPRESS_LEVEL)
        return
    Image.fromarray(a.astype(np.uint8)).save(str(path), compress_level=PNG_COMPRESS_LEVEL)


def _write_png16_rgb(path: str | Path, a: np.ndarray) -> None:
    """(H, W, 3) uint16 RGB to a 48-bit PNG (PIL writes 16-bit greyscale only; OpenCV is BGR)."""
    import cv2

    if not cv2.imwrite(str(path), np.ascontiguousarray(a[..., ::-1]), [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESS_LEVEL]):
        raise OSError(f"{path}: could not write PNG")


def _is_png16_rgb(path: str | Path) -> bool:
    """Whether ``path`` is a PNG of 16-bit RGB(A) samples (IHDR bit depth 16, colour type 2 or 6)."""
    with open(path, "rb") as f:
        head = f.read(26)
    return head[:8] == b"\x89PNG\r\n\x1a\n" and len(head) == 26 and head[24] == 16 and head[25] in (2, 6)


def read_png(path: str | Path, as_float: bool = True) -> np.ndarray:
    """Read a PNG as (H, W) or (H, W, C); floats in [0, 1] when ``as_float`` (alpha dropped for RGBA).

    8- and 16-bit files of every colour type are read at their own depth.
    """
    from PIL import Image

    if _is_png16_rgb(path):
        import cv2

        a = np.ascontiguousarray(cv2.imread(str(path), cv2.IMREAD_UNCHANGED)[..., 2::-1])
        return a.astype(np.float32) / 65535.0 if as_float else a
    with Image.open(str(path)) as im:
        if im.mode in ("P", "LA", "RGBA", "CMYK"):
            im = im.convert("RGB")
        a = np.asarray(im)
    if not as_float:
        return a
    scale = 65535.0 if a.dtype == np.uint16 or a.max(initial=0) > 255 else 255.0
    return (a.astype(np.float32) / scale).astype(np.float32)


def read_rgb(path: str | Path) -> np.ndarray:
    """An image file (PNG, JPEG, ...) as (H, W, 3) floats in [0, 1]; grey images repeated to three channels.

    Raises ValueError with one line when the file is missing or is not an image.
    """
    from PIL import UnidentifiedImageError

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such image")
    try:
        img = read_png(p)
    except (UnidentifiedImageError, OSError, SyntaxError) as e:
        raise ValueError(f"{p}: not a readable image ({e.__class__.__name__})") from None
    return np.ascontiguousarray(img[..., :3] if img.ndim == 3 else np.repeat(img[..., None], 3, axis=-1))


def write_exr(path: str | Path, image: np.ndarray, half: bool = False) -> None:
    """Write a float (H, W) or (H, W, C) image to a ZIP-compressed scanline EXR, float32 or,
    with ``half``, half float (values beyond +-65504 clipped).

    One channel is stored as 'Y', three as 'RGB', other counts as 'C0'..'Cn'.
    """
    import OpenEXR

    a = np.asarray(image, dtype=np.float32)
    if half:
        big = float(np.finfo(np.float16).max)
        a = np.clip(np.nan_to_num(a, nan=0.0, posinf=big, neginf=-big), -big, big).astype(np.float16)
    a = np.ascontiguousarray(a)
    if a.ndim == 2:
        channels = {"Y": a}
    elif a.shape[2] == 3:
        channels = {"RGB": a}
    else:
        channels = {f"C{i}": np.ascontiguousarray(a[..., i]) for i in range(a.shape[2])}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, channels).write(str(path))


def read_exr(path: str | Path) -> np.ndarray:
    """Read an EXR written by :func:`write_exr` (or any RGB/Y EXR) as float32."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        ch = f.channels()
        if "RGB" in ch:
            return np.asarray(ch["RGB"].pixels, dtype=np.float32)
        if "RGBA" in ch:
            return np.asarray(ch["RGBA"].pixels, dtype=np.float32)[..., :3]
        if "Y" in ch:
            return np.asarray(ch["Y"].pixels, dtype=np.float32)
        names = sorted(ch, key=lambda n: (len(n), n))
        return np.stack([np.asarray(ch[n].pixels, dtype=np.float32) for n in names], axis=-1)
