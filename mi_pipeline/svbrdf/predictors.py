"""SVBRDF predictors behind one protocol, and the registry that builds them by name.

Every predictor maps one view — rgb (H, W, 3) sRGB in [0, 1], depth (H, W) camera z in meters
(0 = no surface), normals (H, W, 3) camera-space unit normals, mask (H, W) bool — to
basecolor (H, W, 3) linear, roughness (H, W) perceptual, metallic (H, W), float32 in [0, 1].
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch
from torch.nn import functional as F

from mi_pipeline.svbrdf.inputs import make_input, normalize_depth, split_output
from mi_pipeline.svbrdf.modelio import WEIGHTS_DIR, default_weights_path, load_model
from mi_pipeline.svbrdf.unet import decode_output

NAMES = ("unet-rgb", "unet-rgb-nogeom", "unet-hf", "genpercept", "oracle", "baseline")
MAPS = ("basecolor", "roughness", "metallic")
Maps = dict[str, np.ndarray]


@runtime_checkable
class Predictor(Protocol):
    """One view in, SVBRDF maps out (shapes in the module docstring)."""

    name: str

    def predict(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        normals: np.ndarray,
        mask: np.ndarray,
        *,
        gt: Maps | None = None,
        hyperfeatures: list[Any] | None = None,
    ) -> Maps:
        """Return {"basecolor": (H, W, 3), "roughness": (H, W), "metallic": (H, W)} float32.

        ``gt`` (same keys and shapes) is used by the oracle only; ``hyperfeatures`` (list of
        (C_i, H_i, W_i) or (1, C_i, H_i, W_i) arrays / tensors) by unet-hf only.
        """
        ...


def pad_to_multiple(x: torch.Tensor, multiple: int) -> torch.Tensor:
    """Replicate-pad (B, C, H, W) at the bottom and right up to multiples of ``multiple``."""
    ph, pw = (-x.shape[-2]) % multiple, (-x.shape[-1]) % multiple
    return F.pad(x, (0, pw, 0, ph), mode="replicate") if ph or pw else x


def _maps(raw: torch.Tensor, h: int, w: int) -> Maps:
    """Raw (1, 5, H', W') network output -> maps of the unpadded (h, w) view."""
    return split_output(decode_output(raw)[0, :, :h, :w].float().cpu().numpy())


def _check_view(rgb: np.ndarray, depth: np.ndarray | None, normals: np.ndarray | None, mask: np.ndarray | None) -> None:
    h, w = np.shape(rgb)[:2]
    if np.ndim(rgb) != 3 or np.shape(rgb)[2] != 3:
        raise ValueError(f"rgb must be (H, W, 3), got {np.shape(rgb)}")
    for name, a, shape in (("depth", depth, (h, w)), ("normals", normals, (h, w, 3)), ("mask", mask, (h, w))):
        if a is not None and np.shape(a) != shape:
            raise ValueError(f"{name} must be {shape} like rgb, got {np.shape(a)}")


class UNetPredictor:
    """unet-rgb, unet-rgb-nogeom and unet-hf: a trained UNet from a safetensors file."""

    def __init__(self, name: str, weights: str | Path | None = None, device: str = "cpu") -> None:
        self.name = name
        self.device = torch.device(device)
        self.weights = Path(weights) if weights is not None else default_weights_path(name)
        self.model, self.metadata = load_model(self.weights, name)
        self.model.to(self.device)
        if self.device.type == "cpu":
            self.model.to(memory_format=torch.channels_last)  # faster oneDNN convolutions

    @torch.inference_mode()
    def predict(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        normals: np.ndarray,
        mask: np.ndarray,
        *,
        gt: Maps | None = None,
        hyperfeatures: list[Any] | None = None,
    ) -> Maps:
        _check_view(rgb, depth, normals, mask)
        h, w = np.shape(rgb)[:2]
        x = torch.from_numpy(make_input(rgb, depth, normals, self.name, mask))[None].to(self.device)
        x = pad_to_multiple(x, self.model.multiple)
        if self.device.type == "cpu":
            x = x.contiguous(memory_format=torch.channels_last)
        if self.name == "unet-hf":
            if hyperfeatures is None:
                raise ValueError("unet-hf needs the diffusion hyperfeatures of this view (hyperfeatures=[...])")
            feats = [torch.as_tensor(np.asarray(f) if not torch.is_tensor(f) else f) for f in hyperfeatures]
            feats = [(f[None] if f.ndim == 3 else f).float().to(self.device) for f in feats]
            raw = self.model(x, feats)
        else:
            raw = self.model(x)
        return _maps(raw, h, w)


class GenPerceptPredictor:
    """genpercept: single-step diffusion, from a local weights folder (see svbrdf/genpercept.py)."""

    name = "genpercept"

    def __init__(self, weights: str | Path | None = None, device: str = "cpu") -> None:
        from mi_pipeline.svbrdf.genpercept import load_genpercept

        self.device = torch.device(device)
        self.model = load_genpercept(weights if weights is not None else WEIGHTS_DIR / "genpercept", device)

    @torch.inference_mode()
    def predict(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        normals: np.ndarray,
        mask: np.ndarray,
        *,
        gt: Maps | None = None,
        hyperfeatures: list[Any] | None = None,
    ) -> Maps:
        from mi_pipeline.svbrdf.genpercept import geometry_input

        _check_view(rgb, depth, normals, mask)
        h, w = np.shape(rgb)[:2]
        x = torch.from_numpy(make_input(rgb, None, None, "unet-rgb-nogeom"))[None].to(self.device)
        geo = None
        if self.model.head.geometry:
            d = torch.from_numpy(normalize_depth(depth, mask))[None, None]
            n = torch.from_numpy(np.asarray(normals, np.float32).transpose(2, 0, 1).copy())[None]
            m = torch.from_numpy(np.asarray(mask, bool))[None, None]
            geo = pad_to_multiple(geometry_input(d, n, m).to(self.device), self.model.multiple)
        raw = self.model(pad_to_multiple(x, self.model.multiple), geo)
        return _maps(raw, h, w)


class OraclePredictor:
    """oracle: returns the ground-truth maps given as ``gt`` (isolates the later stages)."""

    name = "oracle"

    def predict(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        normals: np.ndarray,
        mask: np.ndarray,
        *,
        gt: Maps | None = None,
        hyperfeatures: list[Any] | None = None,
    ) -> Maps:
        if gt is None or any(k not in gt for k in MAPS):
            raise ValueError("the oracle predictor needs ground-truth basecolor, roughness and metallic (gt=...)")
        return {k: np.array(gt[k], dtype=np.float32) for k in MAPS}


class BaselinePredictor:
    """baseline: the classical training-free estimate of svbrdf/baseline.py."""

    name = "baseline"

    def predict(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        normals: np.ndarray,
        mask: np.ndarray,
        *,
        gt: Maps | None = None,
        hyperfeatures: list[Any] | None = None,
    ) -> Maps:
        from mi_pipeline.svbrdf.baseline import estimate

        _check_view(rgb, depth, normals, mask)
        return estimate(rgb, mask)


def get_predictor(name: str, weights: str | None = None, device: str = "cpu") -> Predictor:
    """Build the predictor called ``name`` (one of NAMES); ``weights`` overrides the shipped file/folder."""
    if name in ("unet-rgb", "unet-rgb-nogeom", "unet-hf"):
        return UNetPredictor(name, weights, device)
    if name == "genpercept":
        return GenPerceptPredictor(weights, device)
    if name == "oracle":
        return OraclePredictor()
    if name == "baseline":
        return BaselinePredictor()
    raise ValueError(f"unknown predictor {name!r}; choose one of: {', '.join(NAMES)}")
