"""The run directory's ``scene/`` folder: mesh.ply (with per-face parts), parts.json, scene.json."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mi_pipeline.camera import cameras_from_json, cameras_to_json
from mi_pipeline.io.ply import read_ply, write_ply
from mi_pipeline.scene.mesh import Scene


def write_scene(folder: str | Path, scene: Scene) -> None:
    """Write ``scene`` (with its UV atlas) into ``folder``."""
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    if scene.uv is None:
        raise ValueError("write_scene needs a scene with a UV atlas")
    write_ply(d / "mesh.ply", scene.vertices, scene.faces, scene.uv, scene.normals, scene.face_part)
    (d / "parts.json").write_text(json.dumps(scene.parts_table(), indent=2))
    meta = {"name": scene.name, "target": None if scene.target is None else [float(x) for x in scene.target]}
    if scene.first_view is not None:
        meta["first_view"] = cameras_to_json([scene.first_view])["cameras"][0]
    (d / "scene.json").write_text(json.dumps(meta, indent=2))


def read_scene(folder: str | Path) -> Scene:
    """Read a scene written by :func:`write_scene`."""
    d = Path(folder)
    mesh = read_ply(d / "mesh.ply")
    parts = json.loads((d / "parts.json").read_text())["parts"]
    meta = json.loads((d / "scene.json").read_text())
    first = cameras_from_json({"cameras": [meta["first_view"]]})[0] if "first_view" in meta else None
    return Scene(
        vertices=mesh["vertices"],
        faces=mesh["faces"],
        face_part=mesh["face_part"],
        part_names=[p["name"] for p in parts],
        part_categories=[p["category"] for p in parts],
        normals=mesh["normals"],
        uv=mesh["uv"],
        first_view=first,
        target=None if meta.get("target") is None else np.asarray(meta["target"]),
        name=meta.get("name", "scene"),
    )
