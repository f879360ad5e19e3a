"""Frames to an mp4 (ffmpeg from imageio-ffmpeg) or, when that fails, an animated GIF."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mi_pipeline.io.images import to_uint8


def write_video(path: str | Path, frames: list[np.ndarray], fps: int = 8) -> Path:
    """Write (H, W, 3) frames in [0, 1]; returns the path written (.mp4, or .gif as fallback)."""
    import imageio.v3 as iio

    p = Path(path)
    data = np.stack([to_uint8(f) for f in frames])
    try:
        iio.imwrite(p.with_suffix(".mp4"), data, fps=fps, codec="libx264")
        return p.with_suffix(".mp4")
    except Exception:
        iio.imwrite(p.with_suffix(".gif"), data, duration=1000 / fps, loop=0)
        return p.with_suffix(".gif")
