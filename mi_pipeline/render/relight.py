"""Relit renders of an atlas-textured scene: a light moving along a path, and an envmap.

Cameras orbit the scene's target on a turntable (none of them a generation view). Where
GT materials exist, the same frames of the GT scene are rendered for side-by-side
comparison and for the relit error of ``evaluate``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mi_pipeline.camera import Camera, look_at
from mi_pipeline.render import lighting, mitsuba_scene, pathtrace
from mi_pipeline.render.groundtruth import MaterialAtlas
from mi_pipeline.scene.mesh import Scene


@dataclass(frozen=True)
class RelightConfig:
    """Relit turntables of the atlas (and of the GT) under a moving light and an environment map."""

    frames: int = 16
    """Frames of the moving-light turntable."""
    env_frames: int = 8
    """Frames of the environment-map turntable."""
    sweep_deg: float = 60.0
    """Total longitude swept by the turntable camera (degrees)."""
    res: tuple[int, int] = (384, 384)
    """Frame size W H."""
    spp: int = pathtrace.FRAME_SPP
    """Path-tracing samples per pixel."""
    denoise: bool = True
    """Denoise every frame with OIDN (False: the raw path-traced frames)."""
    max_depth: int = pathtrace.MAX_DEPTH
    """Longest light path in bounces."""

    def __post_init__(self) -> None:
        for name in ("frames", "env_frames", "spp", "max_depth"):
            if getattr(self, name) < 1:
                raise ValueError(f"relight: {name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if len(self.res) != 2 or min(self.res) < 1:
            raise ValueError(f"relight: res must be two sizes W H >= 1, got {self.res}")


def turntable(first: Camera, target: np.ndarray, n: int, sweep_deg: float, width: int, height: int) -> list[Camera]:
    """``n`` cameras orbiting ``target`` about +Y through +-sweep/2 from ``first``, offset by 7 degrees
    so that no frame coincides with a generation view."""
    off = first.origin - target
    r_xz = math.hypot(off[0], off[2])
    lon0 = math.atan2(off[0], off[2])
    cams = []
    for i in range(n):
        a = lon0 + math.radians(-0.5 * sweep_deg + sweep_deg * (i + 0.5) / n + 7.0)
        o = np.array([target[0] + r_xz * math.sin(a), first.origin[1], target[2] + r_xz * math.cos(a)])
        cams.append(look_at(o, target, fov_x_deg=first.fov_x_deg, width=width, height=height, name=f"{i:03d}"))
    return cams


def light_path(scene: Scene, n: int) -> list[np.ndarray]:
    """``n`` point-light positions circling the room at 75% of its height."""
    lo, hi = scene.bbox
    c, ext = 0.5 * (lo + hi), hi - lo
    return [np.array([c[0] + 0.3 * ext[0] * math.cos(2 * math.pi * i / n), lo[1] + 0.75 * ext[1],
                      c[2] + 0.3 * ext[2] * math.sin(2 * math.pi * i / n)]) for i in range(n)]


def relight(scene: Scene, atlas: MaterialAtlas, first: Camera, target: np.ndarray, cfg: RelightConfig,
            seed: int = 0) -> dict[str, list[np.ndarray]]:
    """Relit sRGB frames (H, W, 3) in [0, 1]: {'light': [...], 'envmap': [...]}.

    The point light's intensity follows the room's size so exposure 1 stays well exposed.
    Frames are the denoised renders when ``cfg.denoise`` (raw HDR is not kept: frames are
    only looked at and compared as pictures).
    """
    from mi_pipeline import backend

    mi = backend.mitsuba()
    bsdf = mitsuba_scene.principled_bsdf(atlas.basecolor, atlas.roughness, atlas.metallic)
    out: dict[str, list[np.ndarray]] = {"light": [], "envmap": []}
    cams = turntable(first, target, cfg.frames, cfg.sweep_deg, *cfg.res)
    lo, hi = scene.bbox
    intensity = 1.2 * float(np.linalg.norm(hi - lo)) ** 2 / 4.0
    path = light_path(scene, cfg.frames)
    mis = mitsuba_scene.scene(scene, bsdf, lighting.point_light(path[0], intensity))
    params = mi.traverse(mis)
    for i, (cam, pos) in enumerate(zip(cams, path)):
        # Moving the light through its parameter keeps the compiled kernel (no re-tracing per frame).
        params["light.position"] = mi.Point3f(*[float(x) for x in pos])
        params.update()
        frame = pathtrace.trace(mis, cam, cfg.spp, seed + i, cfg.denoise, cfg.max_depth)
        out["light"].append(lighting.tonemap(frame.image))
    em, exposure = lighting.preset("envmap", lo, hi)
    mis = mitsuba_scene.scene(scene, bsdf, em)
    for i, cam in enumerate(turntable(first, target, cfg.env_frames, cfg.sweep_deg, *cfg.res)):
        frame = pathtrace.trace(mis, cam, cfg.spp, seed + 1000 + i, cfg.denoise, cfg.max_depth)
        out["envmap"].append(lighting.tonemap(frame.image, exposure))
    return out
