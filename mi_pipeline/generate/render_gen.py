"""The ``render`` generator: the embedded offline default, and the ground-truth generator.

A prompt (or an example image's palette) picks a procedural PBR material per part; the
materials are baked into the scene's UV atlas and Mitsuba path-traces each view under a
lighting preset (lights inside a closed room, :func:`~mi_pipeline.render.lighting.scene_preset`).
Because the materials are known, every view also gets exact GT buffers (anti-aliased like
the benchmark's and the dataset's, :func:`groundtruth.view_gt`).

Each view is path-traced once (:func:`~mi_pipeline.render.pathtrace.trace`): its rgb.png is
the denoised image tonemapped (``denoise=True``), while ``hdr`` (written as rgb_hdr.exr)
keeps the raw, unbiased HDR samples for stages that fit radiance.
"""

from __future__ import annotations

import json
import logging
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mi_pipeline.atlas.rasterize import rasterize
from mi_pipeline.camera import Camera
from mi_pipeline.generate.protocol import ViewConditions
from mi_pipeline.materials import Assignment, assign, assign_from_image, get, prompt_notes
from mi_pipeline.registry import GENERATORS
from mi_pipeline.render import groundtruth, lighting, mitsuba_scene, pathtrace
from mi_pipeline.render.freespace import FreeSpace
from mi_pipeline.scene.mesh import Scene

if TYPE_CHECKING:
    from mi_pipeline.configs import GenerateConfig


def material_functions(scene: Scene, assignment: dict[str, Assignment], seed: int) -> dict[int, groundtruth.MaterialFn]:
    """Part id -> material function for :func:`groundtruth.bake_materials`."""
    fns = {}
    for i, name in enumerate(scene.part_names):
        a = assignment[name]
        fns[i + 1] = partial(get(a.material).evaluate, seed=seed + i, tint=np.asarray(a.tint), scale=a.scale)
    return fns


@GENERATORS.register("render", provides_gt=True,
                     summary="offline default: prompt-chosen procedural materials, path-traced, with ground truth")
class RenderGenerator:
    """Path-traced views of the scene with prompt-chosen procedural materials.

    Args:
        scene: the UV-mapped scene. prompt / image_prompt: material choice.
        seed: material draw and path-tracing seed. light: lighting preset name.
        spp: path-tracing samples per pixel.
        atlas_size: GT material atlas side in texels.
        denoise: denoise the displayed views with OIDN (False: the raw render, bit for bit).
        max_depth: longest light path in bounces (Mitsuba ``path``'s ``max_depth``).
    """

    name = "render"

    def __init__(
        self,
        scene: Scene,
        prompt: str = "",
        image_prompt: np.ndarray | None = None,
        seed: int = 0,
        light: str = "room",
        spp: int = pathtrace.SPP,
        atlas_size: int = 1024,
        denoise: bool = True,
        max_depth: int = pathtrace.MAX_DEPTH,
    ) -> None:
        parts = list(zip(scene.part_names, scene.part_categories))
        self.assignment = assign_from_image(image_prompt, parts, seed) if image_prompt is not None else assign(prompt, parts, seed)
        for note in [] if image_prompt is not None else prompt_notes(prompt, parts):
            logging.getLogger("mi_pipeline").warning(note)
        self.atlas = groundtruth.bake_materials(rasterize(scene, atlas_size), material_functions(scene, self.assignment, seed))
        bsdf = mitsuba_scene.principled_bsdf(self.atlas.basecolor, self.atlas.roughness, self.atlas.metallic)
        # GT buffers look at the mesh alone, so no emitter shape can stand in front of it.
        self.geometry = mitsuba_scene.scene(scene, bsdf)
        self.scene = scene
        self.emitters, self.exposure = lighting.scene_preset(light, scene, FreeSpace(scene, self.geometry))
        self.mi_scene = mitsuba_scene.scene(scene, bsdf, self.emitters)
        self._gt = groundtruth.gt_sampler(self.geometry, self.atlas)
        self.seed, self.spp, self.light, self.denoise, self.max_depth = seed, spp, light, denoise, max_depth
        # Raw (not denoised) linear HDR (H, W, 3) of each rendered view, by camera name.
        self.hdr: dict[str, np.ndarray] = {}

    @classmethod
    def from_config(cls, cfg: GenerateConfig, scene: Scene) -> RenderGenerator:
        """The generator of ``cfg`` (its image prompt read here)."""
        from mi_pipeline.io.images import read_rgb

        ip = read_rgb(cfg.image_prompt) if cfg.image_prompt is not None else None
        return cls(scene, cfg.prompt, ip, cfg.seed, cfg.light, cfg.spp, denoise=cfg.denoise)

    def render(self, cam: Camera, index: int) -> pathtrace.Traced:
        """View ``index`` of the sequence, path-traced with its own seed (raw and display HDR).

        In a closed room the first call also fixes ``exposure`` for every later view.
        """
        if self.exposure is None:
            self.exposure = lighting.auto_exposure(self.scene, self.emitters, cam)
        return pathtrace.trace(self.mi_scene, cam, self.spp, self.seed * 1000 + index, self.denoise, self.max_depth)

    def _render(self, view: ViewConditions) -> np.ndarray:
        traced = self.render(view.camera, view.index)
        self.hdr[view.camera.name] = traced.raw
        return lighting.tonemap(traced.image, self.exposure)

    def first(self, view: ViewConditions) -> np.ndarray:
        return self._render(view)

    def inpaint(self, view: ViewConditions, image: np.ndarray, known: np.ndarray) -> np.ndarray:
        # Holes are filled by rendering the view; the loop keeps the reprojected pixels.
        return self._render(view)

    def gt(self, view: ViewConditions) -> dict[str, np.ndarray]:
        """The view's anti-aliased GT basecolor (H, W, 3) linear, roughness and metallic (H, W)."""
        return groundtruth.view_gt(self._gt, view.camera)

    def save_view(self, view: ViewConditions, folder: Path) -> None:
        """gt_basecolor / gt_roughness / gt_metallic.exr and the raw path-traced rgb_hdr.exr (linear)."""
        from mi_pipeline.io.images import write_exr
        from mi_pipeline.io.views import write_gt

        write_gt(folder, self.gt(view))
        write_exr(folder / "rgb_hdr.exr", self.hdr[view.camera.name])

    def save_run(self, folder: Path) -> None:
        """gt/: the GT atlas maps and materials.json (lighting preset, exposure, material per part)."""
        from mi_pipeline.io.views import write_maps

        gt = folder / "gt"
        a = self.atlas
        write_maps(gt, {"basecolor": a.basecolor, "roughness": a.roughness, "metallic": a.metallic})
        parts = {k: {"material": v.material, "tint": list(v.tint), "scale": v.scale} for k, v in self.assignment.items()}
        (gt / "materials.json").write_text(json.dumps({"light": self.light, "exposure": self.exposure, "parts": parts},
                                                      indent=2))
