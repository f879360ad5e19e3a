"""Relit renders of an atlas-textured scene: a light moving along a path, and an envmap.

Cameras orbit the scene's target on a turntable (none of them a generation view). Where
GT materials exist, the same frames of the GT scene are rendered for side-by-side
comparison and for the relit error of ``evaluate``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mi_pipeline.camera import Camera, FreeTest, look_at
from mi_pipeline.render import lighting, mitsuba_scene, pathtrace
from mi_pipeline.render.freespace import FreeSpace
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
    oidn: Literal["high", "balanced", "fast"] = "fast"
    """OIDN's filter quality: fast takes a fifth less time per 384² frame than high, for 6% more FLIP error
    (README, "Rendering"); the views that predictors read are denoised at high."""
    max_depth: int = pathtrace.MAX_DEPTH
    """Longest light path in bounces."""

    def __post_init__(self) -> None:
        for name in ("frames", "env_frames", "spp", "max_depth"):
            if getattr(self, name) < 1:
                raise ValueError(f"relight: {name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if len(self.res) != 2 or min(self.res) < 1:
            raise ValueError(f"relight: res must be two sizes W H >= 1, got {self.res}")


def turntable(first: Camera, target: np.ndarray, n: int, sweep_deg: float, width: int, height: int,
              free: FreeTest | None = None) -> list[Camera]:
    """``n`` cameras orbiting ``target`` about +Y through +-sweep/2 from ``first``, offset by 7 degrees
    so that no frame coincides with a generation view. With ``free``, the orbit radius shrinks
    until every camera centre is free (a turntable inside a room stays inside it)."""
    off = first.origin - target
    lon0 = math.atan2(off[0], off[2])
    for scale in (1.0, 0.8, 0.6, 0.45, 0.3, 0.2):
        r_xz = scale * math.hypot(off[0], off[2])
        cams = []
        for i in range(n):
            a = lon0 + math.radians(-0.5 * sweep_deg + sweep_deg * (i + 0.5) / n + 7.0)
            o = np.array([target[0] + r_xz * math.sin(a), first.origin[1], target[2] + r_xz * math.cos(a)])
            cams.append(look_at(o, target, fov_x_deg=first.fov_x_deg, width=width, height=height, name=f"{i:03d}"))
        if free is None or bool(np.all(free(np.stack([c.origin for c in cams])))):
            break
    return cams


def light_path(scene: Scene, n: int, free: FreeTest | None = None) -> list[np.ndarray]:
    """``n`` point-light positions circling the room at 75% of its height; with ``free`` the
    circle shrinks until every position is free."""
    lo, hi = scene.bbox
    c, ext = 0.5 * (lo + hi), hi - lo
    for scale in (1.0, 0.7, 0.4, 0.2, 0.0):
        path = [np.array([c[0] + scale * 0.3 * ext[0] * math.cos(2 * math.pi * i / n), lo[1] + 0.75 * ext[1],
                          c[2] + scale * 0.3 * ext[2] * math.sin(2 * math.pi * i / n)]) for i in range(n)]
        if free is None or bool(np.all(free(np.stack(path)))):
            break
    return path


def relight(scene: Scene, atlases: dict[str, MaterialAtlas], first: Camera, target: np.ndarray, cfg: RelightConfig,
            seed: int = 0) -> dict[str, dict[str, list[np.ndarray]]]:
    """Relit sRGB frames (H, W, 3) in [0, 1] of each atlas: {name: {'light': [...], 'envmap': [...]}}.

    Every atlas is seen through the same cameras under the same lights, exposure and seeds,
    so frames of two atlases (baked and GT) differ only by their materials. The point
    light's intensity follows the room's size so exposure 1 stays well exposed. In a closed
    room (no outside light reaches in) cameras and the light stay in its free space, the
    'envmap' frames are lit by :func:`~mi_pipeline.render.lighting.interior` lights instead,
    and each sequence's exposure comes from a preview render of its first frame
    (:func:`~mi_pipeline.render.lighting.auto_exposure`, which does not read the atlas).
    Frames are the denoised renders when ``cfg.denoise`` (raw HDR is not kept: frames are
    only looked at and compared as pictures).
    """
    from mi_pipeline import backend

    mi = backend.mitsuba()
    space = FreeSpace(scene)
    free = space.enclosure_test
    lo, hi = scene.bbox
    intensity = 1.2 * float(np.linalg.norm(hi - lo)) ** 2 / 4.0
    light_cams = turntable(first, target, cfg.frames, cfg.sweep_deg, *cfg.res, free)
    path = light_path(scene, cfg.frames, free)
    light = lighting.point_light(path[0], intensity)
    light_exposure = lighting.auto_exposure(scene, light, light_cams[0]) if space.is_room else 1.0
    env_cams = turntable(first, target, cfg.env_frames, cfg.sweep_deg, *cfg.res, free)
    env, env_exposure = lighting.scene_preset("envmap", scene, space)
    if env_exposure is None:
        env_exposure = lighting.auto_exposure(scene, env, env_cams[0])
    # One scene per light; each atlas swaps its textures in, which keeps the compiled kernels.
    first_atlas = next(iter(atlases.values()))
    bsdf = mitsuba_scene.principled_bsdf(first_atlas.basecolor, first_atlas.roughness, first_atlas.metallic)
    lit, env_lit = mitsuba_scene.scene(scene, bsdf, light), mitsuba_scene.scene(scene, bsdf, env)
    params = mi.traverse(lit)
    out: dict[str, dict[str, list[np.ndarray]]] = {}
    for k, (name, atlas) in enumerate(atlases.items()):
        if k:
            mitsuba_scene.set_atlas([lit, env_lit], atlas.basecolor, atlas.roughness, atlas.metallic)
        frames: dict[str, list[np.ndarray]] = {"light": [], "envmap": []}
        for i, (cam, pos) in enumerate(zip(light_cams, path)):
            # Moving the light through its parameter keeps the compiled kernel (no re-tracing per frame).
            params["light.position"] = mi.Point3f(*[float(x) for x in pos])
            params.update()
            frame = pathtrace.trace(lit, cam, cfg.spp, seed + i, cfg.denoise, cfg.max_depth, quality=cfg.oidn)
            frames["light"].append(lighting.tonemap(frame.image, light_exposure))
        for i, cam in enumerate(env_cams):
            frame = pathtrace.trace(env_lit, cam, cfg.spp, seed + 1000 + i, cfg.denoise, cfg.max_depth,
                                    quality=cfg.oidn)
            frames["envmap"].append(lighting.tonemap(frame.image, env_exposure))
        out[name] = frames
    return out
