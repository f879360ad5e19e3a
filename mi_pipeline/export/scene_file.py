"""Write a scene (textured or not) to a file chosen by its suffix: .glb, .obj or .ply."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mi_pipeline.export.gltf import write_glb
from mi_pipeline.export.obj import write_obj
from mi_pipeline.io.ply import write_ply
from mi_pipeline.scene.mesh import Scene

SUFFIXES = (".glb", ".obj", ".ply")


def write_scene_file(
    path: str | Path,
    scene: Scene,
    basecolor: np.ndarray | None = None,
    roughness: np.ndarray | None = None,
    metallic: np.ndarray | None = None,
) -> None:
    """Write ``scene`` (with UVs) to ``path``; without maps, a uniform grey dielectric atlas."""
    p = Path(path)
    if p.suffix.lower() not in SUFFIXES:
        raise ValueError(f"{p}: unknown export format '{p.suffix}' (use one of {', '.join(SUFFIXES)})")
    if scene.uv is None:
        raise ValueError("the scene has no UV atlas to export")
    if basecolor is None:
        basecolor = np.full((8, 8, 3), 0.5, np.float32)
        roughness = np.full((8, 8), 0.6, np.float32)
        metallic = np.zeros((8, 8), np.float32)
    p.parent.mkdir(parents=True, exist_ok=True)
    if p.suffix.lower() == ".glb":
        write_glb(p, scene.vertices, scene.faces, scene.uv, basecolor, roughness, metallic, scene.normals)
    elif p.suffix.lower() == ".obj":
        write_obj(p, scene.vertices, scene.faces, scene.uv, basecolor, roughness, metallic, scene.normals)
    else:
        write_ply(p, scene.vertices, scene.faces, scene.uv, scene.normals, scene.face_part)
