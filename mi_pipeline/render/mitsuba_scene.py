"""Build Mitsuba objects from our arrays: the scene mesh, sensors, textured BSDFs.

The whole scene is one Mitsuba mesh (so ``prim_index`` indexes our faces and part ids are
a table lookup, stable across views and runs), optionally with a principled BSDF whose
basecolor / roughness / metallic are bitmaps over the UV atlas.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mi_pipeline import backend
from mi_pipeline.camera import Camera
from mi_pipeline.io.images import linear_to_srgb, to_uint8
from mi_pipeline.scene.mesh import Scene

# The pixel sampler of every path-traced picture: correlated multi-jittered samples (Kensler
# 2013) stratify each pixel's positions and each bounce's directions, so a few samples per
# pixel carry less noise than independent ones for the same time (bench/denoise.py --samplers),
# and any sample count is allowed (Mitsuba's orthogonal and low-discrepancy samplers round it).
SAMPLER = "multijitter"


def mesh(scene: Scene, bsdf: Any | None = None) -> Any:
    """The scene as one ``mi.Mesh`` (uv as given: v = 0 is the top row of a bitmap)."""
    mi = backend.mitsuba()
    props = mi.Properties()
    if bsdf is not None:
        props["bsdf"] = bsdf
    has_uv = scene.uv is not None
    m = mi.Mesh(
        "scene",
        len(scene.vertices),
        len(scene.faces),
        has_vertex_normals=scene.normals is not None,
        has_vertex_texcoords=has_uv,
        props=props,
    )
    params = mi.traverse(m)
    params["vertex_positions"] = mi.Float(scene.vertices.ravel())
    params["faces"] = mi.UInt32(scene.faces.astype(np.uint32).ravel())
    if scene.normals is not None:
        params["vertex_normals"] = mi.Float(scene.normals.ravel())
    if has_uv:
        params["vertex_texcoords"] = mi.Float(scene.uv.ravel())
    params.update()
    return m


def sensor_dict(cam: Camera, spp: int = 1, rfilter: str = "box", sampler: str = SAMPLER) -> dict:
    """A Mitsuba perspective sensor dict for ``cam``, drawing ``spp`` samples per pixel with ``sampler``."""
    mi = backend.mitsuba()
    return {
        "type": "perspective",
        "fov": float(cam.fov_x_deg),
        "fov_axis": "x",
        "near_clip": 1e-3,
        "far_clip": 1e4,
        "to_world": mi.ScalarTransform4f(cam.to_world.tolist()),
        "sampler": {"type": sampler, "sample_count": int(spp)},
        "film": {
            "type": "hdrfilm",
            "width": int(cam.width),
            "height": int(cam.height),
            "rfilter": {"type": rfilter},
            "pixel_format": "rgb",
        },
    }


def sensor(cam: Camera, spp: int = 1, sampler: str = SAMPLER) -> Any:
    """A loaded Mitsuba sensor for ``cam``."""
    return backend.mitsuba().load_dict(sensor_dict(cam, spp, sampler=sampler))


_SENSORS: dict[tuple[int, int, int, str], Any] = {}


def posed_sensor(cam: Camera, spp: int = 1, sampler: str = SAMPLER) -> Any:
    """A cached sensor of ``cam``'s size, moved to ``cam``'s pose and field of view.

    Pose and field of view are sensor parameters, so renders through the same cached
    sensor reuse Dr.Jit's compiled kernels.
    """
    mi = backend.mitsuba()
    key = (cam.width, cam.height, spp, sampler)
    if key not in _SENSORS:
        _SENSORS[key] = sensor(cam, spp, sampler)
    params = mi.traverse(_SENSORS[key])
    params["to_world"] = mi.AffineTransform4f(cam.to_world.tolist())
    params["x_fov"] = float(cam.fov_x_deg)
    params.update()
    return _SENSORS[key]


def bitmap_texture(data: np.ndarray, srgb: bool) -> dict:
    """A Mitsuba bitmap texture dict over an (S, S[, C]) atlas.

    Color data (``srgb``) is passed as 8-bit sRGB so that Mitsuba decodes it to linear
    (Mitsuba takes a float32 bitmap as linear whatever ``raw`` says).
    """
    mi = backend.mitsuba()
    a = np.asarray(data, dtype=np.float32)
    if srgb:
        bmp = mi.Bitmap(to_uint8(linear_to_srgb(a)), mi.Bitmap.PixelFormat.RGB)
        return {"type": "bitmap", "bitmap": bmp, "raw": False, "filter_type": "bilinear", "wrap_mode": "clamp"}
    if a.ndim == 2:
        a = a[..., None]
    bmp = mi.Bitmap(np.ascontiguousarray(a), mi.Bitmap.PixelFormat.Y)
    return {"type": "bitmap", "bitmap": bmp, "raw": True, "filter_type": "bilinear", "wrap_mode": "clamp"}


def principled_bsdf(basecolor: np.ndarray, roughness: np.ndarray, metallic: np.ndarray) -> dict:
    """A two-sided principled BSDF dict with atlas textures: basecolor (S,S,3) linear, roughness and metallic (S,S).

    Two-sided, so that a surface lights the same whichever way its faces are wound.
    """
    return {
        "type": "twosided",
        "bsdf": {
            "type": "principled",
            "base_color": bitmap_texture(basecolor, srgb=True),
            "roughness": bitmap_texture(roughness, srgb=False),
            "metallic": bitmap_texture(metallic, srgb=False),
        },
    }


def set_atlas(mi_scenes: list[Any], basecolor: np.ndarray, roughness: np.ndarray, metallic: np.ndarray) -> None:
    """Replace the atlas textures of scenes built with :func:`principled_bsdf` by same-sized ones.

    Each texture is decoded once, exactly as a freshly loaded one (8-bit sRGB basecolor), and
    the scenes keep their compiled kernels: new scenes would compile them again.
    """
    mi = backend.mitsuba()
    data = {key: mi.traverse(mi.load_dict(bitmap_texture(a, srgb)))["data"]
            for key, a, srgb in (("base_color", basecolor, True), ("roughness", roughness, False), ("metallic", metallic, False))}
    for mi_scene in mi_scenes:
        params = mi.traverse(mi_scene)
        for key, texture in data.items():
            params[f"mesh.bsdf.brdf_0.{key}.data"] = texture
        params.update()


def scene(scene: Scene, bsdf: dict | None = None, emitters: dict | None = None, integrator: dict | None = None) -> Any:
    """A loaded Mitsuba scene holding ``scene``'s mesh, a BSDF, emitters and an integrator."""
    mi = backend.mitsuba()
    b = mi.load_dict(bsdf) if bsdf is not None else mi.load_dict({"type": "diffuse"})
    d: dict[str, Any] = {"type": "scene", "mesh": mesh(scene, b), "integrator": integrator or {"type": "path", "max_depth": 6}}
    for k, v in (emitters or {}).items():
        d[k] = v
    return mi.load_dict(d)
