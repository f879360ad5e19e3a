"""Image and SVBRDF-map metrics: PSNR, SSIM, scale-invariant basecolor, FLIP, LPIPS.

Kernels only: numpy arrays in, floats / arrays out. Images are (H, W) or (H, W, C) float
in [0, 1]; masks are (H, W) bool, True where a pixel counts. A metric over an empty mask
raises ValueError.
"""

from __future__ import annotations

import importlib.util
import os
from functools import lru_cache

import numpy as np

from mi_pipeline.io.images import linear_to_srgb

LPIPS_WEIGHTS_ENV = "MI_PIPELINE_LPIPS_WEIGHTS"
MAP_KEYS = ("basecolor", "roughness", "metallic")

# PSNR's ceiling: maps and frames are stored at 8 bits, whose rounding error (uniform over a
# step, variance step² / 12) bounds what a comparison can resolve. Flooring the MSE there keeps
# an exact view at 58.92 dB instead of infinity, so every mean over views counts every view.
QUANTIZATION_MSE = 1.0 / (12.0 * 255.0**2)
PSNR_MAX_DB = float(10.0 * np.log10(1.0 / QUANTIZATION_MSE))


def _check_pair(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """float64 copies of pred and gt, and a bool (H, W) mask (all True when None)."""
    p = np.asarray(pred, dtype=np.float64)
    g = np.asarray(gt, dtype=np.float64)
    if p.shape != g.shape or p.ndim not in (2, 3):
        raise ValueError(f"pred {p.shape} and gt {g.shape} must be the same (H, W) or (H, W, C) shape")
    m = np.ones(p.shape[:2], bool) if mask is None else np.asarray(mask, dtype=bool)
    if m.shape != p.shape[:2]:
        raise ValueError(f"mask must be {p.shape[:2]}, got {m.shape}")
    if not m.any():
        raise ValueError("mask selects no pixel")
    return p, g, m


def psnr(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray | None = None, data_range: float = 1.0) -> float:
    """Peak signal-to-noise ratio in dB over the masked pixels (all channels), at most
    ``PSNR_MAX_DB`` (the MSE is floored at 8-bit quantization noise of ``data_range``)."""
    p, g, m = _check_pair(pred, gt, mask)
    mse = max(float(np.mean((p[m] - g[m]) ** 2)), QUANTIZATION_MSE * data_range**2)
    return float(10.0 * np.log10(data_range**2 / mse))


def ssim(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Mean structural similarity (skimage, 7x7 window, data_range 1) over the masked pixels.

    The full SSIM map is computed on the whole image (channels averaged for (H, W, C)) and
    averaged over the mask. Images must be at least 7 pixels on each side.
    """
    from skimage.metrics import structural_similarity

    p, g, m = _check_pair(pred, gt, mask)
    channel_axis = 2 if p.ndim == 3 else None
    _, smap = structural_similarity(p, g, data_range=1.0, channel_axis=channel_axis, full=True)
    if smap.ndim == 3:
        smap = smap.mean(axis=2)
    return float(smap[m].mean())


def scale_invariant(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """pred scaled per channel by mean(gt) / mean(pred) over the mask, clipped to [0, 1].

    The scale-invariant basecolor of the paper: it removes the global albedo-intensity
    ambiguity. Apply it to linear values. A channel whose masked prediction mean is zero is
    left unscaled. Returns float32 of pred's shape.
    """
    p, g, m = _check_pair(pred, gt, mask)
    pm = p[m].mean(axis=0)
    gm = g[m].mean(axis=0)
    scale = np.where(pm > 1e-12, gm / np.maximum(pm, 1e-12), 1.0)
    return np.clip(p * scale, 0.0, 1.0).astype(np.float32)


def flip(
    ref: np.ndarray, test: np.ndarray, mask: np.ndarray | None = None, ppd: float = 67.0
) -> tuple[np.ndarray, float]:
    """LDR FLIP error of test against ref with the official ``flip_evaluator``.

    ref, test: (H, W, 3) or (H, W) sRGB-encoded display values in [0, 1] (one channel is
    repeated to three); ppd: pixels per degree of the viewing setup. Returns the error map
    (H, W) float32 in [0, 1] and its mean over the mask (the whole image when None).
    Identical images have no error and are not evaluated (a metal-free metallic map along
    a fly-through: a third of the flicker measurement's FLIP calls).
    """
    import flip_evaluator

    r, t, m = _check_pair(ref, test, mask)
    if np.array_equal(np.clip(r, 0, 1), np.clip(t, 0, 1)):
        return np.zeros(m.shape, np.float32), 0.0
    if r.ndim == 2:
        r, t = np.repeat(r[..., None], 3, axis=2), np.repeat(t[..., None], 3, axis=2)
    if r.shape[2] != 3:
        raise ValueError(f"FLIP needs 1 or 3 channels, got {r.shape[2]}")
    err, _, _ = flip_evaluator.evaluate(
        np.clip(r, 0, 1).astype(np.float32), np.clip(t, 0, 1).astype(np.float32), "LDR",
        inputsRGB=True, applyMagma=False, computeMeanError=True, parameters={"ppd": float(ppd)},
    )
    err = np.asarray(err, dtype=np.float32).reshape(m.shape)
    return err, float(err[m].mean())


def lpips_available() -> bool:
    """True when the ``lpips`` package imports and MI_PIPELINE_LPIPS_WEIGHTS names a file on disk."""
    path = os.environ.get(LPIPS_WEIGHTS_ENV)
    if not path or not os.path.isfile(path) or importlib.util.find_spec("lpips") is None:
        return False
    try:
        import lpips  # noqa: F401
    except Exception:
        return False
    return True


@lru_cache(maxsize=2)
def _lpips_model(weights_path: str):
    """LPIPS model whose backbone comes from a local torchvision AlexNet/VGG16 state dict."""
    import lpips
    import torch

    state = torch.load(weights_path, map_location="cpu", weights_only=True)
    if "features.0.weight" not in state:
        raise ValueError(f"{weights_path} is not a torchvision AlexNet/VGG16 state dict (no 'features.0.weight')")
    # The first conv tells the backbone apart: AlexNet 11x11, VGG 3x3.
    net = "alex" if state["features.0.weight"].shape[-1] == 11 else "vgg"
    # pnet_rand builds the backbone without downloading; its weights are loaded below.
    model = lpips.LPIPS(net=net, pretrained=True, pnet_rand=True, verbose=False)
    # lpips splits torchvision's `features` into slices that keep the original layer indices.
    slot = {name: f"slice{k}" for k in range(1, 6) for name in getattr(model.net, f"slice{k}")._modules}
    backbone = {
        f"{slot[key.split('.')[1]]}.{'.'.join(key.split('.')[1:])}": value
        for key, value in state.items()
        if key.startswith("features.") and key.split(".")[1] in slot
    }
    model.net.load_state_dict(backbone)
    return model.eval()


def lpips_distance(pred: np.ndarray, gt: np.ndarray) -> float | None:
    """LPIPS distance between (H, W, 3) or (H, W) images in [0, 1], or None when unavailable.

    Never downloads: the backbone must be on disk (see :func:`lpips_available`). None means
    "not measured", never zero.
    """
    if not lpips_available():
        return None
    import torch

    p, g, _ = _check_pair(pred, gt, None)
    if p.ndim == 2:
        p, g = np.repeat(p[..., None], 3, axis=2), np.repeat(g[..., None], 3, axis=2)
    model = _lpips_model(os.environ[LPIPS_WEIGHTS_ENV])

    def tensor(x: np.ndarray) -> torch.Tensor:
        # LPIPS expects NCHW in [-1, 1].
        return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1))).float()[None] * 2.0 - 1.0

    with torch.no_grad():
        return float(model(tensor(p), tensor(g)).item())


def map_metrics(pred: dict[str, np.ndarray], gt: dict[str, np.ndarray], mask: np.ndarray | None) -> dict[str, dict]:
    """{key: {psnr, ssim, lpips}} for the SVBRDF maps present in both dicts.

    basecolor: linear (H, W, 3); made scale-invariant against gt in linear space, then both
    are sRGB-encoded before measuring. roughness, metallic: (H, W) linear, measured as is.
    lpips is None when unavailable; it sees gt's values outside the mask, so only masked
    differences count. mask (H, W) bool or None for all pixels.
    """
    out: dict[str, dict] = {}
    for key in MAP_KEYS:
        if key not in pred or key not in gt:
            continue
        p, g = np.asarray(pred[key], np.float32), np.asarray(gt[key], np.float32)
        if key == "basecolor":
            p = linear_to_srgb(scale_invariant(p, g, mask))
            g = linear_to_srgb(g)
        # Outside the mask LPIPS sees gt in both images, so those pixels add no distance.
        m = None if mask is None else np.asarray(mask, bool).reshape(p.shape[:2] + (1,) * (p.ndim - 2))
        p_in_mask = p if m is None else np.where(m, p, g)
        out[key] = {"psnr": psnr(p, g, mask), "ssim": ssim(p, g, mask), "lpips": lpips_distance(p_in_mask, g)}
    return out


def metal_confusion(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """(2, 2) int64 pixel counts [[TN, FP], [FN, TP]] of metal (metallic >= 0.5) in the (H, W) ``gt`` (rows)
    against the (H, W) ``pred`` (columns), over the masked pixels."""
    p, g, m = _check_pair(pred, gt, mask)
    truth, said = g[m] >= 0.5, p[m] >= 0.5
    return np.array([[np.sum(~truth & ~said), np.sum(~truth & said)], [np.sum(truth & ~said), np.sum(truth & said)]],
                    np.int64)


def precision_recall_f1(confusion: np.ndarray) -> tuple[float, float, float]:
    """Precision, recall and F1 of the positive class of a (2, 2) [[TN, FP], [FN, TP]] ``confusion`` (0 where
    undefined)."""
    (_, fp), (fn, tp) = np.asarray(confusion)
    precision, recall = tp / max(tp + fp, 1), tp / max(tp + fn, 1)
    return float(precision), float(recall), float(2 * precision * recall / max(precision + recall, 1e-12))
