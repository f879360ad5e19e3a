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
from mi_pipeline.render import pathtrace
from mi_pipeline.render.relight import RelightConfig

Schedule = Literal["auto", "paper", "room"]  # the views' schedules (ViewsConfig.schedule)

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
    """cameras.json to use as they are (the run's frame), or a nerfstudio transforms.json whose frames, in the scene file's frame, are the scene's cameras (default: the file's cameras, else the schedule from the scene's first view)."""
    res: tuple[int, int] | None = None
    """Image size W H of every view (default: the given cameras' own size; 384 384 for the automatic schedule)."""
    seed: int = 0
    """Seed of the shipped scenes' procedural jitter."""
    schedule: Schedule = "auto"
    """Views of a scene with fewer than 5 cameras, from its first view. paper: four more orbiting its target; room: room-views - 1 more standing about the room, each seeing the most surface the views before it did not; auto: room for a room file (closed or open above), paper for an object and the shipped scenes."""
    room_views: int = 5
    """Views of the room schedule, the first view included."""
    d_lon_deg: float = 25.0
    """Longitude offset of the paper schedule's views around the first view's target (degrees)."""
    d_lat_deg: float = 25.0
    """Latitude offset of the paper schedule's views (degrees)."""
    uv: Literal["keep", "xatlas"] = "keep"
    """keep: a file's UV layout when its charts form one non-overlapping layout in [0, 1]² (per-part layouts are repacked); xatlas: always unwrap."""
    up: Literal["auto", "y", "z"] = "auto"
    """The file's up axis (z: Blender / 3ds Max exports, turned to Y up; auto: z when its parts named floor or ceiling face Z, or its furniture rests along Z)."""
    scale: float | None = None
    """Meters per file unit (default: detect centimetres or millimetres from a room-scale extent; 1 keeps the file's units)."""

    def __post_init__(self) -> None:
        _res("views", self.res)
        _at_least("views", self.room_views, 2, "room_views")
        if self.scale is not None and not self.scale > 0:
            raise ValueError(f"views: scale must be > 0, got {self.scale}")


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
    spp: int = pathtrace.SPP
    """Path-tracing samples per pixel of the render generator."""
    denoise: bool = True
    """Denoise the render generator's views with OIDN (rgb.png; rgb_hdr.exr stays raw). False: the raw render."""
    dilate_px: int = 4
    """Pixels by which the holes left by reprojection are grown before inpainting."""
    diffusers: DiffusersConfig = field(default_factory=DiffusersConfig)
    """Options of the diffusers generator."""

    def __post_init__(self) -> None:
        GENERATORS.get(self.generator)
        _at_least("generate", self.spp, 1, "spp")
        _at_least("generate", self.dilate_px, 0, "dilate_px")


@dataclass(frozen=True)
class MarigoldConfig:
    """Options of the marigold-iid predictor (Marigold intrinsic decomposition, appearance model)."""

    ensemble_size: int = 1
    """Predictions per view, median-ensembled (Marigold's own ensembling)."""
    steps: int | None = None
    """Denoising steps per prediction (default: the model's own default_denoising_steps)."""
    processing_res: int | None = None
    """Longer image side the model runs at, a multiple of 8 (default: the model's own; 0: the view's size)."""
    seed: int = 0
    """Seed of the initial noise."""

    def __post_init__(self) -> None:
        _at_least("predict", self.ensemble_size, 1, "marigold.ensemble_size")
        _at_least("predict", self.steps, 1, "marigold.steps")
        if self.processing_res is not None and (self.processing_res < 0 or self.processing_res % 8):
            raise ValueError(f"predict: marigold.processing-res must be 0 or a positive multiple of 8, got {self.processing_res}")


@dataclass(frozen=True)
class PredictConfig:
    """Per-view basecolor / roughness / metallic maps."""

    predictor: Annotated[str, tyro.conf.arg(metavar=choices(PREDICTORS))] = "unet-rgb"
    """Which predictor makes the maps (registered ones, plugins included)."""
    weights: Path | None = None
    """Weights file or folder (default: the predictor's shipped ones)."""
    device: str = "cpu"
    """Torch device: cpu, cuda, cuda:N."""
    maps: Path | None = None
    """predictor maps: folder of maps made elsewhere, DIR/<view>/{basecolor,roughness,metallic}.{png,exr}."""
    marigold: MarigoldConfig = field(default_factory=MarigoldConfig)
    """Options of the marigold-iid predictor."""

    def __post_init__(self) -> None:
        PREDICTORS.get(self.predictor)
        if self.predictor == "maps" and self.maps is None:
            raise ValueError("predict: --predictor maps needs --maps DIR (DIR/<view>/basecolor.png ...)")
        if self.maps is not None and self.predictor != "maps":
            raise ValueError(f"predict: --maps is read by --predictor maps only, not by {self.predictor}")
        if self.maps is not None and not Path(self.maps).is_dir():
            raise ValueError(f"predict: --maps {self.maps}: no such folder")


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
class RefineConfig:
    """Fit the baked atlas to the views' images by differentiable path tracing (Mitsuba ``prb``)."""

    iters: int = 40
    """Optimisation steps; each renders every view twice (0: no refinement, the default of `run`)."""
    size: int = 192
    """Longer side in pixels of the views the fit renders (their aspect kept)."""
    spp: int = 4
    """Samples per pixel of each render."""
    lr: float = 0.05
    """Adam step of the per-part corrections."""
    prior: float = 0.05
    """Weight of the quadratic prior that keeps the corrections small."""
    max_depth: int = 6
    """Longest path of the differentiable renderer (the render generator's is 6)."""
    metallic_step: float = 1.0
    """Step of the metallic logit relative to lr (larger: metal found in fewer iterations, dielectrics drift more)."""
    lighting: Literal["auto", "known", "estimate"] = "auto"
    """known: the lights the render generator recorded; estimate: a low-resolution environment map and the room's
    emitters' powers, fitted with the materials; auto: known where the run recorded its lighting, else estimate."""
    env_res: tuple[int, int] = (16, 8)
    """W H texels of the estimated environment map."""
    light_lr: float = 0.1
    """Adam step of the logs of the estimated lights and of the per-view exposures (sRGB targets)."""
    search: bool = True
    """After a quarter of the iterations, move each part to the roughness level / metal-or-not its pixels fit best."""
    coarse: float = 0.0
    """Fraction of the iterations, the first ones, that render the views at half the size (a quarter of the cost each;
    README, "Refinement": on the demo room 0.5 saves a quarter of the CPU time and loses 0.8 dB of roughness)."""
    seed: int = 0
    """Seed of the renders."""

    def __post_init__(self) -> None:
        _at_least("refine", self.iters, 0, "iters")
        _at_least("refine", self.size, 16, "size")
        _at_least("refine", self.spp, 1, "spp")
        _at_least("refine", self.max_depth, 2, "max_depth")
        _res("refine", self.env_res, "env_res")
        if not 0.0 <= self.coarse <= 1.0:
            raise ValueError(f"refine: coarse must be in [0, 1], got {self.coarse}")
        if not self.lr > 0 or self.prior < 0 or not self.metallic_step > 0 or not self.light_lr > 0:
            raise ValueError("refine: lr, light-lr and metallic-step must be > 0 and prior >= 0")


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
    refine: RefineConfig = field(default_factory=lambda: RefineConfig(iters=0))
    relight: RelightConfig = field(default_factory=RelightConfig)
    evaluate: EvaluateConfig = field(default_factory=EvaluateConfig)

