"""One config dataclass per stage, and :class:`RunConfig` nesting them.

These are the single source of every option: the command line (:mod:`mi_pipeline.cli`)
is generated from them by tyro, each field's docstring is its help text, and each config
checks its values when it is built (ValueError with one line naming the option).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import tyro

from mi_pipeline.atlas.bake import BlendConfig
from mi_pipeline.registry import GENERATORS, PREDICTORS, Registry
from mi_pipeline.render.relight import RelightConfig

Flat = tyro.conf.arg(name="")
"""Marks a nested config whose options appear without a prefix (``--prompt``, not ``--generate.prompt``)."""


def choices(registry: Registry) -> str:
    """The registered names as a metavar, ``{a,b,c}`` (unknown names are refused with one line on use)."""
    return "{" + ",".join(registry.names()) + "}"


def _at_least(stage: str, value: float | None, low: float, name: str) -> None:
    if value is not None and value < low:
        raise ValueError(f"{stage}: {name.replace('_', '-')} must be >= {low:g}, got {value}")


def _res(stage: str, res: tuple[int, int] | None, name: str = "res") -> None:
    if res is not None and (len(res) != 2 or min(res) < 1):
        raise ValueError(f"{stage}: {name.replace('_', '-')} must be two sizes W H >= 1, got {res}")


@dataclass(frozen=True)
class ViewsConfig:
    """Scene, cameras and G-buffers."""

    cameras: Path | None = None
    """cameras.json to use as they are (default: the 5-view schedule from the scene's first view)."""
    res: tuple[int, int] | None = None
    """Image size W H of every view (default: the given cameras' own size; 384 384 for the automatic schedule)."""
    seed: int = 0
    """Seed of the shipped scenes' procedural jitter."""
    d_lon_deg: float = 25.0
    """Longitude offset of the schedule's views around the first view's target (degrees)."""
    d_lat_deg: float = 25.0
    """Latitude offset of the schedule's views (degrees)."""

    def __post_init__(self) -> None:
        _res("views", self.res)


@dataclass(frozen=True)
class DiffusersConfig:
    """Options of the diffusers generator (Stable Diffusion 1.5 + ControlNet, local weights only)."""

    model_dir: Path | None = None
    """Stable Diffusion 1.5 folder (default: $MI_PIPELINE_MODELS/sd15)."""
    steps: int = 30
    """Denoising steps per view."""
    hyperfeatures: bool = False
    """Keep the UNet decoder features of every view (what the unet-hf predictor reads)."""
    device: str | None = None
    """Torch device (default: cuda when available, else cpu)."""

    def __post_init__(self) -> None:
        _at_least("generate", self.steps, 1, "diffusers.steps")


@dataclass(frozen=True)
class GenerateConfig:
    """Every view's image: the first from the conditions, later ones reprojected + inpainted."""

    generator: Annotated[str, tyro.conf.arg(metavar=choices(GENERATORS))] = "render"
    """Which generator makes the views (registered ones, plugins included)."""
    prompt: str = ""
    """Text prompt, e.g. "white marble floor, walnut furniture, golden vase"."""
    image_prompt: Path | None = None
    """An example image whose palette and gloss pick the materials (render) or condition IP-Adapter (diffusers)."""
    images: tuple[Path, ...] = ()
    """The images generator's images, view 00 first (at most one per view)."""
    seed: int = 0
    """Seed of materials, path-tracing noise and diffusion."""
    light: Literal["room", "envmap"] = "room"
    """Lighting preset of the render generator."""
    spp: int = 32
    """Path-tracing samples per pixel of the render generator."""
    dilate_px: int = 4
    """Pixels by which the holes left by reprojection are grown before inpainting."""
    diffusers: DiffusersConfig = field(default_factory=DiffusersConfig)
    """Options of the diffusers generator."""

    def __post_init__(self) -> None:
        GENERATORS.get(self.generator)
        _at_least("generate", self.spp, 1, "spp")
        _at_least("generate", self.dilate_px, 0, "dilate_px")


@dataclass(frozen=True)
class PredictConfig:
    """Per-view basecolor / roughness / metallic maps."""

    predictor: Annotated[str, tyro.conf.arg(metavar=choices(PREDICTORS))] = "unet-rgb"
    """Which predictor makes the maps (registered ones, plugins included)."""
    weights: Path | None = None
    """Weights file or folder (default: the predictor's shipped ones)."""
    device: str = "cpu"
    """Torch device: cpu, cuda, cuda:N."""

    def __post_init__(self) -> None:
        PREDICTORS.get(self.predictor)


@dataclass(frozen=True)
class BakeConfig:
    """Merge the per-view maps into one texture atlas."""

    backend: Literal["drjit", "meshlab"] = "drjit"
    """drjit (ours) or meshlab (MeshLab's own filter, the reference; extra 'meshlab')."""
    size: int = 2048
    """Atlas width and height in texels."""
    deptheta: float | None = None
    """meshlab: depth tolerance of its visibility test in scene units (default: 0.5% of the bbox diagonal)."""
    blend: BlendConfig = field(default_factory=BlendConfig)
    """Masked photo blending weights of the drjit backend."""

    def __post_init__(self) -> None:
        _at_least("bake", self.size, 16, "size")
        if self.deptheta is not None and not self.deptheta > 0:
            raise ValueError(f"bake: deptheta must be > 0, got {self.deptheta}")


@dataclass(frozen=True)
class EvaluateConfig:
    """Accuracy against ground truth, atlas flicker along a fly-through, relit error, report.html."""

    flicker_frames: int = 100
    """Frames of the fly-through over the baked atlas (0: no flicker measurement)."""
    flicker_res: tuple[int, int] = (256, 256)
    """Their size W H."""
    atlas_views: int = 4
    """Novel turntable views the atlas is scored from."""

    def __post_init__(self) -> None:
        _at_least("evaluate", self.flicker_frames, 0, "flicker_frames")
        if self.flicker_frames == 1:
            raise ValueError("evaluate: flicker-frames must be 0 or >= 2 (flicker compares consecutive frames)")
        _res("evaluate", self.flicker_res, "flicker_res")
        _at_least("evaluate", self.atlas_views, 1, "atlas_views")


@dataclass(frozen=True)
class RunConfig:
    """Every stage of a run; generation and prediction options need no prefix."""

    generate: Annotated[GenerateConfig, Flat] = field(default_factory=GenerateConfig)
    predict: Annotated[PredictConfig, Flat] = field(default_factory=PredictConfig)
    views: ViewsConfig = field(default_factory=ViewsConfig)
    bake: BakeConfig = field(default_factory=BakeConfig)
    relight: RelightConfig = field(default_factory=RelightConfig)
    evaluate: EvaluateConfig = field(default_factory=EvaluateConfig)

