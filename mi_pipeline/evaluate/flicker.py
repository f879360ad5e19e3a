"""Stop-the-Pop temporal flicker of per-view SVBRDF maps, warped with exact depth and cameras.

For every pair of successive frames (t, t + 1) of a fly-through, frame t is warped into
frame t + 1 with the pixel-exact depth maps and cameras (:func:`mi_pipeline.reproject.reproject`,
depth-tested, in linear space), and the official FLIP (LDR, sRGB display values) is
measured between the warped frame t and frame t + 1 over the pixels that both frames see,
minus an image border. Unlike Stop-the-Pop's script (RAFT optical flow), nothing is
subtracted afterwards (no per-pixel minimum across methods): a score is absolute, and a
perfectly consistent sequence scores close to 0.

The warp interpolates with Catmull-Rom cubics and drops pixels whose 4 x 4 source footprint
crosses a depth edge (``interpolation="cubic"`` of the reprojection). FLIP sees differences
of a few 1e-4, which bilinear resampling of texture detail exceeds. On the bedroom's GT maps
(100 frames at 256²; ``bench/flicker.py --predictor oracle``), mean FLIP of basecolor / roughness:

- anti-aliased frames (:func:`mi_pipeline.render.film.gaussian_film` of 4 x 4 samples per
  pixel): cubic 0.0039 / 0.0041, bilinear 0.0125 / 0.0114 (``--interpolation bilinear``);
- frames looked up at one point per pixel (``--gt-supersample 1``): cubic 0.0179 / 0.0223.
  Their aliasing moves with the camera: it is real shimmer, and this measure reports it.

Display values: ``basecolor`` is linear and is sRGB-encoded; every other map (roughness,
metallic) is shown as is, as gray.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mi_pipeline.camera import Camera
from mi_pipeline.evaluate.metrics import flip
from mi_pipeline.io.images import linear_to_srgb
from mi_pipeline.reproject import reproject

# Line colours of the plots (matplotlib's tab10).
_COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
            (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]


@dataclass
class FlickerResult:
    """Flicker of a sequence of N frames.

    The paper's consistency table reports, per map, the mean (or the sum over scenes) of
    the per-pair values.

    Attributes:
        per_map: {map: {"per_frame": (N - 1,) float64 masked mean FLIP of pair (t, t + 1),
            "mean": mean over pairs, "sum": sum over pairs}}.
        timings: seconds spent {"warp": ..., "flip": ...} (the rest is bookkeeping).
    """

    per_map: dict[str, dict]
    timings: dict[str, float] = field(default_factory=dict)


def display(key: str, value: np.ndarray) -> np.ndarray:
    """Display values in [0, 1] of map ``key``: sRGB-encoded basecolor, other maps as is."""
    return linear_to_srgb(value) if key == "basecolor" else np.clip(np.asarray(value, np.float32), 0.0, 1.0)


def pair_mask(known: np.ndarray, depth: np.ndarray, border_px: int) -> np.ndarray:
    """(H, W) bool pixels that count: warped (``known``), covered (``depth`` > 0), off the border."""
    mask = np.asarray(known, bool) & (np.asarray(depth) > 0)
    if border_px > 0:
        inner = np.zeros_like(mask)
        inner[border_px:-border_px, border_px:-border_px] = True
        mask &= inner
    return mask


def _stack(frame: Mapping[str, np.ndarray], keys: Sequence[str]) -> np.ndarray:
    """(H, W, C) float32 of the maps ``keys`` concatenated along channels ((H, W) maps give 1)."""
    return np.concatenate([np.atleast_3d(np.asarray(frame[k], np.float32)) for k in keys], axis=2)


class FlickerAccumulator:
    """Streaming :func:`flicker`: add frames one at a time, only the previous one is kept.

    Args:
        border_px: image border (pixels on each side of frame t + 1) left out of every pair.
        ppd: FLIP's pixels per degree.
        interpolation: the warp's, ``"cubic"`` or ``"bilinear"`` (for comparison only).
    """

    def __init__(self, border_px: int = 8, ppd: float = 67.0, interpolation: str = "cubic") -> None:
        self.border_px, self.ppd, self.interpolation = int(border_px), float(ppd), interpolation
        self.keys: list[str] = []
        self.values: dict[str, list[float]] = {}
        self.timings = {"warp": 0.0, "flip": 0.0}
        self._prev: tuple[np.ndarray, Camera, np.ndarray] | None = None

    def add(self, frame: Mapping[str, np.ndarray], camera: Camera, depth: np.ndarray) -> None:
        """Append frame t + 1 and score the pair (t, t + 1); the first frame only starts the sequence.

        frame: {map: (H, W, 3) linear basecolor or (H, W) map in [0, 1]}, the same keys in every
        frame; camera: its camera; depth: (H, W) camera-space z in meters, 0 = no surface.
        Raises ValueError when the keys change or the pair shares no pixel inside the border.
        """
        if self._prev is None:
            self.keys = list(frame)
            self.values = {k: [] for k in self.keys}
        elif set(frame) != set(self.keys):
            raise ValueError(f"flicker: frame maps {list(frame)} differ from the first frame's {self.keys}")
        stacked = _stack(frame, self.keys)
        if self._prev is not None:
            self._score(frame, camera, depth)
        self._prev = (stacked, camera, np.asarray(depth))

    def _score(self, frame: Mapping[str, np.ndarray], camera: Camera, depth: np.ndarray) -> None:
        """FLIP of the warped previous frame against ``frame``, per map."""
        prev, prev_cam, prev_depth = self._prev
        t0 = time.perf_counter()
        # All maps travel in one multi-channel warp; "first" with a single source = plain depth-tested warp.
        warp = reproject(camera, depth, [(prev_cam, prev, prev_depth)], weighting="first",
                         interpolation=self.interpolation)
        mask = pair_mask(warp.known, depth, self.border_px)
        t1 = time.perf_counter()
        self.timings["warp"] += t1 - t0
        if not mask.any():
            raise ValueError(f"flicker: frame pair {len(self.values[self.keys[0]])} shares no visible pixel inside the border; the cameras move too far between frames (use more frames)")
        start = 0
        for k in self.keys:
            ref = display(k, frame[k])
            c = 1 if ref.ndim == 2 else ref.shape[2]
            warped = warp.image[..., start:start + c]
            start += c
            test = display(k, warped[..., 0] if ref.ndim == 2 else warped)
            # Outside the mask the test image takes the reference's values, so unknown and border
            # pixels add no difference, not even through FLIP's spatial filters.
            m = mask if ref.ndim == 2 else mask[..., None]
            self.values[k].append(flip(ref, np.where(m, test, ref), mask, self.ppd)[1])
        self.timings["flip"] += time.perf_counter() - t1

    def result(self) -> FlickerResult:
        """The scores of the pairs added so far (needs at least 2 frames)."""
        if not self.values or not self.values[self.keys[0]]:
            raise ValueError("flicker needs at least 2 frames")
        per_map = {}
        for k, v in self.values.items():
            a = np.asarray(v, dtype=np.float64)
            per_map[k] = {"per_frame": a, "mean": float(a.mean()), "sum": float(a.sum())}
        return FlickerResult(per_map, dict(self.timings))


def flicker(
    frames: Sequence[Mapping[str, np.ndarray]],
    cameras: Sequence[Camera],
    depths: Sequence[np.ndarray],
    border_px: int = 8,
    ppd: float = 67.0,
    interpolation: str = "cubic",
) -> FlickerResult:
    """Flicker of ``frames`` along a camera path (Stop-the-Pop, exact warping).

    Args:
        frames: N dicts {map: (H, W, 3) linear basecolor or (H, W) map in [0, 1]}, the same
            keys in every frame.
        cameras: the N cameras of the frames.
        depths: N (H, W) camera-space z in meters, 0 = no surface.
        border_px: image border (pixels on each side of frame t + 1) left out of every pair.
        ppd: FLIP's pixels per degree.
        interpolation: the warp's, ``"cubic"`` or ``"bilinear"`` (for comparison only).
    Returns:
        :class:`FlickerResult` with N - 1 values per map.
    Raises:
        ValueError: fewer than 2 frames, mismatched lengths, or a pair with no common pixel.
    """
    n = len(frames)
    if n < 2 or len(cameras) != n or len(depths) != n:
        raise ValueError(f"flicker needs >= 2 frames with one camera and depth each, got {n}, {len(cameras)}, {len(depths)}")
    acc = FlickerAccumulator(border_px, ppd, interpolation)
    for frame, cam, depth in zip(frames, cameras, depths):
        acc.add(frame, cam, depth)
    return acc.result()


def plot_curves(curves: Mapping[str, np.ndarray], path: str | Path, title: str = "",
                size: tuple[int, int] = (720, 360)) -> Path:
    """Write a PNG line plot of named curves over frame pairs (numpy + PIL, no matplotlib).

    curves: {label: (T,) values}; the y axis runs from 0 to the largest value.
    """
    from PIL import Image, ImageDraw

    w, h = size
    left, right, top, bottom = 60, 150, 30, 40
    img = Image.new("RGB", (w, h), "white")
    draw = ImageDraw.Draw(img)
    pw, ph = w - left - right, h - top - bottom
    arrays = [np.asarray(v, float) for v in curves.values()]
    ymax = max([float(np.nanmax(v)) for v in arrays if v.size] + [1e-6]) * 1.05
    tmax = max([v.size - 1 for v in arrays] + [1])
    # Axes, y ticks (5 steps) and x ticks (about 5).
    draw.rectangle([left, top, left + pw, top + ph], outline="black")
    for i in range(6):
        y = top + ph - ph * i / 5
        draw.line([left - 4, y, left, y], fill="black")
        draw.text((4, y - 6), f"{ymax * i / 5:.3f}", fill="black")
    step = max(1, int(np.ceil(tmax / 5)))
    for t in range(0, tmax + 1, step):
        x = left + pw * t / tmax
        draw.line([x, top + ph, x, top + ph + 4], fill="black")
        draw.text((x - 6, top + ph + 8), str(t), fill="black")
    draw.text((left + pw / 2 - 30, h - 16), "frame pair t", fill="black")
    draw.text((left, 8), title or "FLIP flicker", fill="black")
    for i, (label, v) in enumerate(zip(curves, arrays)):
        colour = _COLOURS[i % len(_COLOURS)]
        pts = [(left + pw * t / tmax, top + ph - ph * float(y) / ymax) for t, y in enumerate(v)]
        if len(pts) > 1:
            draw.line(pts, fill=colour, width=2)
        ly = top + 16 * i
        draw.line([left + pw + 10, ly + 6, left + pw + 30, ly + 6], fill=colour, width=3)
        draw.text((left + pw + 36, ly), label, fill="black")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    img.save(path)
    return path


def plot_flicker(result: FlickerResult, path: str | Path, title: str = "") -> Path:
    """Write a PNG plot of ``result``'s per-frame flicker, one line per map."""
    return plot_curves({k: v["per_frame"] for k, v in result.per_map.items()}, path, title)
