"""Load scenes from files (OBJ, PLY, GLB/glTF, FBX, COLLADA, USD, Mitsuba XML) or shipped names.

Part names come from object / group / node / material names, PLY face labels or Mitsuba
shape ids; cameras from glTF camera nodes, USD cameras and Mitsuba sensors. :func:`load` brings a file
to Y up and meters (see :mod:`mi_pipeline.scene.conform`). Any reader failure becomes a
:class:`SceneError` with one line naming the file and the problem.
"""

from __future__ import annotations

import io
import json
import logging
import re
from pathlib import Path

import numpy as np

from mi_pipeline.camera import Camera
from mi_pipeline.scene.conform import (choose_up, clean_faces, orient, rescale, shell_categories, split_shell,
                                      upright_cameras)
from mi_pipeline.scene.assimp_files import ASSIMP_SUFFIXES, load_assimp
from mi_pipeline.scene.file_cameras import gltf_cameras, mitsuba_cameras
from mi_pipeline.scene.gltf_plain import GltfError, plain_glb
from mi_pipeline.scene.mesh import (Scene, SceneError, category_for, merge_parts, object_in_context, own_vertices,
                                    part_label, to_world, unique_name)
from mi_pipeline.scene.usd import USD_SUFFIXES, load_usd

MESH_SUFFIXES = (".obj", ".ply", ".glb", ".gltf", ".off", ".stl")
SCENE_SUFFIXES = MESH_SUFFIXES + USD_SUFFIXES + ASSIMP_SUFFIXES + (".xml",)


def load(spec: str, seed: int = 0, up: str = "auto", scale: float | None = None,
         cameras: list[Camera] | None = None) -> Scene:
    """A shipped scene name (see ``mi-pipeline scene list``) or a scene file path.

    A file is brought to the project's frame: ``up`` names its up axis ('y' or 'z'; Z-up
    files are rotated to Y up; 'auto': the axis a USD stage states, else Z when its floors face Z
    or its furniture rests along Z, :func:`~mi_pipeline.scene.conform.choose_up`), ``scale``
    multiplies its units into meters (None: the unit an OBJ or a USD stage states, as SketchUp's
    "# File units = inches" or ``metersPerUnit``, else a room-scale file of
    hundreds or thousands of units is taken as centimetres or millimetres), zero-area and duplicate faces are dropped, a single part enclosing
    the whole room is split into floor, walls and ceiling, and shell parts whose names say
    nothing get those categories by their shape; each change is logged as one warning line. Shipped scenes ignore ``up`` and ``scale``.
    ``cameras`` (e.g. a transforms.json's, in the frame the file is written in) take the place
    of the file's own and are turned and scaled with it; where they then stand along another axis
    than Y, they are turned upright (:func:`~mi_pipeline.scene.conform.upright_cameras`).
    """
    from mi_pipeline.scene.procedural import SCENES

    if spec in SCENES:
        scene = SCENES[spec](seed)
        return scene if cameras is None else _with_auto_view(scene, cameras, spec)
    path = Path(spec)
    if not path.exists():
        raise SceneError(f"{spec}: no such file, and not a shipped scene ({', '.join(SCENES)})")
    suffix = path.suffix.lower()
    stated = None
    if suffix == ".xml":
        scene, file_cameras = load_mitsuba_xml(path)
    elif suffix == ".obj":
        (scene, stated), file_cameras = load_obj(path), []
    elif suffix in MESH_SUFFIXES:
        scene, file_cameras = load_mesh_file(path)
    elif suffix in ASSIMP_SUFFIXES:
        scene, file_cameras = load_assimp(path), []
    elif suffix in USD_SUFFIXES:
        scene, file_cameras, stated_up, stated = load_usd(path)
        # A stage states its up axis (glTF's Y is only a convention exporters may ignore).
        up = stated_up if up == "auto" and stated_up else up
    else:
        raise SceneError(f"{spec}: unknown scene format '{suffix}' (use one of {', '.join(SCENE_SUFFIXES)})")
    given, turned = cameras, None
    cameras = file_cameras if given is None else given
    up, hint = choose_up(scene, up)
    scene, cameras = orient(scene, cameras, up)
    scene, cameras, note = rescale(scene, cameras, scale, stated)
    if given is not None:
        cameras, turned = upright_cameras(cameras, scene.bbox)
    scene, cleaned = clean_faces(scene)
    scene, shell = split_shell(scene)
    scene, shaped = shell_categories(scene)
    for line in (hint, note, turned, cleaned, shell, shaped):
        if line:
            logging.getLogger("mi_pipeline").warning(f"{path.name}: {line}")
    return _with_auto_view(scene, cameras, path.name)


def load_obj(path: Path) -> tuple[Scene, str | None]:
    """Load an OBJ file with its ``vt`` / ``vn``: one part per ``o`` object / ``g`` group
    (per ``usemtl`` material within one group), and the unit the file states (or None)."""
    from mi_pipeline.scene.obj import read_obj

    try:
        mesh = read_obj(path)
    except (OSError, ValueError) as e:
        raise SceneError(f"{path}: cannot read .obj file: {e}") from None
    if len(mesh.faces) == 0:
        raise SceneError(f"{path}: the file holds no triangles")
    taken: set[str] = set()
    names = [unique_name(label, taken) for label in mesh.labels]
    try:
        # OBJ texture coordinates have v up; the project's v = 0 is the top image row.
        uv = None if mesh.uv is None else np.column_stack([mesh.uv[:, 0], 1.0 - mesh.uv[:, 1]])
        scene = Scene(mesh.vertices, mesh.faces, mesh.face_label, names, [category_for(n) for n in names],
                      normals=mesh.normals, uv=uv, name=path.stem)
    except SceneError as e:
        raise SceneError(f"{path}: {e}") from None
    return scene, mesh.unit


def _ancestors(node: str, parents: dict, root: str) -> list[str]:
    """The names of ``node``'s ancestors in a trimesh scene graph, nearest first, its root frame left out."""
    out, up = [], parents.get(node)
    while up is not None and up != root and up not in out:
        out.append(str(up))
        up = parents.get(up)
    return out


def load_mesh_file(path: Path) -> tuple[Scene, list[Camera]]:
    """Load a PLY / glTF / GLB / OFF / STL file with trimesh, one part per node (named by
    :func:`~mi_pipeline.scene.mesh.part_label`) or per PLY face label, and its cameras; a glTF
    with Draco, quantized or instanced meshes is made plain first (:mod:`~mi_pipeline.scene.gltf_plain`)."""
    import trimesh

    logging.getLogger("trimesh").setLevel(logging.ERROR)
    try:
        plain = plain_glb(path) if path.suffix.lower() in (".glb", ".gltf") else None
    except GltfError as e:
        raise SceneError(f"{path}: {e}") from None
    except (OSError, ValueError) as e:
        raise SceneError(f"{path}: cannot read {path.suffix} file: {_reason(e)}") from None
    try:
        with np.errstate(all="ignore"):
            source = str(path) if plain is None else io.BytesIO(plain)
            loaded = trimesh.load(source, file_type=None if plain is None else "glb", force="scene", process=False)
    except Exception as e:  # trimesh raises many types on malformed files
        raise SceneError(f"{path}: cannot read {path.suffix} file: {_reason(e)}") from None
    pieces, uvs = [], []
    taken: set[str] = set()
    try:
        items = []
        parents = loaded.graph.transforms.parents
        for node in loaded.graph.nodes_geometry:
            transform, geom_name = loaded.graph[node]
            geom = loaded.geometry.get(geom_name)
            if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
                continue
            items.append((node, geom_name, np.asarray(transform, float), geom))
        for node, geom_name, transform, geom in items:
            has_normals = "vertex_normals" in geom._cache or getattr(geom, "_vertex_normals", None) is not None
            v, faces, n = to_world(geom.vertices, geom.faces, transform, geom.vertex_normals if has_normals else None)
            mat = getattr(getattr(geom.visual, "material", None), "name", None)
            # trimesh hangs each primitive of a multi-primitive glTF mesh under its node as "<node>_<k>".
            obj, parent = str(node), str(parents.get(node))
            obj = parent if re.fullmatch(re.escape(parent) + r"_\d+", obj) else obj
            obj = object_in_context(obj, _ancestors(obj, parents, loaded.graph.base_frame))
            label = part_label(obj, None if mat is None else str(mat), len(items) == 1)
            t = getattr(geom.visual, "uv", None)
            # trimesh gives v up; the project's v = 0 is the top image row.
            t = None if t is None or len(t) != len(v) else np.column_stack([t[:, 0], 1.0 - t[:, 1]]).astype(np.float64)
            groups = _face_groups(path, geom, faces, label)
            for sub, fs in groups:
                name = unique_name(sub, taken)
                if len(groups) == 1:
                    pieces.append((name, category_for(name), v, fs, n))
                    uvs.append(t)
                    continue
                # Each labelled piece keeps only its own vertices.
                local, v_own, n_own, t_own = own_vertices(fs, v, n, t)
                pieces.append((name, category_for(name), v_own, local, n_own))
                uvs.append(t_own)
    except Exception as e:
        raise SceneError(f"{path}: malformed mesh data: {_reason(e)}") from None
    if not pieces:
        raise SceneError(f"{path}: the file holds no triangles")
    if any(p[4] is None for p in pieces):
        pieces = [(a, b, v, f, None) for a, b, v, f, _ in pieces]
    try:
        scene = merge_parts(pieces, name=path.stem, uvs=uvs)
        cameras = gltf_cameras(path) if path.suffix.lower() in (".glb", ".gltf") else []
    except SceneError as e:
        raise SceneError(f"{path}: {e}") from None
    except (ValueError, KeyError, IndexError, TypeError) as e:
        raise SceneError(f"{path}: malformed camera: {_reason(e)}") from None
    return scene, cameras


# Integer per-face PLY properties that label parts, in order of preference.
PLY_FACE_LABELS = ("part", "part_id", "label", "object_id", "object", "segment", "instance", "material_index")


def _face_groups(path: Path, geom: object, faces: np.ndarray, label: str) -> list[tuple[str, np.ndarray]]:
    """(name, faces (F', 3)) per part of one trimesh geometry, of its (F, 3) ``faces`` as placed: split by a PLY
    per-face label when present.

    Label values name parts through a ``parts.json`` beside the file (the run directory's
    format: value k is entry k) when there is one, else as "PROPERTY_VALUE".
    """
    raw = getattr(geom, "metadata", {}).get("_ply_raw", {}).get("face", {}).get("data")
    names = getattr(getattr(raw, "dtype", None), "names", None) or ()
    prop = next((k for k in PLY_FACE_LABELS if k in names and np.issubdtype(raw[k].dtype, np.integer)), None)
    if prop is None or len(raw[prop]) != len(faces):
        return [(label, faces)]
    values = np.asarray(raw[prop]).reshape(-1)
    table = path.with_name("parts.json")
    known = [p["name"] for p in json.loads(table.read_text())["parts"]] if table.is_file() else []
    return [(known[v] if 0 <= v < len(known) else f"{prop}_{v}", faces[values == v]) for v in np.unique(values).tolist()]


def _reason(e: Exception) -> str:
    """One line describing a reader exception."""
    if isinstance(e, (FileNotFoundError, KeyError)):
        return f"missing referenced file or field {e}"
    text = str(e).strip().splitlines()
    return text[0] if text else f"inconsistent data ({type(e).__name__})"


def load_mitsuba_xml(path: Path) -> tuple[Scene, list[Camera]]:
    """Load the meshes and perspective sensors of a Mitsuba XML scene; part names are the shapes' ids."""
    from mi_pipeline import backend

    mi = backend.mitsuba()
    try:
        # optimize=False: Mitsuba would merge shapes that share a BSDF, losing their ids (the parts).
        mscene = mi.load_file(str(path), optimize=False)
    except Exception as e:
        raise SceneError(f"{path}: cannot load Mitsuba scene: {str(e).splitlines()[0]}") from None
    pieces, uvs = [], []
    taken: set[str] = set()
    # Mitsuba's shape order is not the file's: order by id so that part ids are stable.
    for shape in sorted(mscene.shapes(), key=lambda sh: sh.id()):
        if not shape.is_mesh():
            continue
        params = mi.traverse(shape)
        v = np.asarray(params["vertex_positions"]).reshape(-1, 3)
        f = np.asarray(params["faces"]).reshape(-1, 3).astype(np.int64)
        name = unique_name(shape.id() or "shape", taken)
        n = np.asarray(params["vertex_normals"]).reshape(-1, 3) if shape.has_vertex_normals() else None
        pieces.append((name, category_for(name), v, f, n))
        # Mitsuba's texture coordinates already have v = 0 at the top image row.
        uvs.append(np.asarray(params["vertex_texcoords"]).reshape(-1, 2) if shape.has_vertex_texcoords() else None)
    if not pieces:
        raise SceneError(f"{path}: the Mitsuba scene holds no meshes")
    # A parts.json beside the file (as scenes/ ships) gives the part order and categories.
    table = path.with_name("parts.json")
    if table.is_file():
        try:
            known = {p["name"]: (i, p["category"]) for i, p in enumerate(json.loads(table.read_text())["parts"])}
        except (ValueError, KeyError, TypeError) as e:
            raise SceneError(f"{path.with_name('parts.json')}: malformed parts table: {_reason(e)}") from None
        order = sorted(range(len(pieces)), key=lambda i: known.get(pieces[i][0], (len(known), ""))[0])
        pieces = [(p[0], known.get(p[0], (0, p[1]))[1], *p[2:]) for p in (pieces[i] for i in order)]
        uvs = [uvs[i] for i in order]
    if any(p[4] is None for p in pieces):
        pieces = [(a, b, v, f, None) for a, b, v, f, _ in pieces]
    try:
        return merge_parts(pieces, name=path.stem, uvs=uvs), mitsuba_cameras(mscene)
    except SceneError as e:
        raise SceneError(f"{path}: {e}") from None


def _with_auto_view(scene: Scene, cameras: list[Camera] | None, label: str) -> Scene:
    """Give a loaded scene its first view: the file's first camera when it has cameras (in a closed room the first
    one inside it, :func:`~mi_pipeline.render.freespace.file_first_view`, said in one warning line), else an
    automatic one (inside a room's free space, or framing an object from outside). ``label`` names the file in the line."""
    from mi_pipeline.render import mitsuba_scene
    from mi_pipeline.render.freespace import auto_first_view, file_first_view

    mis = mitsuba_scene.scene(scene)
    if cameras:
        scene.cameras = list(cameras)
        scene.first_view, scene.target, taken = file_first_view(scene, scene.cameras, mis)
        if taken != 0:
            start = f"its camera {taken + 1}, inside" if taken is not None else "an automatic view inside"
            logging.getLogger("mi_pipeline").warning(
                f"{label}: the file's first camera stands outside the closed room, where it sees only the backs "
                f"of its walls: the views start from {start}")
        return scene
    scene.first_view, scene.target, _ = auto_first_view(scene, mis)
    return scene
