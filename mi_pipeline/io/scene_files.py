"""Scene files: the run directory's ``scene/`` folder (mesh.ply with per-face parts,
parts.json, scene.json), and a shipped room as files a person opens (:func:`write_scene_files`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mi_pipeline.camera import Camera, cameras_from_json, cameras_to_json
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
    parts = _parts_table(d)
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


def _parts_table(folder: Path) -> list[dict]:
    """The entries of ``folder``/parts.json ({"id", "name", "category", ...}) in part id order."""
    return sorted(json.loads((folder / "parts.json").read_text())["parts"], key=lambda p: int(p["id"]))


def read_part_categories(folder: str | Path) -> tuple[str, ...]:
    """The category of each part id of the ``parts.json`` in ``folder`` (a run's ``scene/``, a dataset
    scene): entry ``id - 1`` is part ``id``'s."""
    return tuple(p["category"] for p in _parts_table(Path(folder)))


def part_scene(scene: Scene, part: int) -> Scene:
    """The faces of part index ``part`` as a scene of their own (only the vertices they use)."""
    sel = scene.face_part == part
    used, local = np.unique(scene.faces[sel], return_inverse=True)
    return Scene(scene.vertices[used], local.reshape(-1, 3), np.zeros(int(sel.sum()), np.int32),
                 [scene.part_names[part]], [scene.part_categories[part]],
                 normals=None if scene.normals is None else scene.normals[used], name=scene.part_names[part])


def _sensor_xml(cam: Camera) -> str:
    """A Mitsuba perspective sensor element for ``cam`` (horizontal fov, to_world matrix, film size)."""
    rows = " ".join(f"{x:.9g}" for x in cam.to_world.ravel())
    return (f'    <sensor type="perspective" id="view_{cam.name}">\n'
            f'        <float name="fov" value="{cam.fov_x_deg:.9g}"/>\n        <string name="fov_axis" value="x"/>\n'
            f'        <transform name="to_world"><matrix value="{rows}"/></transform>\n'
            f'        <film type="hdrfilm"><integer name="width" value="{cam.width}"/>'
            f'<integer name="height" value="{cam.height}"/></film>\n    </sensor>\n')


def write_scene_files(folder: str | Path, scene: Scene, cameras: list[Camera]) -> None:
    """A scene as files a person opens directly: ``scene.xml`` (Mitsuba, one PLY per part under
    ``meshes/``, one sensor per camera), ``scene.glb`` (one node per part), ``parts.json``
    (part order and categories, read back by the Mitsuba loader) and ``cameras.json``."""
    import trimesh

    from mi_pipeline.render import mitsuba_scene

    d = Path(folder)
    (d / "meshes").mkdir(parents=True, exist_ok=True)
    shapes, glb = [], trimesh.Scene()
    for k, name in enumerate(scene.part_names):
        part = part_scene(scene, k)
        mitsuba_scene.mesh(part).write_ply(str(d / "meshes" / f"{name}.ply"))
        shapes.append(f'    <shape type="ply" id="{name}">\n        <string name="filename" value="meshes/{name}.ply"/>\n'
                      '        <ref id="surface"/>\n    </shape>\n')
        glb.add_geometry(trimesh.Trimesh(part.vertices, part.faces, vertex_normals=part.normals, process=False),
                         node_name=name, geom_name=name)
    bsdf = ('    <bsdf type="twosided" id="surface">\n        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>\n'
            '    </bsdf>\n')
    (d / "scene.xml").write_text('<scene version="3.0.0">\n' + bsdf + "".join(_sensor_xml(c) for c in cameras)
                                 + "".join(shapes) + "</scene>\n")
    glb.export(d / "scene.glb")
    (d / "parts.json").write_text(json.dumps(scene.parts_table(), indent=2) + "\n")
    (d / "cameras.json").write_text(json.dumps(cameras_to_json(cameras), indent=2) + "\n")
