"""The scene data model: one triangle mesh with named parts and one UV atlas."""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, field, replace

import numpy as np

from mi_pipeline.camera import Camera
from mi_pipeline.materials.vocab import COMPONENT_NOUNS, PART_NOUNS, part_nouns


class SceneError(ValueError):
    """A scene cannot be loaded or is malformed; the message is one line for the user."""


@dataclass
class Scene:
    """A triangle mesh with parts, in world space (Y up, meters).

    Attributes:
        vertices: (V, 3) float32 positions, meters.
        faces: (F, 3) int32 vertex indices, counter-clockwise seen from the front.
        face_part: (F,) int32 index into ``part_names`` for each face.
        part_names: unique part names; part id in G-buffers is index + 1 (0 = no surface).
        part_categories: one of :data:`~mi_pipeline.materials.vocab.PART_CATEGORIES` per part.
        normals: (V, 3) float32 unit shading normals, or None (flat shading).
        uv: (V, 2) float32 atlas coordinates in [0, 1] (v = 0 is the top image row), or None;
            before unwrapping, a loaded file's own texture coordinates (see scene.unwrap).
        first_view: the scene's default first camera, or None.
        target: (3,) point the first view looks at, or None.
        name: the scene's name.
        cameras: the cameras stored in the scene file (glTF camera nodes, Mitsuba sensors), in file order.
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_part: np.ndarray
    part_names: list[str]
    part_categories: list[str]
    normals: np.ndarray | None = None
    uv: np.ndarray | None = None
    first_view: Camera | None = None
    target: np.ndarray | None = None
    name: str = "scene"
    lights: list[dict] = field(default_factory=list)
    cameras: list[Camera] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float32)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int32)
        self.face_part = np.ascontiguousarray(self.face_part, dtype=np.int32)
        if self.normals is not None:
            self.normals = np.ascontiguousarray(self.normals, dtype=np.float32)
        if self.uv is not None:
            self.uv = np.ascontiguousarray(self.uv, dtype=np.float32)
        self.validate()

    def validate(self) -> None:
        """Raise SceneError when the arrays are inconsistent or not finite."""
        v, f = self.vertices, self.faces
        if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
            raise SceneError("scene has no vertices")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
            raise SceneError("scene has no triangles")
        if not np.all(np.isfinite(v)):
            raise SceneError(f"scene has {int((~np.isfinite(v)).any(axis=1).sum())} vertices with NaN or infinite coordinates")
        if f.min() < 0 or f.max() >= len(v):
            raise SceneError("scene faces index vertices that do not exist")
        if self.face_part.shape != (len(f),):
            raise SceneError("scene face_part must have one entry per face")
        if len(self.part_names) != len(self.part_categories) or len(set(self.part_names)) != len(self.part_names):
            raise SceneError("scene part names must be unique, one category each")
        if self.face_part.min() < 0 or self.face_part.max() >= len(self.part_names):
            raise SceneError("scene face_part indexes parts that do not exist")
        if not np.any(self.face_areas() > 0):
            raise SceneError("all triangles of the scene are degenerate (zero area)")
        for arr, what, k in ((self.normals, "normals", 3), (self.uv, "uv", 2)):
            if arr is not None and (arr.shape != (len(v), k) or not np.all(np.isfinite(arr))):
                raise SceneError(f"scene {what} must be finite and per vertex")

    @property
    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        """(min (3,), max (3,)) of the vertices."""
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def geometry_hash(self) -> str:
        """Hash of positions, faces and part assignment (what the UV atlas depends on)."""
        h = hashlib.sha256()
        for a in (self.vertices, self.faces, self.face_part):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()[:20]

    def face_normals(self) -> np.ndarray:
        """(F, 3) unit geometric normals (zero for degenerate faces)."""
        tri = self.vertices[self.faces]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return np.where(length > 0, n / np.maximum(length, 1e-30), 0.0).astype(np.float32)

    def face_areas(self) -> np.ndarray:
        """(F,) triangle areas in square meters."""
        tri = self.vertices[self.faces].astype(np.float64)
        return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)

    def with_uv(self, vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray, vmap: np.ndarray) -> "Scene":
        """A copy re-indexed by an unwrap: new vertex i copies old vertex ``vmap[i]``."""
        normals = self.normals[vmap] if self.normals is not None else None
        return replace(self, vertices=vertices, faces=faces, uv=uv, normals=normals)

    def parts_table(self) -> dict:
        """The parts.json document: id -> name and category (id 0 is background)."""
        return {
            "parts": [
                {"id": i + 1, "name": n, "category": c}
                for i, (n, c) in enumerate(zip(self.part_names, self.part_categories))
            ]
        }


def merge_parts(parts: list[tuple[str, str, np.ndarray, np.ndarray, np.ndarray | None]], name: str = "scene",
                uvs: list[np.ndarray | None] | None = None) -> Scene:
    """Concatenate (part_name, category, vertices, faces, normals) pieces into a Scene.

    Pieces that share a part name are merged into one part. ``uvs``: per piece (V_i, 2)
    texture coordinates (v = 0 at the top image row) or None; the scene keeps them only
    when every piece has them.
    """
    names: list[str] = []
    cats: list[str] = []
    verts, faces, fparts, norms = [], [], [], []
    offset = 0
    have_normals = all(p[4] is not None for p in parts)
    for pname, cat, v, f, n in parts:
        if pname not in names:
            names.append(pname)
            cats.append(cat)
        verts.append(np.asarray(v, np.float32))
        faces.append(np.asarray(f, np.int64) + offset)
        fparts.append(np.full(len(f), names.index(pname), np.int32))
        if have_normals:
            norms.append(np.asarray(n, np.float32))
        offset += len(v)
    have_uv = uvs is not None and all(t is not None for t in uvs)
    return Scene(
        vertices=np.concatenate(verts),
        faces=np.concatenate(faces).astype(np.int32),
        face_part=np.concatenate(fparts),
        part_names=names,
        part_categories=cats,
        normals=np.concatenate(norms) if have_normals else None,
        uv=np.concatenate(uvs) if have_uv else None,
        name=name,
    )


# Material names a modelling tool gives by itself ("Material.001", "lambert1", 3ds Max's "wire_028089177",
# SketchUp's "FrontColor").
_TOOL_MATERIAL = re.compile(
    r"(default|defaultmaterial|material|mat|none|lambert|phong|blinn|standard|standardsurface|"
    r"initialshadinggroup|principledbsdf|wire|frontcolor|backcolor|omnipbr|omnisurface|aistandardsurface|"
    r"usdpreviewsurface)[\W_]*\d*", re.IGNORECASE)


def object_in_context(name: str, ancestors: list[str]) -> str:
    """An object's name in the hierarchy holding it (``ancestors``, nearest first): prefixed by the nearest
    ancestor's that names a kind of part when its own names none (``Chair/Seat`` and ``Chair/Leg_0`` give
    ``Chair_Seat`` and ``Chair_Leg_0``, a chair's parts), or by the nearest naming a whole thing when its
    own names a piece of one (:data:`~mi_pipeline.materials.vocab.COMPONENT_NOUNS`: ``PendantLamp/Shade``
    gives ``PendantLamp_Shade``, a lamp); other names stand (``Sofa0`` under ``Sofa_grp``)."""
    nouns = part_nouns(name)
    if nouns and nouns[-1] not in COMPONENT_NOUNS:
        return name

    def fits(ancestor: str) -> bool:
        heads = part_nouns(ancestor)
        return bool(heads) and (not nouns or heads[-1] not in COMPONENT_NOUNS)

    holder = next((a for a in ancestors if fits(a)), None)
    return name if holder is None else f"{holder}_{name}"


def to_world(vertices: np.ndarray, faces: np.ndarray, matrix: np.ndarray, normals: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A file node's geometry placed in the world by its (4, 4) column-vector ``matrix``: (V, 3) vertices,
    (T, 3) faces wound the other way round where the matrix mirrors (a negative determinant: the rule of
    glTF, FBX and USD), and (V, 3) normals through its inverse transpose, back to unit length (None stays None)."""
    linear = np.asarray(matrix, np.float64)[:3, :3]
    faces = np.asarray(faces, np.int64)
    with np.errstate(all="ignore"):
        v = np.asarray(vertices, np.float64) @ linear.T + np.asarray(matrix, np.float64)[:3, 3]
        if normals is not None:
            # The inverse transpose keeps a scaled node's normals perpendicular to its faces.
            normals = np.asarray(normals, np.float64) @ np.linalg.pinv(linear)
            normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    return v, faces[:, ::-1] if np.linalg.det(linear) < 0 else faces, normals


def own_vertices(faces: np.ndarray, *per_vertex: np.ndarray | None) -> tuple:
    """A piece of a mesh with only the vertices its (T, 3) ``faces`` use: the faces re-indexed, then each
    (V, ...) per-vertex array (positions, normals, uvs; None stays None) cut to those vertices."""
    used, local = np.unique(faces, return_inverse=True)
    return (local.reshape(-1, 3), *(None if a is None else a[used] for a in per_vertex))


def unique_name(name: str, taken: set[str]) -> str:
    """``name`` with characters other than letters, digits, "-", "_" and "." replaced, numbered past those ``taken``
    (and added to them)."""
    base = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name).strip("_") or "part"
    out, k = base, 1
    while out in taken:
        k += 1
        out = f"{base}_{k}"
    taken.add(out)
    return out


def part_label(obj: str, material: str | None, only_object: bool = False) -> str:
    """A part's name from its file object (OBJ group, glTF node) and material, the same rule for
    every format: "<object>_<material>", so a material's name can say what the part is or is made
    of ("Box001" with "Floor_Parquet", "Table" with "Steel"); the object alone when the material is
    missing, the object's own name or a tool default ("Material.001"); the material alone when the
    file has only one object, whose name then tells nothing apart."""
    if not material or material == obj or _TOOL_MATERIAL.fullmatch(material):
        return obj or material or "mesh"
    return material if only_object or not obj else f"{obj}_{material}"


def category_for(name: str) -> str:
    """Guess a part category from a part/object/material name (used by file loaders).

    Whole words count, not substrings (a "Laptop" has no tap, a "FloorLamp" is no floor), and
    the last word that names a category wins, as the head of an English compound does: a
    "FloorLamp" is a lamp (object), a "Room_floor" a floor, a "Door_Handle" a handle. A door
    of an appliance or a piece of furniture is that thing's ("oven_door", "Cabinet_Door").
    """
    words = part_nouns(name)
    if len(words) > 1 and words[-1] == "door" and PART_NOUNS[words[-2]] in ("appliance", "furniture"):
        return PART_NOUNS[words[-2]]
    return PART_NOUNS[words[-1]] if words else "object"
