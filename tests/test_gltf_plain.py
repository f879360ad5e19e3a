"""glTF files as compressing exporters write them (Draco, quantized, GPU-instanced) load as their plain twins."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest

from mi_pipeline.scene import primitives as P
from mi_pipeline.scene.gltf_plain import accessor, dequantize
from mi_pipeline.scene.loaders import load
from mi_pipeline.scene.mesh import SceneError

ROOM = ((0.0, 1.35, 0.0), (5.0, 2.7, 4.0))
TABLE = ((1.0, 0.4, 0.5), (1.0, 0.8, 0.7))
STOOL = ((0.0, 0.3, 0.0), (0.4, 0.6, 0.2))


class Doc:
    """A glTF document being written the way an exporter writes one: arrays appended to one buffer."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.doc: dict = {"asset": {"version": "2.0"}, "accessors": [], "bufferViews": [], "meshes": [], "nodes": [],
                          "materials": []}

    def view(self, data: bytes) -> int:
        self.blob.extend(b"\0" * (-len(self.blob) % 4))
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)})
        self.blob.extend(data)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, a: np.ndarray, kind: str, component: int, normalized: bool = False) -> int:
        acc = {"bufferView": self.view(np.ascontiguousarray(a).tobytes()), "componentType": component,
               "count": len(a), "type": kind}
        if normalized:
            acc["normalized"] = True
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def node(self, name: str, mesh: int | None = None, **fields) -> int:
        self.doc["nodes"].append({"name": name, **({} if mesh is None else {"mesh": mesh}), **fields})
        return len(self.doc["nodes"]) - 1

    def write(self, path, used: list[str] = (), required: list[str] = ()) -> str:
        """A .gltf with the buffer inline (data URI), the scene of every node no other node holds."""
        held = {c for n in self.doc["nodes"] for c in n.get("children", [])}
        self.doc["scenes"] = [{"nodes": [i for i in range(len(self.doc["nodes"])) if i not in held]}]
        self.doc["buffers"] = [{"byteLength": len(self.blob),
                                "uri": "data:application/octet-stream;base64," + base64.b64encode(self.blob).decode()}]
        if used:
            self.doc["extensionsUsed"] = list(used)
        if required:
            self.doc["extensionsRequired"] = list(required)
        path.write_text(json.dumps(self.doc))
        return str(path)


def _float_mesh(d: Doc, v: np.ndarray, f: np.ndarray, material: str) -> int:
    d.doc["materials"].append({"name": material})
    prim = {"attributes": {"POSITION": d.accessor(v.astype(np.float32), "VEC3", 5126)},
            "indices": d.accessor(f.astype(np.uint32).reshape(-1), "SCALAR", 5125), "material": len(d.doc["materials"]) - 1}
    d.doc["meshes"].append({"primitives": [prim]})
    return len(d.doc["meshes"]) - 1


def _bounds(scene, name: str) -> np.ndarray:
    """(2, 3) min / max corner of part ``name``'s vertices."""
    v = scene.vertices[np.unique(scene.faces[scene.face_part == scene.part_names.index(name)])]
    return np.stack([v.min(0), v.max(0)])


def _corners(box: tuple) -> np.ndarray:
    c, s = np.asarray(box[0]), np.asarray(box[1])
    return np.stack([c - s / 2, c + s / 2])


def test_dequantize_closed_form():
    np.testing.assert_allclose(dequantize(np.array([-128, -127, 0, 127], np.int8), True), [-1, -1, 0, 1])
    np.testing.assert_allclose(dequantize(np.array([0, 65535], np.uint16), True), [0, 1])
    np.testing.assert_array_equal(dequantize(np.array([-3, 7], np.int16), False), [-3, 7])


def test_sparse_accessor_substitutes_its_rows():
    d = Doc()
    base = d.accessor(np.arange(12, dtype=np.float32).reshape(4, 3), "VEC3", 5126)
    where = d.view(np.array([2], np.uint16).tobytes())
    values = d.view(np.array([[9, 9, 9]], np.float32).tobytes())
    d.doc["accessors"][base]["sparse"] = {"count": 1, "indices": {"bufferView": where, "componentType": 5123},
                                          "values": {"bufferView": values}}
    out = accessor(d.doc, [bytes(d.blob)], base)
    np.testing.assert_array_equal(out, [[0, 1, 2], [3, 4, 5], [9, 9, 9], [9, 10, 11]])


def test_draco_room_loads_as_its_plain_twin(mi, tmp_path):
    DracoPy = pytest.importorskip("DracoPy")
    plain, draco = Doc(), Doc()
    for name, box, material in (("Room", ROOM, "Plaster"), ("Table", TABLE, "Oak")):
        v, f = P.box(*box)[:2]
        plain.node(name, _float_mesh(plain, v, f, material))
        # As Blender's exporter writes it: the accessors keep count and type, the data is one Draco bitstream.
        draco.doc["materials"].append({"name": material})
        stream = DracoPy.encode(v.astype(np.float32), f.astype(np.uint32), quantization_bits=14)
        pos = {"componentType": 5126, "count": len(v), "type": "VEC3"}
        idx = {"componentType": 5125, "count": f.size, "type": "SCALAR"}
        draco.doc["accessors"] += [pos, idx]
        n = len(draco.doc["accessors"])
        prim = {"attributes": {"POSITION": n - 2}, "indices": n - 1, "material": len(draco.doc["materials"]) - 1,
                "extensions": {"KHR_draco_mesh_compression": {"bufferView": draco.view(stream), "attributes": {"POSITION": 0}}}}
        draco.doc["meshes"].append({"primitives": [prim]})
        draco.node(name, len(draco.doc["meshes"]) - 1)
    ext = ["KHR_draco_mesh_compression"]
    a = load(plain.write(tmp_path / "plain.gltf"))
    b = load(draco.write(tmp_path / "draco.gltf", ext, ext))
    assert b.part_names == a.part_names and "Table_Oak" in a.part_names
    assert len(b.faces) == len(a.faces) == 24
    for name in a.part_names:
        # 14-bit quantization over the room's 5 m: within 0.4 mm.
        np.testing.assert_allclose(_bounds(b, name), _bounds(a, name), atol=5e-4)


def test_quantized_positions_and_normals_are_dequantized(mi, tmp_path):
    """gltf-transform quantize's layout: normalized int16 positions in [-1, 1], the node's scale and translation
    undo the quantization; int8 normalized normals."""
    d = Doc()
    for name, box in (("Room", ROOM), ("Table", TABLE)):
        v, f = P.box(*box)[:2]
        lo, hi = v.min(0), v.max(0)
        centre, half = (lo + hi) / 2, (hi - lo).max() / 2
        q = np.round((v - centre) / half * 32767).astype(np.int16)
        normals = np.round(np.tile([0.0, 1.0, 0.0], (len(v), 1)) * 127).astype(np.int8)
        normals = np.concatenate([normals, np.zeros((len(v), 1), np.int8)], 1)  # padded to 4 bytes per vertex
        d.doc["materials"].append({"name": "Paint"})
        prim = {"attributes": {"POSITION": d.accessor(q, "VEC3", 5122, normalized=True)},
                "indices": d.accessor(f.astype(np.uint16).reshape(-1), "SCALAR", 5123), "material": len(d.doc["materials"]) - 1}
        # A stride of 4 bytes for three int8 components, as the spec asks of vertex attributes.
        view = d.view(normals.tobytes())
        d.doc["bufferViews"][view]["byteStride"] = 4
        d.doc["accessors"].append({"bufferView": view, "componentType": 5120, "normalized": True, "count": len(v),
                                   "type": "VEC3"})
        prim["attributes"]["NORMAL"] = len(d.doc["accessors"]) - 1
        d.doc["meshes"].append({"primitives": [prim]})
        d.node(name, len(d.doc["meshes"]) - 1, translation=centre.tolist(), scale=[half] * 3)
    s = load(d.write(tmp_path / "quantized.gltf", ["KHR_mesh_quantization"], ["KHR_mesh_quantization"]))
    tol = 2 * 2.5 / 32767
    np.testing.assert_allclose(np.stack([s.vertices.min(0), s.vertices.max(0)]), _corners(ROOM), atol=tol)
    np.testing.assert_allclose(_bounds(s, "Table_Paint"), _corners(TABLE), atol=tol)
    np.testing.assert_allclose(s.normals, np.tile([0.0, 1.0, 0.0], (len(s.normals), 1)), atol=1e-6)


def test_gpu_instancing_draws_every_instance(mi, tmp_path):
    d = Doc()
    v, f = P.box(*ROOM)[:2]
    d.node("Room", _float_mesh(d, v, f, "Plaster"))
    v, f = P.box(*STOOL)[:2]
    stools = d.node("Stool", _float_mesh(d, v, f, "Steel"), translation=[0.0, 0.0, 1.0])
    t = np.array([[-1.5, 0.0, 0.0], [0.0, 0.0, 0.0], [1.5, 0.0, 0.0]], np.float32)
    # The last instance turns a quarter about +Y: its x and z extents swap.
    r = np.array([[0, 0, 0, 1], [0, 0, 0, 1], [0, np.sqrt(0.5), 0, np.sqrt(0.5)]], np.float32)
    d.doc["nodes"][stools]["extensions"] = {"EXT_mesh_gpu_instancing": {
        "attributes": {"TRANSLATION": d.accessor(t, "VEC3", 5126), "ROTATION": d.accessor(r, "VEC4", 5126)}}}
    s = load(d.write(tmp_path / "instanced.gltf", ["EXT_mesh_gpu_instancing"], ["EXT_mesh_gpu_instancing"]))
    names = [n for n in s.part_names if n.startswith("Stool")]
    assert sorted(names) == ["Stool_Steel", "Stool_Steel_2", "Stool_Steel_3"]
    # Instances numbered as the reader meets them; matched to the file's by where they stand (x).
    names.sort(key=lambda n: _bounds(s, n)[:, 0].mean())
    half = np.array(STOOL[1]) / 2
    for name, offset, h in zip(names, t, (half, half, half[[2, 1, 0]])):
        centre = np.array(STOOL[0]) + offset + [0.0, 0.0, 1.0]
        np.testing.assert_allclose(_bounds(s, name), [centre - h, centre + h], atol=1e-6)


def test_meshopt_is_refused_in_one_line(mi, tmp_path):
    d = Doc()
    v, f = P.box(*ROOM)[:2]
    d.node("Room", _float_mesh(d, v, f, "Plaster"))
    path = d.write(tmp_path / "packed.gltf", ["EXT_meshopt_compression"], ["EXT_meshopt_compression"])
    with pytest.raises(SceneError, match=r"packed\.gltf: .*meshopt-compressed .*gltf-transform/cli copy") as e:
        load(path)
    assert "\n" not in str(e.value)
