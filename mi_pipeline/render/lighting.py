"""Lighting presets for ground-truth renders and relighting, and the tonemapper.

Presets are Mitsuba emitter dicts built from the scene's bounds:
- ``room``: a warm area skylight above the room's open top and two point lights inside
  it, towards the open front so that surfaces facing the cameras are lit directly (the scenes have an open top, so the area light faces down).
- ``envmap``: a procedural sky (latitude-longitude, +Y up) with a sun, lighting the room
  through its open top and front.
Every preset comes with a fixed exposure so that all views of a scene share one tonemap
(a per-view exposure would make consistent materials flicker).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mi_pipeline import backend
from mi_pipeline.io.images import linear_to_srgb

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
