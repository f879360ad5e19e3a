"""Word lists and per-part-category material pools used by prompt matching."""

from __future__ import annotations

import re

import numpy as np

PART_CATEGORIES: tuple[str, ...] = (
    "floor", "wall", "ceiling", "furniture", "soft", "metal_fixture", "object", "appliance", "sanitary",
)


def check_parts(parts: list[tuple[str, str]]) -> None:
    """Raise ValueError naming the first (part_name, part_category) with an unknown category."""
    for name, cat in parts:
        if cat not in PART_CATEGORIES:
            raise ValueError(f"part {name!r} has unknown category {cat!r}; expected one of "
                             f"{', '.join(PART_CATEGORIES)}")


def singular(word: str) -> str:
    """Crude English singular: tiles -> tile, benches -> bench, cabinetry untouched."""
    if len(word) > 4 and word.endswith("ies"):
        return word[:-3] + "y"
    if word.endswith(("sses", "xes", "zes", "ches", "shes")):
        return word[:-2]
    if len(word) > 3 and word.endswith("s") and not word.endswith(("ss", "us", "is", "as")):
        return word[:-1]
    return word


def _srgb(r: int, g: int, b: int) -> tuple[float, float, float]:
    c = np.array([r, g, b], dtype=np.float64) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return tuple(float(v) for v in lin)


# Colour words -> linear RGB target albedo.
COLORS: dict[str, tuple[float, float, float]] = {
    "white": _srgb(240, 240, 236), "black": _srgb(30, 30, 30), "grey": _srgb(128, 128, 128),
    "gray": _srgb(128, 128, 128), "charcoal": _srgb(60, 60, 62), "red": _srgb(180, 30, 30),
    "crimson": _srgb(150, 20, 40), "burgundy": _srgb(110, 25, 40), "pink": _srgb(230, 150, 170),
    "orange": _srgb(220, 120, 40), "yellow": _srgb(230, 200, 60), "mustard": _srgb(200, 160, 40),
    "green": _srgb(60, 130, 70), "sage": _srgb(150, 170, 138), "olive": _srgb(110, 115, 60),
    "teal": _srgb(30, 120, 120), "blue": _srgb(45, 85, 170), "navy": _srgb(30, 40, 90),
    "turquoise": _srgb(60, 180, 180), "purple": _srgb(110, 60, 140), "lavender": _srgb(180, 160, 210),
    "brown": _srgb(110, 70, 40), "tan": _srgb(190, 150, 110), "beige": _srgb(215, 200, 170),
    "cream": _srgb(240, 230, 205), "ivory": _srgb(245, 240, 225), "terracotta": _srgb(190, 95, 60),
}

# Brightness modifiers multiply a tint; scale modifiers multiply the pattern size.
BRIGHTNESS: dict[str, float] = {"dark": 0.45, "deep": 0.6, "light": 1.6, "pale": 1.7, "bright": 1.3}
SCALES: dict[str, float] = {"large": 2.0, "big": 2.0, "wide": 1.8, "chunky": 2.0,
                            "small": 0.5, "tiny": 0.3, "fine": 0.5, "narrow": 0.6}

# Descriptive tags: they break ties between materials but never select one alone.
WEAK_WORDS: frozenset[str] = frozenset(
    "light dark natural rustic luxury glossy shiny matte polished smooth satin square modern "
    "industrial raw warm antique exposed reclaimed weathered painted soft".split()
)

# Nouns naming kinds of parts, by the part category they belong to: file loaders guess a part's
# category from its name with them, and a prompt clause about one of them is about such a part.
PART_NOUNS: dict[str, str] = {w: cat for cat, words in (
    ("floor", ("floor", "ground", "parquet", "floorboard")),
    ("ceiling", ("ceiling", "roof")),
    ("wall", ("wall", "window", "door")),
    ("soft", ("bed", "sofa", "couch", "armchair", "cushion", "pillow", "curtain", "rug", "carpet", "blanket", "towel",
              "mattress")),
    ("metal_fixture", ("faucet", "tap", "handle", "rail", "knob", "pipe")),
    ("appliance", ("fridge", "refrigerator", "freezer", "dishwasher", "oven", "stove", "cooktop", "microwave", "tv",
                   "television", "washer", "dryer", "hood", "monitor", "screen", "computer", "laptop")),
    ("furniture", ("table", "chair", "desk", "cabinet", "shelf", "shelve", "bookshelf", "counter", "wardrobe", "drawer",
                   "stool", "bench", "nightstand", "dresser", "sideboard", "bookcase", "storage")),
    ("sanitary", ("basin", "washbasin", "sink", "toilet", "wc", "bathtub", "tub", "bidet", "urinal")),
    ("object", ("lamp", "lampshade", "shade", "light", "pendant", "chandelier", "sconce", "vase", "bowl", "plant", "planter", "book", "cup", "bottle", "pot", "mirror",
                "chalkboard", "blackboard", "whiteboard")),
) for w in words}


def name_words(name: str) -> list[str]:
    """Lower-case words of an object name, split at case changes, digits and punctuation, crudely
    singular: "FloorLamp_Pole.001" -> ["floor", "lamp", "pole"]."""
    words = re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+", name)
    out = []
    for w in (w.lower() for w in words):
        if w not in PART_NOUNS and len(w) > 3 and w.endswith("s") and w[:-1] in PART_NOUNS:
            w = w[:-1]
        out.append(w)
    return out


def part_nouns(name: str) -> list[str]:
    """The words of ``name`` (:func:`name_words`) that name a kind of part, in order: the last heads the
    compound ("FloorLamp" -> ["floor", "lamp"], a lamp)."""
    return [w for w in name_words(name) if w in PART_NOUNS]


# Generic target words -> part categories.
TARGET_CATEGORIES: dict[str, tuple[str, ...]] = {
    "floor": ("floor",), "flooring": ("floor",), "ground": ("floor",), "parquet": ("floor",), "floorboard": ("floor",),
    "wall": ("wall",), "ceiling": ("ceiling",),
    "furniture": ("furniture",), "furnishing": ("furniture",), "woodwork": ("furniture",),
    "bedding": ("soft",), "upholstery": ("soft",), "textile": ("soft",),
    "fixture": ("metal_fixture",), "fitting": ("metal_fixture",), "hardware": ("metal_fixture",),
    "object": ("object",), "decor": ("object",), "accessory": ("object",), "ornament": ("object",),
    "appliance": ("appliance",),
}

# Words that mean the same part name.
NAME_SYNONYMS: tuple[frozenset[str], ...] = tuple(frozenset(s.split()) for s in (
    "counter countertop worktop benchtop", "fridge refrigerator", "sofa couch settee", "curtain drape", "tap faucet",
    "cupboard cabinet", "rug mat carpet", "wardrobe closet", "nightstand bedside", "chair seat",
    "lamp pendant chandelier sconce", "lampshade shade", "shelf shelve bookshelf bookcase", "planter pot",
))

# Part nouns that name a piece of a larger thing made like it (a lamp's shade, a sofa's cushion, a cabinet's
# door or drawer): an object so named under one naming a whole thing is that thing's piece, and the prompt's
# words for the thing reach it (mesh.object_in_context). A handle, a knob or a bed's pillow is made otherwise.
COMPONENT_NOUNS = frozenset("shade lampshade cushion drawer door".split())

# Materials that make sense per part category, most typical first (tie-breaks, compatibility).
SUITED: dict[str, tuple[str, ...]] = {
    "floor": ("wood_planks", "parquet", "weathered_planks", "tile_white", "tile_checker",
              "tile_terracotta", "marble_white", "marble_black", "carpet", "carpet_beige",
              "concrete_polished", "slate", "travertine", "granite", "concrete", "oak", "walnut",
              "pine", "cherry", "tile_mosaic", "rubber"),
    "wall": ("plaster_white", "paint_beige", "paint_sage", "paint_blue", "paint_grey", "brick_red",
             "brick_white", "tile_white", "tile_subway", "tile_mosaic", "concrete", "wood_planks",
             "weathered_planks", "marble_white", "travertine", "slate", "paper", "oak", "pine"),
    "ceiling": ("plaster_white", "paint_beige", "paint_grey", "paint_blue", "paint_sage", "concrete",
                "wood_planks", "pine", "oak"),
    "furniture": ("oak", "walnut", "pine", "cherry", "plastic_white", "plastic_black_matte",
                  "steel_brushed", "iron_cast", "marble_white", "marble_black", "granite",
                  "leather_brown", "leather_black", "concrete_polished", "aluminium", "chrome",
                  "brass", "plastic_red", "plastic_blue", "wood_planks", "weathered_planks", "parquet"),
    "soft": ("linen", "cotton", "velvet", "wool", "denim", "leather_brown", "leather_black", "carpet",
             "carpet_beige"),
    "metal_fixture": ("steel_brushed", "chrome", "steel_polished", "brass", "gold", "copper",
                      "aluminium", "iron_cast"),
    "object": ("ceramic_glazed", "ceramic_glazed_blue", "stoneware", "plastic_white", "plastic_red",
               "plastic_blue", "plastic_black_matte", "gold", "copper", "brass", "chrome",
               "marble_white", "paper", "cardboard", "rubber", "oak", "walnut", "leather_brown"),
    "appliance": ("plastic_white", "steel_brushed", "steel_polished", "plastic_black_matte",
                  "aluminium", "chrome", "iron_cast"),
    "sanitary": ("ceramic_glazed", "plastic_white", "marble_white", "stoneware", "concrete_polished",
                 "steel_polished", "steel_brushed", "granite", "marble_black", "copper", "brass"),
}

# Seeded default picks per part category (repeats weight the draw).
DEFAULTS: dict[str, tuple[str, ...]] = {
    "floor": ("wood_planks", "wood_planks", "parquet", "weathered_planks", "tile_white",
              "tile_terracotta", "carpet", "carpet_beige", "marble_white", "concrete_polished",
              "slate", "travertine"),
    "wall": ("plaster_white", "plaster_white", "paint_beige", "paint_sage", "paint_blue",
             "paint_grey", "brick_white", "concrete"),
    "ceiling": ("plaster_white", "plaster_white", "plaster_white", "paint_beige", "concrete"),
    "furniture": ("oak", "oak", "walnut", "walnut", "pine", "cherry", "plastic_white"),
    "soft": ("linen", "cotton", "velvet", "wool"),
    "metal_fixture": ("steel_brushed", "chrome", "brass", "iron_cast"),
    "object": ("ceramic_glazed", "ceramic_glazed_blue", "stoneware", "plastic_red", "plastic_blue",
               "plastic_white", "brass", "copper"),
    "appliance": ("plastic_white", "steel_brushed", "plastic_black_matte"),
    "sanitary": ("ceramic_glazed", "ceramic_glazed", "ceramic_glazed", "plastic_white"),
}

# Seeded default picks of the parts a noun names, where its category's would be wrong (a book of copper,
# a white screen); the part's own seed draws among them as among an object's defaults.
NOUN_DEFAULTS: dict[str, tuple[str, ...]] = {
    "book": ("paper", "cardboard", "leather_brown", "plastic_red", "plastic_blue"),
    **{w: ("plastic_black_matte",) for w in ("monitor", "screen", "computer", "laptop", "tv", "television")},
}

# Style words -> preferred materials for seeded defaults.
STYLES: dict[str, frozenset[str]] = {k: frozenset(v.split()) for k, v in {
    "rustic": "weathered_planks pine oak brick_red tile_terracotta linen wool iron_cast stoneware slate",
    "farmhouse": "weathered_planks pine oak brick_white linen cotton iron_cast stoneware",
    "industrial": "concrete concrete_polished brick_red steel_brushed iron_cast leather_black "
                  "plastic_black_matte wood_planks",
    "modern": "concrete_polished plaster_white paint_grey plastic_white steel_brushed chrome "
              "tile_white walnut wool ceramic_glazed",
    "minimalist": "plaster_white concrete_polished plastic_white oak cotton ceramic_glazed "
                  "steel_brushed",
    "scandinavian": "oak pine wood_planks plaster_white paint_grey linen wool cotton "
                    "ceramic_glazed",
    "luxury": "marble_white marble_black walnut velvet gold brass chrome ceramic_glazed "
              "plaster_white",
    "luxurious": "marble_white marble_black walnut velvet gold brass chrome ceramic_glazed "
                 "plaster_white",
    "cozy": "oak wood_planks carpet_beige paint_beige linen wool velvet stoneware brass",
    "mediterranean": "tile_terracotta travertine plaster_white linen stoneware ceramic_glazed_blue",
    "retro": "tile_checker plastic_red cherry velvet chrome paint_sage",
}.items()}

# Seeded accent palettes for soft furnishings and objects (colour words).
PALETTES: tuple[tuple[str, ...], ...] = (
    ("beige", "cream", "terracotta"), ("white", "grey", "navy"), ("sage", "cream", "olive"),
    ("blue", "white", "mustard"), ("burgundy", "beige", "charcoal"), ("teal", "ivory", "orange"),
)
