"""Ground truth for scenes with known materials.

Materials are textures over the UV atlas (basecolor linear RGB, perceptual roughness,
metallic). This module bakes procedural materials into such an atlas, evaluates the atlas
at each pixel centre of a view (the per-view GT buffers), and path-traces the
atlas-textured scene with Mitsuba.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mi_pipeline import backend
from mi_pipeline.atlas.rasterize import TexelMap
from mi_pipeline.camera import Camera
from mi_pipeline.render import mitsuba_scene
from mi_pipeline.render.gbuffers import pixel_rays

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


def gt_buffers(mi_scene: Any, cam: Camera, atlas: MaterialAtlas) -> dict[str, np.ndarray]:
    """Per-pixel GT basecolor (H,W,3) linear, roughness (H,W) and metallic (H,W) of a view.

    One ray per pixel centre; the atlas textures are evaluated (bilinearly, as the renderer
    does) at the hit's uv. Background pixels are 0.
    """
    mi = backend.mitsuba()
    import drjit as dr

    ray, _ = pixel_rays(cam)
    si = mi_scene.ray_intersect(ray, mi.RayFlags.Minimal | mi.RayFlags.UV, True)
    valid = si.is_valid()
    tex_bc = mi.load_dict(mitsuba_scene.bitmap_texture(atlas.basecolor, srgb=True))
    tex_r = mi.load_dict(mitsuba_scene.bitmap_texture(atlas.roughness, srgb=False))
    tex_m = mi.load_dict(mitsuba_scene.bitmap_texture(atlas.metallic, srgb=False))
    bc = dr.select(valid, tex_bc.eval(si, valid), 0.0)
    r = dr.select(valid, tex_r.eval_1(si, valid), 0.0)
    m = dr.select(valid, tex_m.eval_1(si, valid), 0.0)
    dr.eval(bc, r, m)
    h, w = cam.height, cam.width
    return {
        "basecolor": np.asarray(bc).T.reshape(h, w, 3).astype(np.float32),
        "roughness": np.asarray(r).reshape(h, w).astype(np.float32),
        "metallic": np.asarray(m).reshape(h, w).astype(np.float32),
    }


def path_trace(mi_scene: Any, cam: Camera, spp: int = 64, seed: int = 0) -> np.ndarray:
    """(H, W, 3) float32 linear HDR radiance of ``cam`` (Mitsuba path tracer).

    One sensor per image size is kept and re-posed through its parameters, so that
    Dr.Jit reuses the compiled rendering kernel across views instead of recompiling it.
    """
    mi = backend.mitsuba()
    sensor = mitsuba_scene.posed_sensor(cam, spp)
    img = mi.render(mi_scene, sensor=sensor, seed=int(seed), spp=int(spp))
    return np.asarray(img, dtype=np.float32)[..., :3]
