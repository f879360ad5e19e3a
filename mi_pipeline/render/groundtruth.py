"""Ground truth for scenes with known materials.

Materials are textures over the UV atlas (basecolor linear RGB, perceptual roughness,
metallic). This module bakes procedural materials into such an atlas and evaluates the
atlas over the pixels of a view: the per-view GT buffers of runs, of the dataset and of the
benchmark are all :func:`view_gt`, anti-aliased with ``GT_SUPERSAMPLE`` x ``GT_SUPERSAMPLE``
lookups per pixel through the film's Gaussian filter. Path tracing is in
:mod:`~mi_pipeline.render.pathtrace`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mi_pipeline import backend
from mi_pipeline.atlas.rasterize import TexelMap
from mi_pipeline.camera import Camera
from mi_pipeline.render import mitsuba_scene
from mi_pipeline.render.film import gaussian_film
from mi_pipeline.render.gbuffers import pixel_rays

# Sub-pixel lookups per pixel side of every per-view GT buffer (runs, dataset, benchmark):
# point-sampled maps alias, and the aliasing moves with the camera.
GT_SUPERSAMPLE = 4

# A material: (points (N,3) world m, normals (N,3)) -> (basecolor (N,3) linear, roughness (N,), metallic (N,)).
MaterialFn = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass
class MaterialAtlas:
    """SVBRDF textures over the UV atlas, (S, S[, 3]) float32.

    Attributes:
        basecolor: (S, S, 3) linear RGB in [0, 1].
        roughness: (S, S) perceptual roughness (alpha = r^2).
        metallic: (S, S) in [0, 1].
    """

    basecolor: np.ndarray
    roughness: np.ndarray
    metallic: np.ndarray


def bake_materials(texels: TexelMap, materials: dict[int, MaterialFn]) -> MaterialAtlas:
    """Evaluate each part's material at its texels' world points.

    Args:
        texels: the rasterized atlas.
        materials: part id (index + 1) -> material function; parts without one get grey.
    """
    s = texels.size
    bc = np.full((s, s, 3), 0.5, np.float32)
    rough = np.full((s, s), 0.5, np.float32)
    metal = np.zeros((s, s), np.float32)
    for pid, fn in materials.items():
        sel = texels.part == pid
        if not sel.any():
            continue
        b, r, m = fn(texels.position[sel], texels.normal[sel])
        bc[sel], rough[sel], metal[sel] = b, r, m
    return MaterialAtlas(bc, rough, metal)


class TextureSampler:
    """Atlas textures loaded into Mitsuba once, looked up at the pixel centres of any view.

    Loading a colour texture costs far more than a lookup (0.15 s for a 1024² sRGB one), so
    loops over many views of one atlas keep one sampler.

    Args:
        mi_scene: a Mitsuba scene holding the UV-mapped mesh (no emitter shapes in front of it).
        textures: name -> ((S, S) or (S, S, 3) atlas, is_srgb_color). Colour textures go through
            8-bit sRGB as the renderer's do and come back linear.
    """

    def __init__(self, mi_scene: Any, textures: dict[str, tuple[np.ndarray, bool]]) -> None:
        mi = backend.mitsuba()
        self.mi_scene = mi_scene
        self.textures = {name: (mi.load_dict(mitsuba_scene.bitmap_texture(data, srgb=srgb)), np.ndim(data) == 3)
                         for name, (data, srgb) in textures.items()}

    def __call__(self, cam: Camera, supersample: int = 1, names: Sequence[str] | None = None,
                 normalize: bool = False) -> dict[str, np.ndarray]:
        """name -> (H, W) or (H, W, 3) float32 values of ``cam``'s pixels (0 where no surface).

        ``supersample`` 1: the textures (bilinear, as the renderer samples them) at the pixel
        centres. s > 1: s x s sub-pixel lookups per pixel through :func:`~mi_pipeline.render.film.gaussian_film`,
        anti-aliased like a render, for sequences that must not shimmer. ``names``: only
        these textures (default: all). ``normalize``: divide by the filtered fraction of
        samples that hit a surface, so that a pixel on a silhouette against empty space holds
        the mean of its surface, not a mix with 0.
        """
        mi = backend.mitsuba()
        import drjit as dr

        chosen = {n: self.textures[n] for n in (self.textures if names is None else names)}
        view = cam if supersample == 1 else cam.with_size(supersample * cam.width, supersample * cam.height)
        ray, _ = pixel_rays(view)
        si = self.mi_scene.ray_intersect(ray, mi.RayFlags.Minimal | mi.RayFlags.UV, True)
        valid = si.is_valid()
        values = {name: dr.select(valid, tex.eval(si, valid) if color else tex.eval_1(si, valid), 0.0)
                  for name, (tex, color) in chosen.items()}
        # One kernel for all textures: evaluated one by one, each would trace the rays again.
        dr.eval(values)
        arrays = {}
        for name, (_, color) in chosen.items():
            a = np.asarray(values[name])
            shape = (view.height, view.width, 3) if color else (view.height, view.width, 1)
            arrays[name] = (a.T if color else a).reshape(shape).astype(np.float32)
        if supersample > 1:
            # Each texture filtered on its own (and the surface's share of the samples): a stack of them all
            # needs temporaries past glibc's 32 MB mmap threshold, fresh pages every call.
            hits = gaussian_film(np.asarray(valid, np.float32).reshape(view.height, view.width, 1), supersample)
            scale = np.where(hits > 0.0, 1.0 / np.maximum(hits, 1e-12), 0.0) if normalize else 1.0
            arrays = {name: gaussian_film(a, supersample) * scale for name, a in arrays.items()}
        return {name: np.ascontiguousarray(a if a.shape[-1] == 3 else a[..., 0], np.float32) for name, a in arrays.items()}


def gt_sampler(mi_scene: Any, atlas: MaterialAtlas) -> TextureSampler:
    """A sampler of the GT basecolor (linear), roughness and metallic buffers of any view."""
    return TextureSampler(mi_scene, {"basecolor": (atlas.basecolor, True), "roughness": (atlas.roughness, False),
                                     "metallic": (atlas.metallic, False)})


def gt_buffers(mi_scene: Any, cam: Camera, atlas: MaterialAtlas) -> dict[str, np.ndarray]:
    """Point-sampled GT basecolor (H,W,3) linear, roughness (H,W) and metallic (H,W) of one view
    (the atlas at each pixel centre, as the baker's per-view oracle inputs)."""
    return gt_sampler(mi_scene, atlas)(cam)


def view_gt(sampler: TextureSampler, cam: Camera) -> dict[str, np.ndarray]:
    """The GT buffers of ``cam`` that accuracy is scored against: ``sampler``'s textures
    anti-aliased with ``GT_SUPERSAMPLE`` x ``GT_SUPERSAMPLE`` lookups per pixel and normalized
    by the surface's share of them, (H, W[, 3]) float32."""
    return sampler(cam, GT_SUPERSAMPLE, normalize=True)
