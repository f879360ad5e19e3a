"""The procedural PBR material library.

A `Material` is a solid texture: a pattern kernel (patterns.py) evaluated on world
positions (meters, Y up) and normals, mapped through a linear-RGB colour palette and a
perceptual roughness range, with a constant metallic value. No UVs, no seams.
"""

from __future__ import annotations

import difflib
import zlib
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .patterns import PATTERNS

CATEGORIES: tuple[str, ...] = (
    "wood", "stone", "tile", "fabric", "carpet", "concrete", "plaster", "metal", "plastic",
    "ceramic", "leather", "paper", "rubber", "brick",
)

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class Material:
    """A named procedural material.

    colors: linear-RGB palette (K, 3) swept by the pattern's t field (K >= 2, or 1 for
    constant materials); roughness: (lo, hi) perceptual roughness range swept by the r
    field; metallic: 1 for metals, 0 for dielectrics; scale: meters per pattern unit
    (ring spacing, board width, tile size, ...); pattern: a key of PATTERNS or "constant";
    options: pattern knobs as (name, value) pairs.
    """

    name: str
    category: str
    tags: tuple[str, ...]
    colors: tuple[RGB, ...]
    roughness: tuple[float, float]
    metallic: float
    scale: float
    pattern: str
    options: tuple[tuple[str, float], ...] = ()

    @property
    def is_constant(self) -> bool:
        return self.pattern == "constant"

    @classmethod
    def constant(cls, name: str, basecolor: RGB, roughness: float, metallic: float,
                 category: str | None = None) -> "Material":
        """A spatially constant material (basecolor linear RGB, perceptual roughness)."""
        cat = category or ("metal" if metallic >= 0.5 else "plastic")
        return cls(name, cat, (), (tuple(float(c) for c in basecolor),), (float(roughness),) * 2,
                   float(metallic), 1.0, "constant")

    def evaluate(self, points: np.ndarray, normals: np.ndarray, seed: int = 0,
                 tint: np.ndarray | None = None, scale: float = 1.0
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Evaluate at world points (N, 3) meters with normals (N, 3).

        tint: linear RGB multiplier (3,) on the basecolor; scale: multiplies the pattern
        size. Returns basecolor (N, 3) linear RGB, roughness (N,) perceptual and metallic
        (N,), all float32 in [0, 1].
        """
        p = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        n = np.asarray(normals, dtype=np.float32).reshape(-1, 3)
        if len(p) != len(n):
            raise ValueError(f"points {p.shape} and normals {n.shape} differ in length")
        tint_v = np.ones(3, np.float32) if tint is None else np.asarray(tint, np.float32).reshape(3)
        pal = np.asarray(self.colors, dtype=np.float32)
        metallic = np.full(len(p), self.metallic, dtype=np.float32)
        if self.is_constant:
            base = np.broadcast_to(pal[0] * tint_v, (len(p), 3)).astype(np.float32)
            rough = np.full(len(p), self.roughness[0], dtype=np.float32)
            return np.clip(base, 0.0, 1.0), rough, metallic
        # Per-material seed so two materials never share a noise field.
        mseed = (int(seed) * 1_000_003 + zlib.crc32(self.name.encode())) & 0x7FFFFFFF
        t, r = PATTERNS[self.pattern](p / np.float32(self.scale * scale), n, mseed, dict(self.options))
        # Piecewise-linear palette lookup along t.
        x = t * np.float32(len(pal) - 1)
        i = np.clip(np.floor(x).astype(np.intp), 0, len(pal) - 2)
        f = (x - i)[:, None]
        base = (pal[i] * (1.0 - f) + pal[i + 1] * f) * tint_v
        # Dielectric albedos stay physically plausible; metal F0 may reach 1.
        lo, hi = (0.0, 1.0) if self.metallic >= 0.5 else (0.02, 0.9)
        base = np.clip(base, lo, hi).astype(np.float32)
        r_lo, r_hi = self.roughness
        rough = (np.float32(r_lo) + np.float32(r_hi - r_lo) * r).astype(np.float32)
        return base, np.clip(rough, r_lo, r_hi), metallic


constant_material = Material.constant


def _s(r: int, g: int, b: int) -> RGB:
    """sRGB 0-255 -> linear RGB (palettes below are written as sRGB picks)."""
    c = np.array([r, g, b], dtype=np.float64) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return tuple(round(float(v), 4) for v in lin)


def _m(name: str, category: str, tags: str, colors: list[RGB], roughness: tuple[float, float],
       scale: float, pattern: str, metallic: float = 0.0, **options: float) -> Material:
    return Material(name, category, tuple(tags.split()), tuple(colors), roughness, metallic, scale,
                    pattern, tuple(sorted(options.items())))


_WOOD_SEAM = _s(40, 28, 20)

_MATERIALS: list[Material] = [
    # Woods: solid rings (scale = ring spacing) or boards (scale = board width).
    _m("oak", "wood", "oak birch maple beech plywood wood wooden timber hardwood light natural",
       [_s(120, 84, 50), _s(170, 125, 80), _s(200, 160, 110)], (0.45, 0.7), 0.01, "wood"),
    _m("walnut", "wood", "walnut wood wooden timber hardwood dark brown",
       [_s(50, 32, 22), _s(90, 60, 40), _s(125, 88, 60)], (0.4, 0.65), 0.008, "wood"),
    _m("pine", "wood", "pine wood wooden timber softwood light yellow knotty rustic",
       [_s(170, 120, 70), _s(215, 175, 120), _s(235, 205, 155)], (0.5, 0.75), 0.014, "wood", contrast=0.6),
    _m("cherry", "wood", "cherry mahogany wood wooden timber red reddish",
       [_s(110, 50, 30), _s(160, 85, 55), _s(190, 115, 80)], (0.35, 0.6), 0.008, "wood"),
    _m("wood_planks", "wood", "planks plank floorboards boards hardwood laminate oak wood wooden",
       [_WOOD_SEAM, _s(125, 88, 55), _s(170, 128, 85), _s(205, 165, 115)], (0.35, 0.7), 0.14, "planks",
       length=7.0, rings=12.0),
    _m("weathered_planks", "wood", "planks boards weathered whitewashed barnwood reclaimed grey rustic wood",
       [_s(50, 48, 45), _s(120, 112, 100), _s(160, 150, 135), _s(195, 185, 170)], (0.6, 0.85), 0.18,
       "planks", length=5.0, rings=8.0),
    _m("parquet", "wood", "parquet basketweave blocks wood wooden hardwood",
       [_WOOD_SEAM, _s(110, 70, 40), _s(150, 100, 60), _s(185, 135, 85)], (0.3, 0.6), 0.32, "parquet",
       slats=4.0, rings=5.0),
    # Stone.
    _m("marble_white", "stone", "marble white carrara calacatta polished luxury stone",
       [_s(235, 233, 228), _s(215, 212, 208), _s(120, 120, 125)], (0.08, 0.25), 0.35, "marble"),
    _m("marble_black", "stone", "marble black nero marquina dark polished luxury stone",
       [_s(25, 25, 28), _s(45, 45, 50), _s(200, 200, 200)], (0.08, 0.25), 0.35, "marble", sharp=14.0),
    _m("marble_green", "stone", "marble green verde emerald polished stone",
       [_s(20, 60, 45), _s(40, 90, 65), _s(190, 210, 195)], (0.08, 0.25), 0.3, "marble"),
    _m("granite", "stone", "granite quartz terrazzo speckled countertop grey gray stone",
       [_s(60, 60, 62), _s(120, 118, 115), _s(190, 185, 180), _s(28, 28, 28)], (0.15, 0.45), 0.006,
       "granite"),
    _m("slate", "stone", "slate flagstone grey gray dark rustic stone",
       [_s(45, 50, 55), _s(75, 80, 85), _s(110, 112, 115)], (0.55, 0.85), 0.25, "slate"),
    _m("travertine", "stone", "travertine limestone beige cream sandstone stone",
       [_s(180, 160, 130), _s(215, 198, 170), _s(232, 220, 198)], (0.4, 0.7), 0.3, "concrete", pores=0.8),
    # Tiles: scale = tile width.
    _m("tile_white", "tile", "tile tiles tiled white ceramic glossy square",
       [_s(170, 168, 160), _s(238, 238, 235), _s(225, 225, 222)], (0.08, 0.6), 0.2, "tiles", grout=0.025),
    _m("tile_subway", "tile", "tile tiles tiled subway metro white glossy backsplash",
       [_s(90, 90, 90), _s(240, 240, 238), _s(228, 230, 228)], (0.08, 0.6), 0.15, "tiles",
       aspect=0.5, offset=0.5, grout=0.03),
    _m("tile_checker", "tile", "tile tiles tiled checker checkerboard chequered black white diner",
       [_s(120, 120, 120), _s(30, 30, 30), _s(235, 235, 230)], (0.1, 0.6), 0.3, "tiles", checker=1.0),
    _m("tile_terracotta", "tile", "tile tiles tiled terracotta clay cotto quarry orange red rustic",
       [_s(150, 140, 125), _s(165, 80, 50), _s(200, 110, 70)], (0.5, 0.9), 0.3, "tiles",
       vary=0.9, surface=0.15),
    _m("tile_mosaic", "tile", "tile tiles tiled mosaic pool blue",
       [_s(200, 200, 195), _s(40, 90, 150), _s(70, 140, 190), _s(150, 200, 220), _s(230, 240, 240)],
       (0.1, 0.7), 0.025, "tiles", grout=0.06, pick=1.0, ncolors=5.0),
    # Fabrics: scale = thread / tuft size; large-scale drift keeps them varied at room scale.
    _m("linen", "fabric", "linen fabric cloth textile flax beige natural bedding sheets",
       [_s(150, 135, 115), _s(200, 185, 160), _s(230, 220, 200)], (0.8, 1.0), 0.002, "weave"),
    _m("cotton", "fabric", "cotton canvas fabric cloth textile white bedding sheets",
       [_s(195, 195, 192), _s(228, 228, 226), _s(245, 245, 243)], (0.85, 1.0), 0.0015, "weave", drift=0.02),
    _m("denim", "fabric", "denim jeans indigo blue fabric cloth textile",
       [_s(30, 45, 80), _s(50, 70, 115), _s(110, 130, 165)], (0.8, 1.0), 0.0012, "weave", drift=0.02),
    _m("velvet", "fabric", "velvet velour plush red crimson luxurious fabric upholstery",
       [_s(60, 14, 20), _s(120, 22, 32), _s(170, 50, 60)], (0.8, 1.0), 0.002, "pile", patch=0.04),
    _m("wool", "fabric", "wool felt knit blanket throw grey gray fabric",
       [_s(95, 95, 98), _s(140, 140, 142), _s(175, 175, 176)], (0.85, 1.0), 0.004, "pile", patch=0.05),
    # Carpets.
    _m("carpet", "carpet", "carpet carpeted rug grey gray",
       [_s(80, 78, 75), _s(120, 118, 112), _s(150, 148, 140)], (0.85, 1.0), 0.003, "pile",
       patch=0.02, amp=0.6),
    _m("carpet_beige", "carpet", "carpet carpeted rug beige cream wool",
       [_s(150, 130, 100), _s(190, 170, 140), _s(215, 200, 175)], (0.85, 1.0), 0.003, "pile",
       patch=0.02, amp=0.6),
    # Concrete.
    _m("concrete", "concrete", "concrete cement grey gray industrial raw brutalist",
       [_s(105, 105, 100), _s(145, 143, 138), _s(175, 173, 168)], (0.6, 0.9), 0.4, "concrete"),
    _m("concrete_polished", "concrete", "concrete polished screed microcement smooth grey gray modern",
       [_s(120, 120, 118), _s(160, 158, 155), _s(185, 183, 180)], (0.2, 0.45), 0.6, "concrete", pores=0.3),
    # Plaster and paint.
    _m("plaster_white", "plaster", "plaster stucco white matte paint painted",
       [_s(212, 209, 202), _s(235, 233, 228), _s(245, 244, 240)], (0.75, 0.95), 0.5, "plaster", amp=0.25),
    _m("paint_beige", "plaster", "paint painted beige cream sand warm",
       [_s(200, 185, 160), _s(220, 205, 180), _s(230, 218, 196)], (0.6, 0.85), 0.5, "plaster", amp=0.15),
    _m("paint_sage", "plaster", "paint painted green sage olive",
       [_s(130, 150, 120), _s(150, 170, 138), _s(165, 183, 152)], (0.6, 0.85), 0.5, "plaster", amp=0.15),
    _m("paint_blue", "plaster", "paint painted blue",
       [_s(90, 125, 165), _s(110, 145, 185), _s(125, 160, 198)], (0.6, 0.85), 0.5, "plaster", amp=0.15),
    _m("paint_grey", "plaster", "paint painted grey gray",
       [_s(130, 130, 132), _s(150, 150, 152), _s(165, 165, 167)], (0.6, 0.85), 0.5, "plaster", amp=0.15),
    # Metals: linear F0-like basecolors, metallic = 1.
    _m("steel_brushed", "metal", "steel brushed stainless satin inox metal metallic",
       [(0.50, 0.49, 0.47), (0.60, 0.59, 0.57)], (0.3, 0.45), 0.2, "brushed", metallic=1.0),
    _m("steel_polished", "metal", "steel polished stainless mirror metal metallic",
       [(0.52, 0.51, 0.49), (0.59, 0.58, 0.56)], (0.08, 0.2), 0.3, "polished", metallic=1.0),
    _m("chrome", "metal", "chrome chromed chromium mirror shiny silver metal metallic",
       [(0.52, 0.53, 0.53), (0.58, 0.59, 0.59)], (0.05, 0.12), 0.3, "polished", metallic=1.0),
    _m("gold", "metal", "gold golden gilded gilt yellow luxury metal metallic",
       [(0.92, 0.70, 0.30), (1.0, 0.77, 0.34)], (0.1, 0.25), 0.3, "polished", metallic=1.0),
    _m("copper", "metal", "copper coppery rose metal metallic",
       [(0.86, 0.57, 0.47), (0.95, 0.64, 0.54)], (0.15, 0.35), 0.3, "polished", metallic=1.0),
    _m("brass", "metal", "brass bronze antique yellow metal metallic",
       [(0.82, 0.68, 0.38), (0.91, 0.78, 0.42)], (0.2, 0.4), 0.25, "brushed", metallic=1.0),
    _m("aluminium", "metal", "aluminium aluminum alu anodized silver satin metal metallic",
       [(0.85, 0.86, 0.87), (0.92, 0.92, 0.93)], (0.3, 0.5), 0.3, "polished", metallic=1.0),
    _m("iron_cast", "metal", "iron cast wrought black dark industrial metal metallic",
       [(0.20, 0.20, 0.21), (0.31, 0.31, 0.32)], (0.5, 0.8), 0.1, "speckle", metallic=1.0),
    # Plastics.
    _m("plastic_red", "plastic", "plastic red glossy shiny lacquer lacquered",
       [(0.52, 0.03, 0.03), (0.62, 0.04, 0.04)], (0.15, 0.3), 0.4, "polished", amp=0.5),
    _m("plastic_blue", "plastic", "plastic blue glossy shiny lacquer lacquered",
       [(0.03, 0.10, 0.48), (0.04, 0.13, 0.58)], (0.15, 0.3), 0.4, "polished", amp=0.5),
    _m("plastic_white", "plastic", "plastic white glossy shiny lacquer lacquered abs",
       [(0.74, 0.74, 0.72), (0.82, 0.82, 0.80)], (0.15, 0.3), 0.4, "polished", amp=0.5),
    _m("plastic_black_matte", "plastic", "plastic black matte dark",
       [(0.025, 0.025, 0.025), (0.04, 0.04, 0.04)], (0.6, 0.8), 0.2, "speckle"),
    # Ceramics.
    _m("ceramic_glazed", "ceramic", "ceramic glazed porcelain pottery china white glossy",
       [_s(228, 226, 218), _s(245, 243, 238)], (0.1, 0.2), 0.15, "polished", amp=0.8),
    _m("ceramic_glazed_blue", "ceramic", "ceramic glazed porcelain pottery cobalt blue glossy",
       [_s(28, 55, 115), _s(55, 95, 165)], (0.1, 0.2), 0.15, "polished", amp=1.0),
    _m("stoneware", "ceramic", "stoneware earthenware clay pottery ceramic matte brown",
       [_s(150, 120, 95), _s(185, 160, 135)], (0.5, 0.8), 0.05, "speckle"),
    # Leather: scale = pebble size.
    _m("leather_brown", "leather", "leather brown tan cognac saddle",
       [_s(70, 40, 22), _s(120, 72, 40), _s(150, 95, 55)], (0.45, 0.75), 0.003, "leather"),
    _m("leather_black", "leather", "leather black dark",
       [_s(28, 28, 30), _s(40, 39, 42), _s(60, 59, 62)], (0.35, 0.6), 0.003, "leather"),
    # Others.
    _m("rubber", "rubber", "rubber black tyre tire mat matte dark",
       [_s(40, 40, 40), _s(58, 58, 58)], (0.8, 0.95), 0.1, "speckle"),
    _m("paper", "paper", "paper white sheet stationery",
       [_s(215, 212, 200), _s(235, 232, 222), _s(248, 246, 240)], (0.75, 0.95), 0.3, "fibers"),
    _m("cardboard", "paper", "cardboard kraft carton box brown paper",
       [_s(140, 105, 70), _s(175, 140, 100), _s(195, 160, 120)], (0.8, 0.95), 0.2, "fibers", stripes=0.5),
    _m("brick_red", "brick", "brick bricks brickwork red exposed industrial",
       [_s(170, 165, 155), _s(120, 50, 35), _s(165, 75, 50)], (0.7, 0.95), 0.225, "tiles",
       aspect=0.3, offset=0.5, grout=0.045, vary=0.9, surface=0.25, grain=8.0),
    _m("brick_white", "brick", "brick bricks brickwork white painted whitewashed",
       [_s(200, 198, 192), _s(215, 213, 205), _s(238, 236, 230)], (0.7, 0.95), 0.225, "tiles",
       aspect=0.3, offset=0.5, grout=0.045, vary=0.6, surface=0.2, grain=8.0),
]

LIBRARY: dict[str, Material] = {m.name: m for m in _MATERIALS}


def get(name: str) -> Material:
    """The library material called `name` (case, spaces and hyphens ignored).

    Raises ValueError naming close matches when there is none.
    """
    key = name.strip().lower().replace(" ", "_").replace("-", "_")
    if key in LIBRARY:
        return LIBRARY[key]
    close = difflib.get_close_matches(key, list(LIBRARY), n=5, cutoff=0.5)
    close += [m for m in LIBRARY if key and key in m and m not in close]
    hint = ", ".join(close[:6]) if close else ", ".join(list(LIBRARY)[:8]) + ", ..."
    raise ValueError(f"unknown material {name!r}; close names: {hint}")


@lru_cache(maxsize=None)
def material_stats(material: Material) -> tuple[np.ndarray, float]:
    """Mean linear basecolor (3,) and mean roughness of a material over three 1 m
    axis-aligned squares (a fixed probe, seed 0): its representative appearance."""
    g = np.linspace(0.0, 1.0, 48, dtype=np.float32)
    a, b = (x.ravel() for x in np.meshgrid(g, g))
    z = np.zeros_like(a)
    pts = np.concatenate([np.stack(s, 1) for s in ((a, z, b), (a, b, z), (z, a, b))])
    nrm = np.repeat(np.eye(3, dtype=np.float32)[[1, 2, 0]], len(a), axis=0)
    base, rough, _ = material.evaluate(pts, nrm, seed=0)
    return base.mean(axis=0), float(rough.mean())


# Per-channel tint bounds: wide enough to turn a near-black channel into a colour (a red
# velvet's green mean is 0.015; "green velvet" needs about 17x of it), narrow enough to
# keep a tint finite where a channel is 0.
TINT_RANGE = (0.02, 25.0)


def tint_to(material: Material, target: np.ndarray) -> np.ndarray:
    """(3,) linear multiplier taking ``material``'s mean basecolor to the linear RGB ``target``
    (3,), per channel, within :data:`TINT_RANGE`."""
    mean, _ = material_stats(material)
    return np.clip(np.asarray(target, np.float64) / np.maximum(mean, 1e-3), *TINT_RANGE)
