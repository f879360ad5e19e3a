"""Five rooms written the way modelling tools export them, for checks outside the procedural generator.

- :func:`write_lounge`: a living room as 3ds Max 2024 writes OBJ: Z up, centimetres, one ``g``
  per object under the tool's default names (Box001, Cylinder001), the meaningful names on
  the materials, relative (negative) indices, ``s`` groups, quads and n-gon caps, per-object
  UVs in [0, 1]².
- :func:`write_cafe`: a cafe as Blender 4's glTF exporter writes a glb: Y up, metres, a node
  tree (an empty turned 90 degrees holding the furniture), one mesh instanced by several
  nodes, meshes with one primitive per material, Blender's default names (Cube.004,
  Material.001), per-face box UVs that overlap, and a camera under an empty rig.
- :func:`write_den`: a study as SketchUp writes OBJ: Z up, **inches** (its header says
  ``# File units = inches``), triangles only, the room's loose geometry in one group with
  one material per face set, components as ``Name#k`` groups, unpainted faces on
  ``FrontColor``, ``vn`` per face and texture coordinates in texture repeats (tiled).
- :func:`write_diner`: a kitchen-diner as Omniverse and Houdini write USD: Z up, centimetres
  (``metersPerUnit`` 0.01), an Xform tree, left-handed meshes beside right-handed ones,
  face-varying ``st`` (every face on the whole unit square), bar stools as a PointInstancer of
  one hidden prototype, and a camera prim; white lacquered cabinets, which the first part metal
  head called metal (model card).
- :func:`write_kids`: a child's bedroom as SketchUp writes COLLADA (its free export): Z up,
  **inches** in the ``<unit>`` element, the room's loose faces in the ``SketchUp`` node, every
  face's outline as ``<lines>`` on ``edge_color000255``, unpainted faces on ``material``,
  components in ``library_nodes`` placed by nodes called ``instance_<k>`` (nested: a chair's
  legs are a component; the second chair a mirrored copy), ids (``ID13``) beside the names,
  and the saved view's camera node.

None of them is drawn by `dataset.rooms`, so no training view ever showed their geometry,
layout or naming. Usage: PYTHONPATH=. .venv/bin/python bench/tool_rooms.py OUT_DIR
"""

from __future__ import annotations

import json
import math
import struct
import sys
from pathlib import Path

import numpy as np


def write_lounge(folder: Path) -> Path:
    """Write ``folder/lounge.obj`` and its ``lounge.mtl``; returns the OBJ's path."""
    lines = ["# 3ds Max Wavefront OBJ Exporter v0.97b - (c)2007 guruware", "mtllib lounge.mtl"]
    materials: list[str] = []

    def obj(name: str, mat: str, verts: list, faces: list[list[int]], uvs: list | None = None) -> None:
        """One object; ``faces`` index its own vertices from 0 and are written as negative indices."""
        lines.append(f"g {name}")
        lines.extend(f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in verts)
        uvs = uvs or [((i % 4) in (1, 2), (i % 4) >= 2) for i in range(len(verts))]
        lines.extend(f"vt {float(u):.4f} {float(v):.4f}" for u, v in uvs)
        lines.extend([f"usemtl {mat}", "s 1"])
        k = len(verts)
        lines.extend("f " + " ".join(f"{i - k}/{i - k}" for i in f) for f in faces)
        if mat not in materials:
            materials.append(mat)

    def box(name: str, mat: str, centre: tuple, size: tuple) -> None:
        (x, y, z), (a, b, h) = centre, (s / 2 for s in size)
        verts = [(x + dx * a, y + dy * b, z + dz * h) for dz in (-1, 1) for dy in (-1, 1) for dx in (-1, 1)]
        # Outward quads in 3ds Max's order: bottom, top, then the sides.
        obj(name, mat, verts, [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [1, 3, 7, 5], [3, 2, 6, 7], [2, 0, 4, 6]])

    def cylinder(name: str, mat: str, centre: tuple, r: float, h: float, n: int = 12) -> None:
        x, y, z = centre
        rings = [(dz, i) for dz in (0, h) for i in range(n)]
        verts = [(x + r * math.cos(2 * math.pi * i / n), y + r * math.sin(2 * math.pi * i / n), z + dz) for dz, i in rings]
        faces = [[i, (i + 1) % n, n + (i + 1) % n, n + i] for i in range(n)]
        faces += [list(range(n))[::-1], list(range(n, 2 * n))]  # n-gon caps
        obj(name, mat, verts, faces, [(i / n, dz / h) for dz, i in rings])

    # A 600 x 450 cm room, 270 cm high: floor and ceiling slabs, four 12-cm walls.
    box("Box001", "Floor_Parquet", (300, 225, -5), (624, 474, 10))
    box("Box002", "Ceiling_Plaster", (300, 225, 275), (624, 474, 10))
    box("Box003", "Wall_Paint", (300, -6, 135), (624, 12, 270))
    box("Box004", "Wall_Paint", (300, 456, 135), (624, 12, 270))
    box("Box005", "Wall_Paint", (-6, 225, 135), (12, 450, 270))
    box("Box006", "Wall_Paint", (606, 225, 135), (12, 450, 270))
    # Sofa (seat, back, arms), a glass coffee table on steel legs, a TV on a sideboard.
    box("Box007", "Sofa_Fabric", (300, 400, 22), (220, 90, 44))
    box("Box008", "Sofa_Fabric", (300, 435, 60), (220, 20, 76))
    box("Box009", "Sofa_Fabric", (195, 400, 32), (12, 90, 64))
    box("Box010", "Sofa_Fabric", (405, 400, 32), (12, 90, 64))
    box("Box011", "Table_Glass", (300, 250, 42), (120, 60, 2))
    for i, (dx, dy) in enumerate([(-55, -25), (55, -25), (-55, 25), (55, 25)]):
        box(f"Box{12 + i:03d}", "Table_Steel", (300 + dx, 250 + dy, 20.5), (4, 4, 41))
    box("Box016", "Sideboard_Oak", (300, 25, 25), (180, 45, 50))
    box("Box017", "TV_Screen", (300, 20, 90), (130, 6, 75))
    # Floor lamp (base, pole, shade), a bookshelf with books, a rug.
    cylinder("Cylinder001", "Lamp_Chrome", (520, 380, 0), 18, 3)
    cylinder("Cylinder002", "Lamp_Chrome", (520, 380, 3), 1.5, 150)
    cylinder("Cylinder003", "Lampshade_Linen", (520, 380, 153), 22, 30)
    box("Box018", "Shelf_Oak", (20, 120, 90), (30, 100, 180))
    box("Box019", "Books", (20, 120, 120), (24, 90, 28))
    box("Plane001", "Rug_Wool", (300, 280, 0.5), (260, 180, 1))

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "lounge.obj"
    path.write_text("\n".join(lines) + "\n")
    # 3ds Max writes the same grey Kd for every material it did not texture.
    (folder / "lounge.mtl").write_text("".join(f"newmtl {m}\nKd 0.588 0.588 0.588\nKa 0 0 0\nKs 0 0 0\nNs 10\nillum 2\n\n"
                                               for m in materials))
    return path


Geometry = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _box(sx: float, sy: float, sz: float, cx: float = 0, cy: float = 0, cz: float = 0) -> Geometry:
    """A box of size (sx, sy, sz) centred at (cx, cy, cz): 24 vertices (4 per face) with normals
    and per-face UVs on the whole [0, 1]², 12 triangles."""
    pos, nrm, uv, tri = [], [], [], []
    for axis in range(3):
        for sign in (-1, 1):
            n = np.zeros(3)
            n[axis] = sign
            u = np.zeros(3)
            u[(axis + 1) % 3] = 1
            v = np.cross(n, u)
            base = len(pos)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                pos.append((n + a * u + b * v) * [sx / 2, sy / 2, sz / 2] + [cx, cy, cz])
                nrm.append(n)
                uv.append(((a + 1) / 2, (b + 1) / 2))
            tri += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return (np.array(pos, np.float32), np.array(nrm, np.float32), np.array(uv, np.float32), np.array(tri, np.uint32))


def _join(*parts: Geometry) -> Geometry:
    """One primitive of several boxes."""
    offsets = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
            np.concatenate([p[2] for p in parts]), np.concatenate([p[3] + np.uint32(o) for p, o in zip(parts, offsets)]))


def _y_turn(deg: float) -> list[float]:
    """Quaternion (x, y, z, w) of a turn about +Y."""
    a = math.radians(deg) / 2
    return [0.0, math.sin(a), 0.0, math.cos(a)]


def write_cafe(folder: Path) -> Path:
    """Write ``folder/cafe.glb``; returns its path."""
    buf = bytearray()
    views: list[dict] = []
    accessors: list[dict] = []

    def accessor(arr: np.ndarray, target: int, kind: str) -> int:
        buf.extend(b"\0" * (-len(buf) % 4))
        views.append({"buffer": 0, "byteOffset": len(buf), "byteLength": arr.nbytes, "target": target})
        buf.extend(arr.tobytes())
        acc = {"bufferView": len(views) - 1, "componentType": 5125 if arr.dtype == np.uint32 else 5126,
               "count": arr.size if kind == "SCALAR" else len(arr), "type": kind}
        if kind == "VEC3":
            acc |= {"min": arr.min(0).tolist(), "max": arr.max(0).tolist()}
        accessors.append(acc)
        return len(accessors) - 1

    materials: list[dict] = []
    meshes: list[dict] = []

    def material(name: str, rgb: list[float], metallic: float, roughness: float) -> int:
        materials.append({"name": name, "pbrMetallicRoughness": {"baseColorFactor": [*rgb, 1.0],
                          "metallicFactor": metallic, "roughnessFactor": roughness}})
        return len(materials) - 1

    def mesh(name: str, prims: list[tuple[Geometry, int]]) -> int:
        meshes.append({"name": name, "primitives": [
            {"attributes": {"POSITION": accessor(p, 34962, "VEC3"), "NORMAL": accessor(n, 34962, "VEC3"),
                            "TEXCOORD_0": accessor(t, 34962, "VEC2")},
             "indices": accessor(f.reshape(-1), 34963, "SCALAR"), "material": mat}
            for (p, n, t, f), mat in prims]})
        return len(meshes) - 1

    w, d, h, t = 7.0, 5.0, 3.0, 0.1
    tiles = material("Tiles_Terracotta", [0.6, 0.3, 0.2], 0, 0.6)
    wall = material("Material.001", [0.9, 0.9, 0.85], 0, 0.9)
    marble = material("Marble", [0.9, 0.9, 0.9], 0, 0.2)
    walnut = material("Wood_Dark", [0.2, 0.1, 0.05], 0, 0.5)
    oak = material("Oak", [0.6, 0.45, 0.3], 0, 0.5)
    steel = material("Metal_Black", [0.05, 0.05, 0.05], 1, 0.4)
    red = material("Material.002", [0.7, 0.1, 0.1], 0, 0.5)
    brass = material("Brass", [0.8, 0.6, 0.3], 1, 0.3)
    slate = material("Chalkboard", [0.05, 0.07, 0.06], 0, 0.9)

    floor = mesh("Plane", [(_box(w, 0.02, d, 0, -0.01, 0), tiles)])
    walls = mesh("Cube", [(_join(_box(w, h, t, 0, h / 2, -d / 2 - t / 2), _box(w, h, t, 0, h / 2, d / 2 + t / 2),
                                 _box(t, h, d, -w / 2 - t / 2, h / 2, 0), _box(t, h, d, w / 2 + t / 2, h / 2, 0),
                                 _box(w, t, d, 0, h + t / 2, 0)), wall)])
    counter = mesh("Counter", [(_box(2.4, 0.05, 0.7, 0, 1.075, 0), marble), (_box(2.3, 1.05, 0.6, 0, 0.525, 0), walnut)])
    legs = _join(*[_box(0.05, 0.72, 0.05, x, 0.36, z) for x in (-0.33, 0.33) for z in (-0.33, 0.33)])
    table = mesh("Table", [(_box(0.8, 0.04, 0.8, 0, 0.74, 0), oak), (legs, steel)])
    chair = mesh("Cube.004", [(_join(_box(0.42, 0.04, 0.42, 0, 0.45, 0), _box(0.42, 0.45, 0.04, 0, 0.68, -0.19),
                                     *[_box(0.04, 0.45, 0.04, x, 0.225, z) for x in (-0.19, 0.19) for z in (-0.19, 0.19)]),
                               red)])
    pendant = mesh("Pendant", [(_join(_box(0.01, 0.8, 0.01, 0, -0.4, 0), _box(0.3, 0.2, 0.3, 0, -0.9, 0)), brass)])
    board = mesh("Plane.001", [(_box(1.6, 1.0, 0.02), slate)])

    nodes: list[dict] = [{"name": "Floor", "mesh": floor}, {"name": "Walls", "mesh": walls},
                         {"name": "Counter", "mesh": counter, "translation": [2.0, 0, -1.9]},
                         {"name": "Chalkboard", "mesh": board, "translation": [2.0, 1.9, -2.48]}]
    furniture = {"name": "Furniture", "rotation": _y_turn(90), "translation": [-1.0, 0, 0.3], "children": []}
    nodes.append(furniture)
    for k, (x, z) in enumerate([(-1.2, -1.4), (-1.2, 1.0), (0.9, -1.4), (0.9, 1.0)]):
        furniture["children"].append(len(nodes))
        nodes.append({"name": f"Table.{k:03d}" if k else "Table", "mesh": table, "translation": [x, 0, z]})
        for j, dz in enumerate((-0.55, 0.55)):
            furniture["children"].append(len(nodes))
            nodes.append({"name": f"Chair.{2 * k + j:03d}", "mesh": chair, "translation": [x, 0, z + dz],
                          "rotation": _y_turn(0 if dz > 0 else 180)})
    for k, x in enumerate((-2.0, 0.0, 2.0)):
        nodes.append({"name": f"Pendant.{k:03d}", "mesh": pendant, "translation": [x, h, 0.3]})
    # An empty rig at eye height turned across the room; its camera looks down its -Z, pitched 8 degrees down.
    rig = {"name": "CameraRig", "translation": [-2.8, 1.6, 2.1], "rotation": _y_turn(-35), "children": [len(nodes) + 1]}
    nodes.append(rig)
    pitch = math.radians(-8) / 2
    nodes.append({"name": "Camera", "camera": 0, "rotation": [math.sin(pitch), 0.0, 0.0, math.cos(pitch)]})
    children = set(furniture["children"]) | set(rig["children"])
    buf.extend(b"\0" * (-len(buf) % 4))
    gltf = {"asset": {"version": "2.0", "generator": "Khronos glTF Blender I/O v4.1.63"}, "scene": 0,
            "scenes": [{"name": "Scene", "nodes": [i for i in range(len(nodes)) if i not in children]}],
            "nodes": nodes, "meshes": meshes, "materials": materials,
            "cameras": [{"name": "Camera", "type": "perspective",
                         "perspective": {"aspectRatio": 1.5, "yfov": 0.75, "znear": 0.1, "zfar": 100}}],
            "accessors": accessors, "bufferViews": views, "buffers": [{"byteLength": len(buf)}]}
    js = json.dumps(gltf, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "cafe.glb"
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, 28 + len(js) + len(buf))
                     + struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(buf), 0x004E4942) + bytes(buf))
    return path


def write_den(folder: Path) -> Path:
    """Write ``folder/den.obj`` and its ``den.mtl``; returns the OBJ's path."""
    lines = ["# Alias OBJ Model File", "# Exported from SketchUp, (c) 2000-2012 Trimble Navigation Limited",
             "# File units = inches", "", "mtllib den.mtl", ""]
    counts = {"v": 0, "vt": 0, "vn": 0}
    materials: list[str] = []

    def group(name: str, faces: list[tuple[str, list[tuple[float, float, float]], tuple[float, float, float]]]) -> None:
        """One group of planar polygons (material, corners, outward normal), fanned into triangles
        as SketchUp writes them; texture coordinates repeat every 48 inches."""
        lines.append(f"g {name}")
        for mat, corners, normal in faces:
            if mat not in materials:
                materials.append(mat)
            axis = int(np.argmax(np.abs(normal)))
            a, b = [k for k in range(3) if k != axis]
            base = counts["v"]
            lines.extend(f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in corners)
            lines.extend(f"vt {c[a] / 48:.6f} {c[b] / 48:.6f}" for c in corners)
            lines.append(f"vn {normal[0]:.6f} {normal[1]:.6f} {normal[2]:.6f}")
            lines.append(f"usemtl {mat}")
            n = counts["vn"] + 1
            for k in range(1, len(corners) - 1):
                lines.append("f " + " ".join(f"{base + i + 1}/{counts['vt'] + i + 1}/{n}" for i in (0, k, k + 1)))
            counts["v"] += len(corners)
            counts["vt"] += len(corners)
            counts["vn"] += 1

    def box_faces(mat: str, lo: tuple, hi: tuple, inward: bool = False) -> list:
        """The six quads of an axis-aligned box, normals outward (or into it, for a room's shell)."""
        out = []
        for axis in range(3):
            for side in (0, 1):
                n = [0.0, 0.0, 0.0]
                n[axis] = (1.0 if side else -1.0) * (-1.0 if inward else 1.0)
                a, b = [k for k in range(3) if k != axis]
                quad = []
                for ua, ub in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    c = [0.0, 0.0, 0.0]
                    c[axis] = (lo, hi)[side][axis]
                    c[a], c[b] = (lo, hi)[ua][a], (lo, hi)[ub][b]
                    quad.append(tuple(c))
                # Counter-clockwise seen from the side the normal points to.
                if np.dot(np.cross(np.subtract(quad[1], quad[0]), np.subtract(quad[2], quad[0])), n) < 0:
                    quad.reverse()
                out.append((mat, quad, tuple(n)))
        return out

    # A 16 x 12 ft study, 8.5 ft high: the shell is loose geometry, floor, walls and ceiling painted apart.
    w, d, h = 192.0, 144.0, 102.0
    shell = box_faces("Wood_Floor_Dark", (0, 0, 0), (w, d, h), inward=True)
    paint = {0: "Color_A06", 1: "Color_A06", 2: "Color_A06", 3: "Color_A06", 4: "Wood_Floor_Dark", 5: "FrontColor"}
    group("Mesh1 Model", [(paint[i], quad, n) for i, (_, quad, n) in enumerate(shell)])
    # Components: a desk, an office chair, a bookcase, an armchair, a floor lamp, a rug.
    group("Desk#1", box_faces("Wood_Cherry_Original", (120, 100, 28), (180, 136, 30))
          + sum((box_faces("Metal_Steel_Textured", (x, y, 0), (x + 2, y + 2, 28)) for x in (122, 176) for y in (102, 132)), []))
    group("Chair#1", box_faces("Leather_Black", (138, 78, 17), (158, 96, 19)) + box_faces("Leather_Black", (138, 76, 19), (158, 78, 40))
          + box_faces("Metal_Aluminum_Anodized", (147, 86, 0), (149, 88, 17)))
    group("Bookcase#1", box_faces("Wood_Cherry_Original", (2, 20, 0), (14, 68, 78))
          + box_faces("Books_Mixed", (3, 22, 40), (13, 66, 50)))
    group("Armchair#1", box_faces("Fabric_Green", (40, 100, 0), (72, 132, 16)) + box_faces("Fabric_Green", (40, 128, 16), (72, 136, 34)))
    group("Lamp#1", box_faces("Metal_Brass", (20, 120, 0), (30, 130, 1)) + box_faces("Metal_Brass", (24, 124, 1), (26, 126, 58))
          + box_faces("Fabric_White", (17, 117, 58), (33, 133, 68)))
    group("Rug#1", box_faces("Carpet_Grey", (50, 30, 0), (130, 90, 0.4)))
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "den.obj"
    path.write_text("\n".join(lines) + "\n")
    (folder / "den.mtl").write_text("".join(f"newmtl {m}\nKa 0.000000 0.000000 0.000000\nKd 0.600000 0.600000 0.600000\n"
                                            f"Ks 0.330000 0.330000 0.330000\n\n" for m in materials))
    return path


def write_diner(folder: Path) -> Path:
    """Write ``folder/diner.usda``; returns its path."""
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "diner.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    # Corner k of a box is (x, y, z) = (lo or hi by bits 0, 1, 2 of k); each quad wound outward, right-handed.
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]

    def box(name: str, lo: tuple, hi: tuple, left: bool = False, st: bool = True) -> None:
        corners = [Gf.Vec3f(*((lo, hi)[k & 1][0], (lo, hi)[k >> 1 & 1][1], (lo, hi)[k >> 2][2])) for k in range(8)]
        mesh = UsdGeom.Mesh.Define(stage, name)
        mesh.CreatePointsAttr(Vt.Vec3fArray(corners))
        mesh.CreateFaceVertexCountsAttr([4] * 6)
        # A left-handed mesh lists its corners the other way round for the same outward faces.
        mesh.CreateFaceVertexIndicesAttr([i for q in quads for i in (q[::-1] if left else q)])
        mesh.CreateOrientationAttr(UsdGeom.Tokens.leftHanded if left else UsdGeom.Tokens.rightHanded)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        if st:
            uv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
            uv.Set(Vt.Vec2fArray([Gf.Vec2f(*c) for _ in quads for c in ((0, 0), (1, 0), (1, 1), (0, 1))]))

    w, d, h = 600.0, 450.0, 270.0
    UsdGeom.Xform.Define(stage, "/World/Architecture")
    box("/World/Architecture/Floor", (0, 0, -10), (w, d, 0))
    box("/World/Architecture/Ceiling", (0, 0, h), (w, d, h + 10), left=True)
    box("/World/Architecture/Wall_North", (0, d, 0), (w, d + 12, h))
    box("/World/Architecture/Wall_South_L", (0, -12, 0), (250, 0, h), left=True)
    box("/World/Architecture/Wall_South_R", (340, -12, 0), (w, 0, h), left=True)
    box("/World/Architecture/Wall_South_Header", (250, -12, 210), (340, 0, h))
    box("/World/Architecture/Wall_West", (-12, 0, 0), (0, d, h))
    box("/World/Architecture/Wall_East", (w, 0, 0), (w + 12, d, h), left=True)
    UsdGeom.Xform.Define(stage, "/World/Kitchen")
    for i in range(5):
        box(f"/World/Kitchen/BaseCabinet_{i:02d}", (20 + 60 * i, d - 62, 0), (78 + 60 * i, d, 86), left=i % 2 == 1)
        box(f"/World/Kitchen/WallCabinet_{i:02d}", (20 + 60 * i, d - 35, 150), (78 + 60 * i, d, 220))
    box("/World/Kitchen/Countertop", (18, d - 64, 86), (320, d, 90))
    box("/World/Kitchen/Fridge", (330, d - 66, 0), (400, d, 200), left=True)
    box("/World/Kitchen/Backsplash", (18, d - 2, 90), (320, d, 150), st=False)
    UsdGeom.Xform.Define(stage, "/World/Dining").AddTranslateOp().Set(Gf.Vec3d(380, 150, 0))
    box("/World/Dining/Table/Top", (-90, -45, 72), (90, 45, 76))
    for k, (x, y) in enumerate(((-85, -40), (80, -40), (-85, 35), (80, 35))):
        box(f"/World/Dining/Table/Leg_{k}", (x, y, 0), (x + 5, y + 5, 72))
    box("/World/Dining/Bench", (-80, 60, 0), (80, 95, 45))
    for k, x in enumerate((-45, 45)):
        box(f"/World/Dining/PendantLamp_{k}/Cord", (x - 0.5, -0.5, 150), (x + 0.5, 0.5, h))
        box(f"/World/Dining/PendantLamp_{k}/Shade", (x - 15, -15, 130), (x + 15, 15, 150), left=True)
    proto = UsdGeom.Xform.Define(stage, "/World/Kitchen/Stools/Prototypes/Stool")
    box("/World/Kitchen/Stools/Prototypes/Stool/Seat", (-18, -18, 62), (18, 18, 66))
    box("/World/Kitchen/Stools/Prototypes/Stool/Post", (-2, -2, 0), (2, 2, 62))
    stools = UsdGeom.PointInstancer.Define(stage, "/World/Kitchen/Stools")
    stools.CreatePrototypesRel().SetTargets([proto.GetPath()])
    stools.CreateProtoIndicesAttr([0, 0, 0])
    stools.CreatePositionsAttr(Vt.Vec3fArray([Gf.Vec3f(80 + 70 * k, d - 110, 0) for k in range(3)]))
    UsdGeom.Imageable(stage.GetPrimAtPath("/World/Kitchen/Stools/Prototypes")).MakeInvisible()
    # A 20 mm lens on a 36 x 24 mm back, 1.6 m up in the south-west corner, looking at the kitchen wall.
    cam = UsdGeom.Camera.Define(stage, "/World/Camera_Main")
    cam.CreateFocalLengthAttr(20.0)
    cam.CreateHorizontalApertureAttr(36.0)
    cam.CreateVerticalApertureAttr(24.0)
    look = Gf.Matrix4d().SetLookAt(Gf.Vec3d(60, 40, 160), Gf.Vec3d(300, d - 40, 90), Gf.Vec3d(0, 0, 1))
    cam.AddTransformOp().Set(look.GetInverse())
    stage.GetRootLayer().Save()
    return path


def write_kids(folder: Path) -> Path:
    """Write ``folder/kids.dae``; returns its path."""
    ids = iter(range(1, 10**6))
    geometries: list[str] = []
    materials: dict[str, str] = {}
    # Boxes as SketchUp's corner bits give them: corner k = (lo or hi by bits 0, 1, 2 of k), quads wound outward.
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]

    def material(name: str) -> str:
        return materials.setdefault(name, f"ID{next(ids)}")

    def geometry(faces: list[tuple[str, list[tuple[float, float, float]]]]) -> tuple[str, list[str]]:
        """A geometry of planar polygons (material, corners), fanned into triangles per material, with their
        outlines as SketchUp's edge lines; returns its id and its materials' symbols."""
        gid, pos, nrm = f"ID{next(ids)}", [], []
        tris: dict[str, list[int]] = {}
        lines: list[int] = []
        for mat, corners in faces:
            base = len(pos)
            c = np.asarray(corners, float)
            n = np.cross(c[1] - c[0], c[2] - c[0])
            pos += corners
            nrm += [tuple(n / np.linalg.norm(n))] * len(corners)
            tris.setdefault(mat, []).extend(i for k in range(1, len(corners) - 1) for i in (base, base + k, base + k + 1))
            lines += [i for k in range(len(corners)) for i in (base + k, base + (k + 1) % len(corners))]
        floats = " ".join(f"{x:g}" for p in pos for x in p)
        normals = " ".join(f"{x:g}" for q in nrm for x in q)
        symbols = [f"Material{k + 2}" for k in range(len(tris))]
        body = "".join(f'<triangles count="{len(t) // 3}" material="{sym}"><input offset="0" semantic="VERTEX" '
                       f'source="#{gid}v" /><p>{" ".join(map(str, t))}</p></triangles>' for sym, t in zip(symbols, tris.values()))
        body += (f'<lines count="{len(lines) // 2}" material="Material1"><input offset="0" semantic="VERTEX" '
                 f'source="#{gid}v" /><p>{" ".join(map(str, lines))}</p></lines>')
        acc = '<param name="X" type="float" /><param name="Y" type="float" /><param name="Z" type="float" />'
        geometries.append(
            f'<geometry id="{gid}"><mesh><source id="{gid}p"><float_array id="{gid}pa" count="{3 * len(pos)}">{floats}'
            f'</float_array><technique_common><accessor count="{len(pos)}" source="#{gid}pa" stride="3">{acc}</accessor>'
            f'</technique_common></source><source id="{gid}n"><float_array id="{gid}na" count="{3 * len(pos)}">{normals}'
            f'</float_array><technique_common><accessor count="{len(pos)}" source="#{gid}na" stride="3">{acc}</accessor>'
            f'</technique_common></source><vertices id="{gid}v"><input semantic="POSITION" source="#{gid}p" />'
            f'<input semantic="NORMAL" source="#{gid}n" /></vertices>{body}</mesh></geometry>')
        return gid, [f'<instance_material symbol="{sym}" target="#{material(m)}" />' for sym, m in zip(symbols, tris)] + \
            [f'<instance_material symbol="Material1" target="#{material("edge_color000255")}" />']

    def instance(faces: list) -> str:
        gid, bound = geometry(faces)
        return f'<instance_geometry url="#{gid}"><bind_material><technique_common>{"".join(bound)}</technique_common></bind_material></instance_geometry>'

    def box(mat: str, lo: tuple, hi: tuple) -> list:
        corners = [((lo, hi)[k & 1][0], (lo, hi)[k >> 1 & 1][1], (lo, hi)[k >> 2][2]) for k in range(8)]
        return [(mat, [corners[i] for i in q]) for q in quads]

    def placed(name: str, definition: str, matrix: np.ndarray) -> str:
        m = " ".join(f"{x:g}" for x in matrix.reshape(-1))
        return f'<node id="ID{next(ids)}" name="{name}"><matrix>{m}</matrix><instance_node url="#{definition}" /></node>'

    def at(x: float, y: float, z: float = 0.0, mirror: bool = False) -> np.ndarray:
        """A component's placement: a translation, after a mirror in x (a flipped component) where asked."""
        m = np.array([[1.0, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]])
        return m @ np.diag([-1.0, 1, 1, 1]) if mirror else m

    # A 14 x 11 ft room, 8 ft high: loose faces painted floor and walls, the ceiling left on the default material.
    w, d, h = 168.0, 132.0, 96.0
    room = [("Wood_Floor_Light", [(0, 0, 0), (0, d, 0), (w, d, 0), (w, 0, 0)]),
            ("material", [(0, 0, h), (w, 0, h), (w, d, h), (0, d, h)])]
    for a, b in (((0, 0), (w, 0)), ((w, 0), (w, d)), ((w, d), (0, d)), ((0, d), (0, 0))):
        room.append(("Color_C14", [(a[0], a[1], 0), (b[0], b[1], 0), (b[0], b[1], h), (a[0], a[1], h)]))
    # Components (library_nodes), each instance a node "instance_<k>" as SketchUp names them; the chair's legs are a
    # component of their own inside it, and the second chair is a mirrored copy.
    defs, k = [], iter(range(100))
    leg = f"ID{next(ids)}"
    defs.append(f'<node id="{leg}" name="Chair_Leg">{instance(box("Metal_Aluminum_Anodized", (0, 0, 0), (1.2, 1.2, 17)))}</node>')
    chair = f"ID{next(ids)}"
    legs = "".join(placed(f"instance_{next(k)}", leg, at(x, y)) for x in (0, 15) for y in (0, 15))
    defs.append(f'<node id="{chair}" name="Chair">{instance(box("Plastic_Red", (0, 0, 17), (16, 16, 18.5)) + box("Plastic_Red", (0, 14.5, 18.5), (16, 16, 32)))}'
                f'{legs}</node>')
    bed = f"ID{next(ids)}"
    bed_faces = (box("Wood_Pine", (0, 0, 0), (42, 80, 12)) + box("Fabric_Blue", (1, 1, 12), (41, 79, 20))
                 + box("Wood_Pine", (0, 76, 0), (42, 80, 36)))
    defs.append(f'<node id="{bed}" name="Bed">{instance(bed_faces)}</node>')
    desk = f"ID{next(ids)}"
    desk_faces = box("Wood_Cherry", (0, 0, 28), (48, 24, 29.5)) + sum(
        (box("Metal_Steel_Brushed", (x, y, 0), (x + 1.5, y + 1.5, 28)) for x in (1, 45.5) for y in (1, 21.5)), [])
    defs.append(f'<node id="{desk}" name="Desk">{instance(desk_faces)}</node>')
    shelf = f"ID{next(ids)}"
    shelf_faces = box("Color_M07", (0, 0, 0), (30, 12, 60)) + box("Books_Mixed", (1, 1, 30), (29, 11, 40))
    defs.append(f'<node id="{shelf}" name="Bookshelf">{instance(shelf_faces)}</node>')
    lamp = f"ID{next(ids)}"
    lamp_faces = (box("Metal_Chrome", (0, 0, 0), (8, 8, 1)) + box("Metal_Chrome", (3.5, 3.5, 1), (4.5, 4.5, 16))
                  + box("Fabric_White", (0, 0, 16), (8, 8, 22)))
    defs.append(f'<node id="{lamp}" name="Desk_Lamp">{instance(lamp_faces)}</node>')
    scene = (instance(room) + placed(f"instance_{next(k)}", bed, at(4, 48))
             + placed(f"instance_{next(k)}", desk, at(110, 106)) + placed(f"instance_{next(k)}", lamp, at(150, 120, 29.5))
             + placed(f"instance_{next(k)}", chair, at(118, 84)) + placed(f"instance_{next(k)}", chair, at(160, 40, mirror=True))
             + placed(f"instance_{next(k)}", shelf, at(130, 0))
             + instance(box("Carpet_Pink", (60, 30, 0), (110, 80, 0.5))))
    # SketchUp's saved view: a camera 5 ft up in the room's corner (its matrix in inches, the camera looking down its -Z).
    eye, target = np.array([150.0, 10.0, 60.0]), np.array([40.0, 90.0, 30.0])
    f = (target - eye) / np.linalg.norm(target - eye)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    cam = np.eye(4)
    cam[:3, 0], cam[:3, 1], cam[:3, 2], cam[:3, 3] = r, np.cross(r, f), -f, eye
    cam_m = " ".join(f"{x:g}" for x in cam.reshape(-1))
    scene += f'<node name="skp_camera_Last_Saved_SketchUp_View"><matrix>{cam_m}</matrix><instance_camera url="#ID0" /></node>'
    colour = {name: f"{0.3 + 0.5 * ((i * 37) % 10) / 10:g} {0.4 + 0.4 * ((i * 53) % 10) / 10:g} 0.5 1"
              for i, name in enumerate(materials)}
    effects = "".join(f'<effect id="{mid}e"><profile_COMMON><technique sid="COMMON"><lambert><diffuse><color>{colour[name]}'
                      f"</color></diffuse></lambert></technique></profile_COMMON></effect>" for name, mid in materials.items())
    mats = "".join(f'<material id="{mid}" name="{name}"><instance_effect url="#{mid}e" /></material>'
                   for name, mid in materials.items())
    text = ('<?xml version="1.0" encoding="UTF-8" standalone="no" ?>\n'
            '<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">'
            '<asset><contributor><authoring_tool>SketchUp 17.2.2555</authoring_tool></contributor>'
            '<unit meter="0.0254" name="inch" /><up_axis>Z_UP</up_axis></asset>'
            '<library_cameras><camera id="ID0" name="skp_camera_Last_Saved_SketchUp_View"><optics><technique_common>'
            '<perspective><yfov>35</yfov><aspect_ratio>0</aspect_ratio><znear>1</znear><zfar>1000</zfar></perspective>'
            '</technique_common></optics></camera></library_cameras>'
            f'<library_visual_scenes><visual_scene id="IDscene"><node name="SketchUp">{scene}</node></visual_scene>'
            f'</library_visual_scenes><library_nodes>{"".join(defs)}</library_nodes>'
            f'<library_geometries>{"".join(geometries)}</library_geometries>'
            f'<library_materials>{mats}</library_materials><library_effects>{effects}</library_effects>'
            '<scene><instance_visual_scene url="#IDscene" /></scene></COLLADA>\n')
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "kids.dae"
    path.write_text(text)
    return path


WRITERS = {"lounge": write_lounge, "cafe": write_cafe, "den": write_den, "diner": write_diner, "kids": write_kids}

if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__.strip().splitlines()[-1].strip())
    for write in WRITERS.values():
        print(write(Path(sys.argv[1])))
