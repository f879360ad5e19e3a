"""SVBRDF predictors behind one protocol, registered by name in :data:`~mi_pipeline.registry.PREDICTORS`.

Every predictor maps one :class:`ViewInput` to basecolor (H, W, 3) linear, roughness (H, W)
perceptual, metallic (H, W), float32 in [0, 1]. A new predictor is one class in this file
(or in a plugin package) decorated with ``@PREDICTORS.register(NAME, inputs=...)``, built as
``cls(name=..., weights=..., device=...)``, or by ``cls.from_config(cfg)`` when it defines
that classmethod (it then reads its own options of :class:`~mi_pipeline.configs.PredictConfig`).
A predictor may define ``check(cameras)``: it is called before the predict stage starts and
raises ValueError (one line) when the views cannot be predicted.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
import torch
from torch.nn import functional as F

from mi_pipeline.materials.vocab import PART_CATEGORIES
from mi_pipeline.registry import PREDICTORS

if TYPE_CHECKING:
    from mi_pipeline.camera import Camera
    from mi_pipeline.configs import PredictConfig
from mi_pipeline.svbrdf.calibration import apply_curves, curves_from_json
from mi_pipeline.svbrdf.deshade import SHADING_SIGMA, flatten_part_shading
from mi_pipeline.svbrdf.inputs import make_input, normalize_depth, split_output
from mi_pipeline.svbrdf.modelio import WEIGHTS_DIR, load_model
from mi_pipeline.svbrdf.partmetal import PartMetalHead, metal_basecolor, metal_inputs, part_features
from mi_pipeline.svbrdf.partroughness import PartRoughnessHead, roughness_inputs
from mi_pipeline.svbrdf.unet import decode_output

MAPS = ("basecolor", "roughness", "metallic")
Maps = dict[str, np.ndarray]


@dataclass(frozen=True)
class ViewInput:
    """What a predictor may read of one view (it uses what its registry entry's ``inputs`` name).

    Attributes:
        rgb: (H, W, 3) sRGB-encoded image in [0, 1].
        depth: (H, W) camera-space z in meters, 0 where no surface.
        normals: (H, W, 3) camera-space unit normals (+x left, +y up, +z forward).
        mask: (H, W) bool, pixels that hit the scene.
        gt: ground-truth maps (same keys and shapes as the output), for the oracle.
        hyperfeatures: diffusion decoder features, (C_i, H_i, W_i) or (1, C_i, H_i, W_i) arrays
            or tensors, for unet-hf.
        name: the view's name (a run's camera name, a benchmark frame's ``<scene>-<frame>``).
        parts: (H, W) int part ids of the scene's object structure, 0 where no surface (None: unknown).
        categories: the part category of each part id (``categories[id - 1]``, one of
            :data:`~mi_pipeline.materials.vocab.PART_CATEGORIES`), None: unknown.
    """

    rgb: np.ndarray
    depth: np.ndarray
    normals: np.ndarray
    mask: np.ndarray
    gt: Maps | None = None
    hyperfeatures: list[Any] | None = None
    name: str = ""
    parts: np.ndarray | None = None
    categories: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        h, w = np.shape(self.rgb)[:2]
        if np.ndim(self.rgb) != 3 or np.shape(self.rgb)[2] != 3:
            raise ValueError(f"rgb must be (H, W, 3), got {np.shape(self.rgb)}")
        shapes = {"depth": (h, w), "normals": (h, w, 3), "mask": (h, w)} | ({} if self.parts is None else {"parts": (h, w)})
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"{name} must be {shape} like rgb, got {np.shape(getattr(self, name))}")
        if self.categories is not None:
            if self.parts is None or np.max(self.parts, initial=0) > len(self.categories):
                raise ValueError(f"categories must name a category for every part id, got {len(self.categories)}")
            unknown = sorted(set(self.categories) - set(PART_CATEGORIES))
            if unknown:
                raise ValueError(f"unknown part categories {', '.join(unknown)}; known: {', '.join(PART_CATEGORIES)}")


@runtime_checkable
class Predictor(Protocol):
    """One view in, SVBRDF maps out (shapes in the module docstring)."""

    name: str

    def predict(self, view: ViewInput) -> Maps:
        """Return {"basecolor": (H, W, 3), "roughness": (H, W), "metallic": (H, W)} float32."""
        ...


def pad_to_multiple(x: torch.Tensor, multiple: int) -> torch.Tensor:
    """Replicate-pad (B, C, H, W) at the bottom and right up to multiples of ``multiple``."""
    ph, pw = (-x.shape[-2]) % multiple, (-x.shape[-1]) % multiple
    return F.pad(x, (0, pw, 0, ph), mode="replicate") if ph or pw else x


def _maps(raw: torch.Tensor, h: int, w: int) -> Maps:
    """Raw (1, 5, H', W') network output -> maps of the unpadded (h, w) view."""
    return split_output(decode_output(raw)[0, :, :h, :w].float().cpu().numpy())


# Decorators apply bottom-up: unet-rgb registers first.
@PREDICTORS.register("unet-hf", inputs=("rgb", "depth", "normals", "hyperfeatures"), weights="unet-hf-lite.safetensors",
                     summary="grayscale + geometry + diffusion hyperfeatures (needs the diffusers generator)")
@PREDICTORS.register("unet-rgb-nogeom", inputs=("rgb",), weights="unet-rgb-nogeom-lite.safetensors",
                     summary="UNet-RGB from the image alone")
@PREDICTORS.register("unet-rgb", inputs=("rgb", "depth", "normals"), weights="unet-rgb-lite.safetensors",
                     summary="the paper's UNet-RGB: image + depth + normals (trained here, shipped)")
class UNetPredictor:
    """unet-rgb, unet-rgb-nogeom and unet-hf: a trained UNet from a safetensors file."""

    def __init__(self, name: str = "unet-rgb", weights: str | Path | None = None, device: str = "cpu",
                 calibrated: bool = True) -> None:
        """``calibrated``: re-map roughness and metallic through the curves the weights file carries
        (svbrdf/calibration.py) and, on views whose parts have categories, call metal per part by
        its head (svbrdf/partmetal.py), give each part one roughness by its head
        (svbrdf/partroughness.py) and, on views with parts, take the slow shading out of each part's
        basecolor (svbrdf/deshade.py) and give the parts called metal a metal's basecolor
        (:func:`~mi_pipeline.svbrdf.partmetal.metal_basecolor`); False gives the network's raw maps."""
        self.name = name
        self.calibrated = calibrated
        self.device = torch.device(device)
        self.weights = Path(weights) if weights is not None else default_weights(name)
        self.model, self.metadata = load_model(self.weights, name)
        self.curves = curves_from_json(self.metadata.get("calibration")) if calibrated else {}
        metal, rough = (self.metadata.get(k) if calibrated else None for k in ("part_metal", "part_roughness"))
        self.part_metal = PartMetalHead.from_json(metal) if metal else None
        self.part_roughness = PartRoughnessHead.from_json(rough) if rough else None
        self.model.to(self.device)
        if self.device.type == "cpu":
            self.model.to(memory_format=torch.channels_last)  # faster oneDNN convolutions

    def predict(self, view: ViewInput) -> Maps:
        return self.maps(view, self.raw(view))

    def maps(self, view: ViewInput, raw: np.ndarray) -> Maps:
        """The maps of ``view`` from its (5, H, W) :meth:`raw` outputs: decoded, then calibrated (see :meth:`__init__`)."""
        maps = apply_curves(_maps(torch.from_numpy(raw[None]), *raw.shape[1:]), self.curves)
        if (self.part_metal is not None or self.part_roughness is not None) and view.categories is not None:
            ids, features, _ = part_features(view.rgb, view.normals, view.parts, raw)
            if self.part_metal is not None:
                inputs = metal_inputs(features, ids, view.categories)
                maps["metallic"] = self.part_metal.apply(maps["metallic"], view.parts, ids, inputs)
            if self.part_roughness is not None:
                inputs = roughness_inputs(maps["roughness"], view.parts, ids, features, view.categories)
                maps["roughness"] = self.part_roughness.apply(maps["roughness"], view.parts, ids, inputs)
        if self.calibrated and view.parts is not None:
            basecolor = flatten_part_shading(maps["basecolor"], view.parts, SHADING_SIGMA)
            maps["basecolor"] = metal_basecolor(basecolor, maps["metallic"], view.parts)
        return maps

    @torch.inference_mode()
    def raw(self, view: ViewInput) -> np.ndarray:
        """(5, H, W) float32 raw network outputs of ``view`` (basecolor, roughness, metallic before decoding)."""
        h, w = np.shape(view.rgb)[:2]
        x = torch.from_numpy(make_input(view.rgb, view.depth, view.normals, self.name, view.mask))[None].to(self.device)
        x = pad_to_multiple(x, self.model.multiple)
        if self.device.type == "cpu":
            x = x.contiguous(memory_format=torch.channels_last)
        if self.name == "unet-hf":
            if view.hyperfeatures is None:
                raise ValueError("unet-hf needs the diffusion hyperfeatures of this view (hyperfeatures=[...])")
            feats = [torch.as_tensor(np.asarray(f) if not torch.is_tensor(f) else f) for f in view.hyperfeatures]
            feats = [(f[None] if f.ndim == 3 else f).float().to(self.device) for f in feats]
            raw = self.model(x, feats)
        else:
            raw = self.model(x)
        return raw[0, :, :h, :w].float().cpu().numpy()


@PREDICTORS.register("genpercept", inputs=("rgb", "depth", "normals"), weights="genpercept", extra="diffusion")
class GenPerceptPredictor:
    """genpercept: single-step diffusion, from a local weights folder (see svbrdf/genpercept.py)."""

    def __init__(self, name: str = "genpercept", weights: str | Path | None = None, device: str = "cpu") -> None:
        from mi_pipeline.svbrdf.genpercept import load_genpercept

        self.name = name
        self.device = torch.device(device)
        self.model = load_genpercept(weights if weights is not None else default_weights(name), device)

    @torch.inference_mode()
    def predict(self, view: ViewInput) -> Maps:
        from mi_pipeline.svbrdf.genpercept import geometry_input

        h, w = np.shape(view.rgb)[:2]
        x = torch.from_numpy(make_input(view.rgb, None, None, "unet-rgb-nogeom"))[None].to(self.device)
        geo = None
        if self.model.head.geometry:
            d = torch.from_numpy(normalize_depth(view.depth, view.mask))[None, None]
            n = torch.from_numpy(np.asarray(view.normals, np.float32).transpose(2, 0, 1).copy())[None]
            m = torch.from_numpy(np.asarray(view.mask, bool))[None, None]
            geo = pad_to_multiple(geometry_input(d, n, m).to(self.device), self.model.multiple)
        raw = self.model(pad_to_multiple(x, self.model.multiple), geo)
        return _maps(raw, h, w)


@PREDICTORS.register("oracle", inputs=("gt",))
class OraclePredictor:
    """oracle: the ground-truth maps themselves (isolates the later stages)."""

    def __init__(self, name: str = "oracle", weights: str | Path | None = None, device: str = "cpu") -> None:
        self.name = name

    def predict(self, view: ViewInput) -> Maps:
        if view.gt is None or any(k not in view.gt for k in MAPS):
            raise ValueError("the oracle predictor needs ground-truth basecolor, roughness and metallic (gt=...)")
        return {k: np.array(view.gt[k], dtype=np.float32) for k in MAPS}


@PREDICTORS.register("baseline", inputs=("rgb",))
class BaselinePredictor:
    """baseline: a classical, training-free (retinex-style) estimate from the image."""

    def __init__(self, name: str = "baseline", weights: str | Path | None = None, device: str = "cpu") -> None:
        self.name = name

    def predict(self, view: ViewInput) -> Maps:
        from mi_pipeline.svbrdf.baseline import estimate

        return estimate(view.rgb, view.mask)


@PREDICTORS.register("maps", summary="maps made by any outside tool, read from --maps DIR (see io/exchange.py)")
class MapsPredictor:
    """maps: per-view maps made elsewhere, DIR/<view>/{basecolor,roughness,metallic}.{png,exr} (layout in io/exchange.py)."""

    def __init__(self, folder: str | Path, name: str = "maps") -> None:
        self.name, self.folder = name, Path(folder)

    @classmethod
    def from_config(cls, cfg: PredictConfig) -> MapsPredictor:
        return cls(cfg.maps, cfg.predictor)

    def check(self, cameras: list[Camera]) -> None:
        """Raise ValueError naming every problem (missing view or map, wrong size, out of range) on one line."""
        from mi_pipeline.io.exchange import read_view_maps

        problems = [p for c in cameras for p in read_view_maps(self.folder, c.name, c.height, c.width)[1]]
        if problems:
            raise ValueError(f"--maps {self.folder}: {len(problems)} problem(s): " + "; ".join(problems))

    def predict(self, view: ViewInput) -> Maps:
        from mi_pipeline.io.exchange import read_view_maps

        h, w = np.shape(view.rgb)[:2]
        maps, problems = read_view_maps(self.folder, view.name, h, w)
        if problems:
            raise ValueError(f"--maps {self.folder}: " + "; ".join(problems))
        return maps


def build_predictor(cfg: PredictConfig) -> Predictor:
    """The predictor ``cfg`` names, built with its options (ValueError for an unavailable device)."""
    entry = PREDICTORS.get(cfg.predictor)
    check_device(cfg.device)
    if hasattr(entry.cls, "from_config"):
        return entry.cls.from_config(cfg)
    return entry.cls(name=cfg.predictor, weights=cfg.weights, device=cfg.device)


def default_weights(name: str) -> Path | None:
    """The weights file or folder predictor ``name`` reads when none is given (None: it needs none).

    It is ``svbrdf/weights/<entry.weights>``, unless the class names another place with a
    ``default_weights()`` static method.
    """
    entry = PREDICTORS.get(name)
    if hasattr(entry.cls, "default_weights"):
        return entry.cls.default_weights()
    return WEIGHTS_DIR / entry.weights if entry.weights else None


def get_predictor(name: str, weights: str | Path | None = None, device: str = "cpu", **options: Any) -> Predictor:
    """Build the registered predictor ``name``; ``weights`` overrides its default file or folder.

    ``options`` are further :class:`~mi_pipeline.configs.PredictConfig` fields (``maps=DIR``, ``marigold=...``).
    Raises ValueError for an unknown name or a torch device that is not available here.
    """
    from mi_pipeline.configs import PredictConfig

    return build_predictor(PredictConfig(predictor=name, weights=weights, device=device, **options))


def check_device(device: str) -> None:
    """Raise ValueError with one line when ``device`` is not a torch device this machine has."""
    try:
        dev = torch.device(device)
    except RuntimeError:
        raise ValueError(f"{device!r} is not a torch device (e.g. cpu, cuda, cuda:1)") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {device!r} requested, but this torch build sees no CUDA GPU (use --device cpu)")
    if dev.type == "mps" and not torch.backends.mps.is_available():
        raise ValueError(f"device {device!r} requested, but MPS is not available here")
