"""Procedural PBR materials (solid textures over world points and normals) and the
prompt / example-image matching that assigns them to scene parts."""

from .image_prompt import assign_from_image
from .library import CATEGORIES, LIBRARY, Material, constant_material, get, material_stats
from .noise import cell_random, fbm, gradient_noise, turbulence, value_noise, worley
from .prompt import Assignment, assign, prompt_notes, unmatched, unplaced
from .vocab import PART_CATEGORIES

__all__ = [
    "Assignment", "CATEGORIES", "LIBRARY", "Material", "PART_CATEGORIES", "assign",
    "assign_from_image", "cell_random", "constant_material", "fbm", "get", "gradient_noise",
    "material_stats", "prompt_notes", "turbulence", "unmatched", "unplaced", "value_noise", "worley",
]
