"""Lighting presets for ground-truth renders and relighting, and the tonemapper.

Presets are Mitsuba emitter dicts built from the scene's bounds:
- ``room``: a warm area skylight above the room's open top and two point lights inside
  it, towards the open front so that surfaces facing the cameras are lit directly (the scenes have an open top, so the area light faces down).
- ``envmap``: a procedural sky (latitude-longitude, +Y up) with a sun, lighting the room
  through its open top and front.
Every preset comes with a fixed exposure so that all views of a scene share one tonemap
(a per-view exposure would make consistent materials flicker). A closed room lets no
outside light in: :func:`scene_preset` lights it from inside (:func:`interior`) and its one
exposure is chosen from a preview render (:func:`auto_exposure`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mi_pipeline import backend
from mi_pipeline.camera import Camera
from mi_pipeline.io.images import LUMINANCE, linear_to_srgb
from mi_pipeline.render.freespace import FreeSpace, lamp_positions, room_levels
from mi_pipeline.scene.mesh import Scene

PRESETS = ("room", "envmap")


def sky(width: int = 256, sun_elevation_deg: float = 55.0, sun_azimuth_deg: float = 30.0) -> np.ndarray:
    """(width/2, width, 3) float32 linear latitude-longitude sky radiance with a sun disc.

    Row 0 is straight up (+Y); the sky goes from a blue zenith to a pale horizon over a
    dark-brown ground.
    """
    h = width // 2
    theta = (np.arange(h) + 0.5) / h * math.pi
    phi = (np.arange(width) + 0.5) / width * 2.0 * math.pi
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    elev = math.pi / 2 - th
    zenith, horizon, ground = np.array([0.25, 0.45, 0.95]), np.array([0.95, 0.95, 1.0]), np.array([0.18, 0.14, 0.1])
    t = np.clip(np.sin(elev), 0.0, 1.0)[..., None]
    img = np.where(elev[..., None] > 0, horizon * (1 - t) + zenith * t, ground)
    # Sun: a small, very bright disc; direction in Mitsuba's envmap frame (+Y up).
    se, sa = math.radians(sun_elevation_deg), math.radians(sun_azimuth_deg)
    sun = np.array([math.cos(se) * math.sin(sa), math.sin(se), -math.cos(se) * math.cos(sa)])
    d = np.stack([np.sin(th) * np.sin(ph), np.cos(th), -np.sin(th) * np.cos(ph)], axis=-1)
    cosang = d @ sun
    img = img + (cosang > math.cos(math.radians(2.5)))[..., None] * np.array([600.0, 560.0, 500.0])
    return img.astype(np.float32)


def preset(name: str, bbox_min: np.ndarray, bbox_max: np.ndarray) -> tuple[dict[str, Any], float]:
    """Emitters dict and exposure for preset ``name`` over a scene with the given bounds."""
    mi = backend.mitsuba()
    lo, hi = np.asarray(bbox_min, float), np.asarray(bbox_max, float)
    c, ext = 0.5 * (lo + hi), hi - lo
    if name == "room":
        # A skylight well above the open top: cameras above the walls look under it, not at its back.
        top = hi[1] + 0.6 * ext[1]
        to_world = mi.ScalarTransform4f().translate([c[0], top, c[2] + 0.15 * ext[2]]).rotate([1, 0, 0], 90).scale([0.5 * ext[0] * 0.6, 0.5 * ext[2] * 0.6, 1.0])
        em = {
            "ceiling": {"type": "rectangle", "to_world": to_world, "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [8.0, 7.3, 6.2]}}},
            "lamp_a": {"type": "point", "position": [c[0] - 0.3 * ext[0], lo[1] + 0.6 * ext[1], c[2] + 0.35 * ext[2]],
                       "intensity": {"type": "rgb", "value": [3.0, 2.6, 2.1]}},
            "lamp_b": {"type": "point", "position": [c[0] + 0.25 * ext[0], lo[1] + 0.5 * ext[1], c[2] + 0.3 * ext[2]],
                       "intensity": {"type": "rgb", "value": [2.2, 2.3, 2.6]}},
        }
        return em, 1.0
    if name == "envmap":
        return {"sky": {"type": "envmap", "bitmap": mi.Bitmap(sky()), "scale": 1.0}}, 1.0
    raise ValueError(f"unknown lighting preset '{name}' (have: {', '.join(PRESETS)})")


def scene_preset(name: str, scene: Scene, space: FreeSpace | None = None) -> tuple[dict[str, Any], float | None]:
    """Emitters and exposure of preset ``name`` suited to ``scene``.

    In a closed room (:attr:`FreeSpace.is_room`) no outside light reaches in, so every
    preset becomes :func:`interior` lights and the exposure is None: choose it from a
    render with :func:`auto_exposure`. Elsewhere it is :func:`preset` over the bounds.
    """
    if name not in PRESETS:
        raise ValueError(f"unknown lighting preset '{name}' (have: {', '.join(PRESETS)})")
    space = space if space is not None else FreeSpace(scene)
    if space.is_room:
        return interior(space), None
    return preset(name, *scene.bbox)


def interior(space: FreeSpace) -> dict[str, Any]:
    """Emitters inside a closed room: a ceiling panel facing down just below the ceiling and lamps in free space.

    The panel covers the middle quarter of the room's width and depth; the lamps stand at
    :func:`~mi_pipeline.render.freespace.lamp_positions` with an intensity growing with
    the room's size (exposure is chosen afterwards).
    """
    mi = backend.mitsuba()
    floor, top = room_levels(space)
    base = floor if floor is not None else space.lo[1]
    c, ext = 0.5 * (space.lo + space.hi), space.hi - space.lo
    # Rotating the rectangle's +Z normal by 90 degrees about X points it down (-Y).
    to_world = (mi.ScalarTransform4f().translate([c[0], top - 0.02 * (top - base), c[2]]).rotate([1, 0, 0], 90)
                .scale([0.25 * ext[0], 0.25 * ext[2], 1.0]))
    em: dict[str, Any] = {"ceiling": {"type": "rectangle", "to_world": to_world,
                                      "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [8.0, 7.3, 6.2]}}}}
    power = 0.3 * float(np.linalg.norm(ext)) ** 2
    for k, p in enumerate(lamp_positions(space)):
        em[f"lamp_{k}"] = {"type": "point", "position": [float(x) for x in p],
                           "intensity": {"type": "rgb", "value": [power, 0.9 * power, 0.75 * power]}}
    return em


def auto_exposure(scene: Scene, emitters: dict[str, Any], cam: Camera, level: float = 0.45, percentile: float = 90.0,
                  res: int = 64, spp: int = 16) -> float:
    """Exposure putting the ``percentile`` luminance of a preview render at ``level`` (linear, before :func:`tonemap`).

    The preview is ``cam`` at ``res`` pixels wide over a grey (albedo 0.5) two-sided
    diffuse scene under ``emitters``: it does not depend on the textures, so renders of
    two atlases of one scene (baked and GT) share the exposure.
    """
    from mi_pipeline.render import mitsuba_scene, pathtrace

    grey = {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.5}}}
    preview = cam.with_size(res, max(1, round(res * cam.height / cam.width)))
    hdr = pathtrace.trace(mitsuba_scene.scene(scene, grey, emitters), preview, spp, denoise=False).raw
    y = hdr @ LUMINANCE
    return level / max(float(np.percentile(y, percentile)), 1e-6)


def point_light(position: np.ndarray, intensity: float = 3.0) -> dict[str, Any]:
    """One white point light (intensity in W/sr) at ``position`` (3,)."""
    return {"light": {"type": "point", "position": [float(x) for x in position], "intensity": {"type": "rgb", "value": [intensity] * 3}}}


def tonemap(hdr: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """Linear HDR (H, W, 3) -> sRGB-encoded display values in [0, 1].

    Linear up to 0.8 after exposure, then a smooth exponential shoulder to 1 so highlights
    roll off instead of clipping.
    """
    y = np.maximum(np.asarray(hdr, np.float32) * exposure, 0.0)
    knee = 0.8
    y = np.where(y < knee, y, knee + (1.0 - knee) * (1.0 - np.exp(-(y - knee) / (1.0 - knee))))
    return linear_to_srgb(y)


def describe(emitters: dict[str, Any]) -> tuple[list[dict], dict[str, np.ndarray]]:
    """A JSON-able description of Mitsuba emitter dicts, and the environment images it refers to.

    Each entry is one of ``{"name", "type": "rectangle_area", "to_world": 4x4 (the unit square
    [-1, 1]^2 of z = 0, emitting along +z), "radiance": rgb}``, ``{"name", "type": "point",
    "position": xyz (m), "intensity": rgb (W/sr)}`` or ``{"name", "type": "envmap", "file":
    "<name>.exr", "scale"}`` (a latitude-longitude radiance image, +Y up, returned as
    ``file -> (H, W, 3) float32``). Raises ValueError for an emitter of another kind.
    """
    out, images = [], {}
    for name, e in emitters.items():
        kind = e.get("type")
        if kind == "rectangle" and e.get("emitter", {}).get("type") == "area":
            m = np.asarray(e["to_world"].matrix, np.float64)
            out.append({"name": name, "type": "rectangle_area", "to_world": m.tolist(),
                        "radiance": [float(v) for v in e["emitter"]["radiance"]["value"]]})
        elif kind == "point":
            out.append({"name": name, "type": "point", "position": [float(v) for v in e["position"]],
                        "intensity": [float(v) for v in e["intensity"]["value"]]})
        elif kind == "envmap" and "bitmap" in e:
            file = f"{name}.exr"
            images[file] = np.asarray(e["bitmap"], np.float32)[..., :3]
            out.append({"name": name, "type": "envmap", "file": file, "scale": float(e.get("scale", 1.0))})
        else:
            raise ValueError(f"emitter '{name}' of type '{kind}' has no description")
    return out, images

