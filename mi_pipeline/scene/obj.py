"""A Wavefront OBJ reader that keeps the file's structure: objects, groups, materials, UVs.

trimesh merges an OBJ's ``o`` objects and ``g`` groups into one mesh; this reader gives
every face the part its ``o`` / ``g`` / ``usemtl`` statements put it in (where an object and a
group differ, as Rhino writes each object inside its layer's group, the finer of the two is the
part). Polygons are fanned into triangles; a vertex is split where faces give it different
texture coordinates or normals.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mi_pipeline.scene.mesh import object_in_context, part_label


@dataclass
class ObjMesh:
    """The triangles of an OBJ file.

    Attributes:
        vertices: (V, 3) float64 positions in the file's units.
        faces: (F, 3) int64 vertex indices, in the file's winding.
        uv: (V, 2) float64 texture coordinates in the OBJ convention (v = 0 at the image
            bottom), or None when some face has none.
        normals: (V, 3) float64 unit vertex normals (``vn``), or None when some face has none.
        face_label: (F,) int64 index into ``labels``.
        labels: part names: the object / group name (:func:`_object_names`), or the material where one
            object holds several.
        unit: the unit a comment states (SketchUp writes ``# File units = inches``), one of
            :data:`UNIT_METRES`' names, else None.
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    normals: np.ndarray | None
    face_label: np.ndarray
    labels: list[str]
    unit: str | None = None


# Metres per unit of the names a "# File units = ..." comment uses.
UNIT_METRES = {"inches": 0.0254, "feet": 0.3048, "yards": 0.9144, "millimeters": 0.001, "millimetres": 0.001,
               "centimeters": 0.01, "centimetres": 0.01, "meters": 1.0, "metres": 1.0}
_UNIT_LINE = re.compile(r"#\s*file units\s*=\s*(\w+)", re.IGNORECASE)


def _index(token: str, count: int) -> int:
    """A 0-based index from an OBJ 1-based (or negative, relative) index."""
    i = int(token)
    return i - 1 if i > 0 else count + i


def read_obj(path: str | Path) -> ObjMesh:
    """Parse ``path``; raises ValueError with one line naming the bad line."""
    data = Path(path).read_bytes()
    # UTF-16 files (with a byte-order mark) exist in the wild.
    text = data.decode("utf-16") if data[:2] in (b"\xff\xfe", b"\xfe\xff") else data.decode("utf-8", "replace")
    pos: list[list[float]] = []
    tex: list[list[float]] = []
    nrm: list[list[float]] = []
    corners: list[tuple[int, int, int]] = []
    keys: list[tuple[str, str, str]] = []
    obj, group, material = "", "", ""
    unit = None
    lines = text.replace("\\\r\n", " ").replace("\\\n", " ").splitlines()
    for no, line in enumerate(lines, start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            if stated := _UNIT_LINE.match(line.strip()):
                named = stated.group(1).lower()
                unit = named if named in UNIT_METRES else unit
            continue
        tag = parts[0]
        try:
            if tag == "v":
                pos.append([float(x) for x in parts[1:4]])
                if len(pos[-1]) != 3:
                    raise ValueError("a vertex needs three coordinates")
            elif tag == "vt":
                tex.append([float(x) for x in (parts[1:3] + ["0"])[:2]])
            elif tag == "vn":
                nrm.append([float(x) for x in parts[1:4]])
            elif tag == "o":
                obj = " ".join(parts[1:]) or obj
            elif tag == "g":
                group = " ".join(parts[1:]) or group
            elif tag == "usemtl":
                material = " ".join(parts[1:])
            elif tag == "f":
                refs = [p.split("/") for p in parts[1:]]
                if len(refs) < 3:
                    raise ValueError("a face needs three vertices")
                poly = [(_index(r[0], len(pos)), _index(r[1], len(tex)) if len(r) > 1 and r[1] else -1,
                         _index(r[2], len(nrm)) if len(r) > 2 and r[2] else -1) for r in refs]
                for k in range(1, len(poly) - 1):
                    corners += [poly[0], poly[k], poly[k + 1]]
                    keys.append((obj, group, material))
        except ValueError as e:
            raise ValueError(f"line {no} ({tag}): {e}") from None
    if not corners:
        return ObjMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), None, None, np.zeros(0, np.int64), [], unit)
    c = np.asarray(corners, np.int64)
    if c[:, 0].min() < 0 or c[:, 0].max() >= len(pos) or c[:, 1].max() >= len(tex) or c[:, 2].max() >= len(nrm):
        raise ValueError("a face refers to a vertex, texture coordinate or normal that does not exist")
    has_uv, has_n = bool(c[:, 1].min() >= 0), bool(c[:, 2].min() >= 0)
    # One output vertex per distinct (position, texture coordinate, normal) triple.
    keep = [0] + ([1] if has_uv else []) + ([2] if has_n else [])
    triples, inverse = np.unique(c[:, keep], axis=0, return_inverse=True)
    vertices = np.asarray(pos, np.float64)[triples[:, 0]]
    uv = np.asarray(tex, np.float64)[triples[:, keep.index(1)]] if has_uv else None
    normals = None
    if has_n:
        n = np.asarray(nrm, np.float64)[triples[:, keep.index(2)]]
        length = np.linalg.norm(n, axis=1, keepdims=True)
        normals = None if np.any(length < 1e-12) else n / length
    return ObjMesh(vertices, inverse.reshape(-1, 3), uv, normals, *_labels(keys), unit)


def _object_names(pairs: list[tuple[str, str]]) -> dict[tuple[str, str], str]:
    """A name per distinct (``o`` object, ``g`` group) pair of a file. Most files write one of the two, or
    both alike; where they differ, the finer of the two (more of them to one of the other: Rhino's objects
    within a layer's group, a legacy exporter's groups within an object) is named in the context of the
    coarser (:func:`~mi_pipeline.scene.mesh.object_in_context`: ``Walls/object_3`` gives ``Walls_object_3``,
    a wall; ``Desk/Desk leg 1`` stays ``Desk leg 1``)."""
    objects_per_group = len(pairs) / len({g for _, g in pairs})
    groups_per_object = len(pairs) / len({o for o, _ in pairs})

    def name(o: str, g: str) -> str:
        if not o or not g or o == g:
            return o or g
        return object_in_context(o, [g]) if objects_per_group >= groups_per_object else object_in_context(g, [o])

    return {p: name(*p) for p in pairs}


def _labels(keys: list[tuple[str, str, str]]) -> tuple[np.ndarray, list[str]]:
    """Per-face part index and names from (object, group, material) per face, by :func:`_object_names`
    and :func:`part_label`; keys that the rule would give one name (an object's two default materials)
    keep both words."""
    distinct = list(dict.fromkeys(keys))
    objects = _object_names(list(dict.fromkeys((o, g) for o, g, _ in distinct)))
    uniq = list(dict.fromkeys((objects[o, g], m) for o, g, m in distinct))
    only = len({g for g, _ in uniq}) == 1
    names = [part_label(g, m, only) for g, m in uniq]
    shared = {n for n in names if names.count(n) > 1}
    names = [(f"{g}_{m}" if g else m) if n in shared and m else n for n, (g, m) in zip(names, uniq)]
    labels = list(dict.fromkeys(names))
    index = {n: i for i, n in enumerate(labels)}
    named = {k: index[n] for k, n in zip(uniq, names)}
    # One lookup per face, by its (object, group, material) key.
    part = {(o, g, m): named[objects[o, g], m] for o, g, m in distinct}
    return np.asarray([part[k] for k in keys], np.int64), labels
