"""Estimated lighting for ``refine --lighting estimate``: a low-resolution environment map plus emitter scales.

The lighting to fit is a latitude-longitude environment map of (h, w) texels (Mitsuba's
``envmap`` frame, +Y up, row 0 straight up), each texel ``exp(L)`` per channel so it
stays positive, and, where the positions of the room's emitters are known, those
emitters with their colour replaced by an unknown per-channel scale ``exp(s)`` (W/sr for
a point light, W/m²/sr for an area light). Light and albedo trade one for the other; the
caller fixes that by keeping the basecolor mean (see :func:`mean_preserving_gains`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mi_pipeline import backend

SKY = "estimated_sky"


def estimate_emitters(layout: dict[str, Any], env_res: tuple[int, int]) -> dict[str, Any]:
    """Emitters to fit: ``layout``'s point and area lights at unit white power, plus a unit environment map.

    Args:
        layout: Mitsuba emitter dicts whose positions (and shapes) are known; their values are dropped.
        env_res: (w, h) texels of the environment map.
    """
    mi = backend.mitsuba()
    out = {}
    white = {"type": "rgb", "value": [1.0, 1.0, 1.0]}
    for name, em in layout.items():
        # Shallow copies: the layout's transforms are shared, its values replaced.
        if em.get("type") == "point":
            out[name] = {**em, "intensity": white}
        elif "emitter" in em:
            out[name] = {**em, "emitter": {**em["emitter"], "radiance": white}}
    w, h = env_res
    out[SKY] = {"type": "envmap", "bitmap": mi.Bitmap(np.ones((h, w, 3), np.float32)), "scale": 1.0}
    return out


@dataclass
class LightingFit:
    """The estimated lighting's unknowns, bound to a loaded Mitsuba scene built from :func:`estimate_emitters`.

    Attributes:
        keys: Mitsuba parameter key of each scaled emitter's colour, by emitter name.
        env_key: parameter key of the environment map's data.
        env_res: (w, h) texels of the environment map.
    """

    keys: dict[str, str]
    env_key: str
    env_res: tuple[int, int]

    @staticmethod
    def bind(params: Any) -> LightingFit:
        """Find the emitters of :func:`estimate_emitters` among ``params`` (``mi.traverse`` of the scene)."""
        keys = {k.split(".")[0]: k for k in params.keys() if k.endswith((".intensity.value", ".emitter.radiance.value"))}
        env_key = f"{SKY}.data"
        h, w2, _ = params[env_key].shape
        return LightingFit(keys, env_key, (w2 - 2, h))

    @property
    def count(self) -> int:
        """Number of lights: the emitters, then the environment map."""
        return len(self.keys) + 1

    def initial(self, levels: np.ndarray) -> dict[str, Any]:
        """Unknowns for Adam with light k at ``levels[k]`` (> 0) times unit power, in :attr:`count` order:
        {"env": (h*w*3,), "emit": (3 n,)} log values ("emit" only where there are emitters)."""
        mi = backend.mitsuba()
        w, h = self.env_res
        logs = np.log(np.maximum(np.asarray(levels, np.float64), 1e-8)).astype(np.float32)
        out = {"env": mi.Float(np.full(h * w * 3, logs[-1], np.float32))}
        if self.keys:
            out["emit"] = mi.Float(np.repeat(logs[:-1], 3))
        return out

    def apply(self, opt: Any, params: Any) -> None:
        """Write ``exp`` of the unknowns in ``opt`` into ``params`` (not updated: the caller calls ``params.update()``)."""
        mi = backend.mitsuba()
        import drjit as dr

        w, h = self.env_res
        # Mitsuba pads each row of its map with the opposite edge's column on either side (it wraps in longitude).
        col = (np.arange(w + 2) - 1) % w
        idx = ((np.arange(h)[:, None, None] * w + col[None, :, None]) * 3 + np.arange(3)).ravel()
        params[self.env_key] = mi.TensorXf(dr.gather(mi.Float, dr.exp(opt["env"]), mi.UInt32(idx.astype(np.uint32))),
                                           (h, w + 2, 3))
        if self.keys:
            scale = dr.exp(opt["emit"])
            for k, key in enumerate(self.keys.values()):
                params[key] = mi.Color3f(*(dr.gather(mi.Float, scale, mi.UInt32(3 * k + c)) for c in range(3)))

    def result(self, opt: Any) -> tuple[np.ndarray, dict[str, list[float]]]:
        """The fitted environment map (h, w, 3) float32 linear radiance and each emitter's RGB power."""
        w, h = self.env_res
        env = np.exp(np.asarray(opt["env"], np.float32)).reshape(h, w, 3)
        emit = np.exp(np.asarray(opt["emit"], np.float32)).reshape(-1, 3) if self.keys else np.zeros((0, 3))
        return env, {name: emit[k].tolist() for k, name in enumerate(self.keys)}
