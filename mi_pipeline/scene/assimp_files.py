"""Read Autodesk FBX (3ds Max, Maya, Blender, Revit, Unity and Unreal exports) and COLLADA (SketchUp's
free export, older Blender, Cinema 4D) files with Assimp (``assimp-py``).

Every node's meshes are placed by the node's world transform (its ancestors' transforms
composed, the pivot helpers Assimp inserts included); Assimp splits an object's mesh per
material, so each piece is one part, named by :func:`~mi_pipeline.scene.mesh.part_label` from
the node (in its hierarchy, :func:`~mi_pipeline.scene.mesh.object_in_context`) and its
material. Faces are triangulated; a mirroring transform (negative scale, common in FBX and in
SketchUp's flipped components) turns their winding back; the first UV set is kept. Assimp
applies a COLLADA file's ``<unit>`` and ``<up_axis>``; its Python binding exposes neither an
FBX file's unit and up-axis settings nor any file's cameras, so
:func:`~mi_pipeline.scene.loaders.load` guesses an FBX's units and axes as for an OBJ without a
units line.

A COLLADA file (``.dae``, or zipped as ``.zae`` or SketchUp's ``.kmz``) is read through a copy
(:func:`collada_surfaces`) that drops its edge lines
(SketchUp writes every face's outline as ``<lines>``, which the binding cannot return) and gives
each node its name as id (Assimp names nodes by id: SketchUp's ``ID13`` is the ``Bed`` its
user sees).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from mi_pipeline.optional import require
from mi_pipeline.scene.mesh import (Scene, SceneError, category_for, merge_parts, object_in_context, part_label,
                                    to_world, unique_name)

FBX_SUFFIXES = (".fbx",)
COLLADA_SUFFIXES = (".dae", ".zae", ".kmz")
ASSIMP_SUFFIXES = FBX_SUFFIXES + COLLADA_SUFFIXES
_COLLADA_NS = "http://www.collada.org/2005/11/COLLADASchema"
# Where a zipped COLLADA names its model: a .zae's manifest, a .kmz's KML link.
_ARCHIVE_INDEX = {"manifest.xml": rb"<dae_root>\s*(?:\./)?([^<]+?)\s*</dae_root>",
                  "doc.kml": rb"<href>\s*([^<]+?\.dae)\s*</href>"}
# Nodes Assimp adds for FBX pivots and pre-rotations ("Box001_$AssimpFbx$_PreRotation"), and its root.
_HELPER = "$AssimpFbx$"
_ROOTS = ("RootNode", "")


def _meshes_by_node(root: Any) -> list[tuple[str, list[str], np.ndarray, list[int]]]:
    """(node name, ancestors' names nearest first, (4, 4) column-vector node-to-world matrix, mesh indices) of
    every node holding meshes; Assimp's helper nodes and root are left out of the names."""
    out = []
    stack = [(root, [], np.eye(4))]
    while stack:
        node, names, parent = stack.pop()
        # Assimp's matrices are row-major with the translation in the last column: they act on column vectors.
        world = parent @ np.asarray(node.transformation, np.float64).reshape(4, 4)
        if node.mesh_indices:
            out.append((node.name, names, world, list(node.mesh_indices)))
        named = names if _HELPER in node.name or node.name in _ROOTS else [node.name, *names]
        stack += [(child, named, world) for child in reversed(node.children)]
    return out


def _triangles(mesh: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
    """(V, 3) vertices, (T, 3) triangles and (V, 2) uv (v down, None without UVs) of an Assimp mesh, or
    None when it holds lines or points (Assimp sorts each mesh to one primitive type)."""
    v = np.asarray(mesh.vertices, np.float64).reshape(-1, 3)
    idx = np.asarray(mesh.indices, np.int64)
    if mesh.num_faces == 0 or len(idx) != 3 * mesh.num_faces or len(v) == 0:
        return None
    faces = idx.reshape(-1, 3)
    if faces.min() < 0 or faces.max() >= len(v):
        raise ValueError(f"mesh {mesh.name!r}: face indices past its {len(v)} vertices")
    uv = None
    if mesh.texcoords and mesh.num_uv_components and mesh.num_uv_components[0] >= 2:
        st = np.asarray(mesh.texcoords[0], np.float64).reshape(len(v), -1)
        # FBX's v runs up from the image's bottom row; the project's v = 0 is the top row.
        uv = np.column_stack([st[:, 0], 1.0 - st[:, 1]])
    return v, faces, uv


def collada_surfaces(path: Path, folder: Path) -> Path:
    """A copy of COLLADA file ``path`` in ``folder`` without line primitives and with each named node's
    name as its id (unique, the references to it rewritten); the module docstring says why."""
    import xml.etree.ElementTree as ET

    ET.register_namespace("", _COLLADA_NS)
    try:
        tree = ET.ElementTree(ET.fromstring(collada_document(path)))
    except ET.ParseError as e:
        raise SceneError(f"{path}: cannot read {path.suffix} file: {e}") from None
    ns = "{" + _COLLADA_NS + "}"
    for mesh in tree.getroot().iter(ns + "mesh"):
        for el in [el for el in mesh if el.tag in (ns + "lines", ns + "linestrips")]:
            mesh.remove(el)
    renamed: dict[str, str] = {}
    taken: set[str] = set()
    nodes = list(tree.getroot().iter(ns + "node"))
    named = {id(n) for n in nodes if n.get("name")}
    taken.update(el.get("id") for el in tree.getroot().iter() if el.get("id") and id(el) not in named)
    for node in nodes:
        if node.get("name"):
            new = unique_name(node.get("name"), taken)
            if node.get("id"):
                renamed[node.get("id")] = new
            node.set("id", new)
    for el in tree.getroot().iter(ns + "instance_node"):
        url = el.get("url", "")
        if url.startswith("#") and url[1:] in renamed:
            el.set("url", "#" + renamed[url[1:]])
    out = folder / (path.stem + ".dae")
    tree.write(out, xml_declaration=True, encoding="utf-8")
    return out


def collada_document(path: Path) -> bytes:
    """The COLLADA XML of a .dae file, or of the .dae a .zae (its ``manifest.xml`` names it) or a .kmz
    (SketchUp's and 3D Warehouse's Google Earth export: its ``doc.kml`` links it) holds."""
    import zipfile

    if path.suffix.lower() == ".dae":
        return path.read_bytes()
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            daes = [n for n in names if n.lower().endswith(".dae")]
            for listing, pattern in _ARCHIVE_INDEX.items():
                linked = re.search(pattern, z.read(listing), re.IGNORECASE) if listing in names else None
                model = linked.group(1).decode("utf-8") if linked else None
                if model in names:
                    return z.read(model)
            if len(daes) != 1:
                raise SceneError(f"{path}: the archive holds {len(daes)} .dae files and no manifest naming one")
            return z.read(daes[0])
    except (zipfile.BadZipFile, KeyError) as e:
        raise SceneError(f"{path}: cannot read {path.suffix} file: {e}") from None


def load_assimp(path: Path) -> Scene:
    """The scene of an FBX or COLLADA file, FBX in its own frame and units, COLLADA in Y up and metres
    (see the module docstring for what is read)."""
    import tempfile

    assimp = require("assimp_py", "fbx", f"reading {path.suffix} files")
    flags = assimp.Process_Triangulate | assimp.Process_SortByPType | assimp.Process_JoinIdenticalVertices
    try:
        with tempfile.TemporaryDirectory() as tmp:
            source = collada_surfaces(path, Path(tmp)) if path.suffix.lower() in COLLADA_SUFFIXES else path
            loaded = assimp.import_file(str(source), flags)
    except (RuntimeError, ValueError) as e:
        lines = str(e).strip().splitlines() or [""]
        # Assimp's message repeats the path: "Assimp error loading '<path>': <reason>".
        reason = re.sub(r"^Assimp error loading '.*?':\s*", "", lines[-1]) or "Assimp could not read it"
        raise SceneError(f"{path}: cannot read {path.suffix} file: {reason}") from None
    materials = [m.get("NAME") for m in loaded.materials]
    nodes = _meshes_by_node(loaded.root_node)
    pieces, uvs = [], []
    taken: set[str] = set()
    try:
        for name, ancestors, world, indices in nodes:
            for k in indices:
                mesh = loaded.meshes[k]
                tri = _triangles(mesh)
                if tri is None:
                    continue
                local, faces, uv = tri
                v, faces, _ = to_world(local, faces, world)
                material = materials[mesh.material_index] if 0 <= mesh.material_index < len(materials) else None
                obj = object_in_context(name or mesh.name, ancestors)
                label = unique_name(part_label(obj, material, len(nodes) == 1 and len(indices) == 1), taken)
                pieces.append((label, category_for(label), v, faces, None))
                uvs.append(uv)
    except (ValueError, IndexError) as e:
        raise SceneError(f"{path}: malformed mesh data: {e}") from None
    if not pieces:
        raise SceneError(f"{path}: the file holds no mesh with faces")
    try:
        return merge_parts(pieces, name=path.stem, uvs=uvs)
    except SceneError as e:
        raise SceneError(f"{path}: {e}") from None
