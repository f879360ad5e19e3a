"""Export a textured scene: glTF 2.0 binary, OBJ + MTL, and Mitsuba 3 XML + PLY."""

from mi_pipeline.export.common import basecolor_png, metallic_roughness_png, vertex_normals, write_texture_pngs
from mi_pipeline.export.gltf import write_glb
from mi_pipeline.export.mitsuba_xml import (
    constant_emitter_xml,
    envmap_emitter_xml,
    write_mitsuba_xml,
)
from mi_pipeline.export.obj import write_obj
from mi_pipeline.io.ply import write_ply

__all__ = [
    "basecolor_png",
    "constant_emitter_xml",
    "envmap_emitter_xml",
    "metallic_roughness_png",
    "vertex_normals",
    "write_glb",
    "write_mitsuba_xml",
    "write_obj",
    "write_ply",
    "write_texture_pngs",
]
