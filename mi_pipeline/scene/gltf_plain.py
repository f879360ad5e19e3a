"""glTF files that trimesh reads wrong or not at all, rewritten as a plain GLB before it reads them.

Three extensions change what a file's geometry is, and trimesh ignores them:

- ``KHR_draco_mesh_compression`` (Blender's "Compression" export option, ``gltf-transform draco``):
  the primitives' data is a Draco bitstream; trimesh sees empty accessors.
- ``KHR_mesh_quantization`` (``gltfpack``, ``gltf-transform quantize``): positions, normals and UVs
  stored as (normalized) integers; trimesh reads the integers as they are, so a room comes out
  thousands of times too large.
- ``EXT_mesh_gpu_instancing`` (Blender's GPU-instances option, ``gltfpack -mi``): one node drawn at
  many transforms; trimesh draws it once.

:func:`plain_glb` decodes these into float32 attributes, uint32 indices and one child node per
instance, keeping every node's name, transform and material name. Meshopt-compressed buffers
(``EXT_meshopt_compression``) are refused with one line saying how to write them without.
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path
from urllib.parse import unquote

import numpy as np

DRACO = "KHR_draco_mesh_compression"
INSTANCING = "EXT_mesh_gpu_instancing"
MESHOPT = ("EXT_meshopt_compression", "KHR_meshopt_compression")

# Vertex attributes the loader uses and their accessor types; a rewritten primitive keeps only these.
ATTRIBUTES = {"POSITION": "VEC3", "NORMAL": "VEC3", "TEXCOORD_0": "VEC2"}
_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
_FLOAT, _UINT = 5126, 5125
_JSON_CHUNK, _BIN_CHUNK = 0x4E4F534A, 0x004E4942


class GltfError(ValueError):
    """A glTF file that cannot be made plain (one line, no file name)."""


def gltf_json(path: Path) -> dict:
    """The JSON document of a .gltf or .glb file (a GLB's binary chunk is left unread)."""
    with open(path, "rb") as f:
        head = f.read(20)
        if head[:4] != b"glTF":
            return json.loads((head + f.read()).decode("utf-8"))
        # GLB: 12-byte header, then chunks of (length, type, payload): JSON first, then an optional BIN.
        if len(head) < 20:
            raise GltfError("the GLB ends inside its header")
        length, kind = struct.unpack_from("<II", head, 12)
        if kind != _JSON_CHUNK:
            raise GltfError("the GLB's first chunk is not JSON")
        return json.loads(f.read(length).decode("utf-8"))


def glb_binary(path: Path) -> bytes:
    """The binary chunk of a GLB file (empty for a .gltf or a GLB without one)."""
    data = path.read_bytes()
    if data[:4] != b"glTF":
        return b""
    at = 20 + struct.unpack_from("<I", data, 12)[0]
    if at + 8 > len(data) or struct.unpack_from("<I", data, at + 4)[0] != _BIN_CHUNK:
        return b""
    return data[at + 8:at + 8 + struct.unpack_from("<I", data, at)[0]]


def read_buffers(doc: dict, path: Path) -> list[bytes]:
    """The bytes of each buffer of ``path``'s ``doc``: the GLB's binary chunk, a data URI or a file beside it."""
    out = []
    for b in doc.get("buffers", []):
        uri = b.get("uri")
        if uri is None:
            out.append(glb_binary(path))
        elif uri.startswith("data:"):
            out.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            out.append((path.parent / unquote(uri)).read_bytes())
    return out


def values(doc: dict, buffers: list[bytes], index: int) -> np.ndarray:
    """(count, width) float64 values of accessor ``index``, normalized integers mapped as :func:`dequantize` does."""
    return dequantize(accessor(doc, buffers, index), doc["accessors"][index].get("normalized", False))


def _view_bytes(doc: dict, buffers: list[bytes], index: int) -> tuple[bytes, int]:
    """The bytes of buffer view ``index`` and its byte stride (0 = tightly packed)."""
    view = doc["bufferViews"][index]
    start = view.get("byteOffset", 0)
    data = buffers[view["buffer"]][start:start + view["byteLength"]]
    if len(data) != view["byteLength"]:
        raise GltfError(f"buffer view {index} runs past its buffer")
    return data, view.get("byteStride", 0)


def _elements(data: bytes, offset: int, stride: int, count: int, dtype: type, width: int) -> np.ndarray:
    """(count, width) elements of ``dtype`` from ``data`` at ``offset``, ``stride`` bytes apart (0 = packed)."""
    size = np.dtype(dtype).itemsize * width
    stride = stride or size
    if count and offset + (count - 1) * stride + size > len(data):
        raise GltfError("an accessor runs past its buffer view")
    raw = np.frombuffer(data, np.uint8)
    rows = np.lib.stride_tricks.as_strided(raw[offset:], (count, size), (stride, 1)) if count else raw[:0].reshape(0, size)
    return np.ascontiguousarray(rows).view(dtype).reshape(count, width)


def dequantize(values: np.ndarray, normalized: bool) -> np.ndarray:
    """Accessor values as float64: normalized integers mapped to [0, 1] (unsigned) or [-1, 1] (signed,
    c / (2^(b-1) - 1) clamped at -1, glTF 2.0 section 3.11); other values as they are."""
    if normalized and np.issubdtype(values.dtype, np.integer):
        return np.maximum(values.astype(np.float64) / np.iinfo(values.dtype).max, -1.0)
    return values.astype(np.float64)


def accessor(doc: dict, buffers: list[bytes], index: int) -> np.ndarray:
    """(count, width) values of accessor ``index`` in its stored dtype, sparse substitutions applied."""
    acc = doc["accessors"][index]
    if acc["type"] not in _WIDTH:
        raise GltfError(f"accessor {index} is a {acc['type']}, not a scalar or vector")
    dtype, width, count = _DTYPES[acc["componentType"]], _WIDTH[acc["type"]], acc["count"]
    if "bufferView" in acc:
        data, stride = _view_bytes(doc, buffers, acc["bufferView"])
        out = _elements(data, acc.get("byteOffset", 0), stride, count, dtype, width)
    else:
        out = np.zeros((count, width), dtype)
    sparse = acc.get("sparse")
    if sparse:
        n = sparse["count"]
        idx = sparse["indices"]
        where = _elements(_view_bytes(doc, buffers, idx["bufferView"])[0], idx.get("byteOffset", 0), 0, n,
                          _DTYPES[idx["componentType"]], 1)[:, 0]
        vals = sparse["values"]
        out = out.copy()
        out[where] = _elements(_view_bytes(doc, buffers, vals["bufferView"])[0], vals.get("byteOffset", 0), 0, n,
                               dtype, width)
    return out


def _draco_primitive(doc: dict, buffers: list[bytes], prim: dict) -> dict[str, np.ndarray]:
    """The attributes (float64, dequantized per their accessors) and "indices" (uint32) of a Draco primitive."""
    import DracoPy

    ext = prim["extensions"][DRACO]
    try:
        mesh = DracoPy.decode(_view_bytes(doc, buffers, ext["bufferView"])[0])
    except Exception as e:  # DracoPy raises several types on a bad bitstream
        raise GltfError(f"a Draco-compressed primitive does not decode ({type(e).__name__})") from None
    out = {}
    for name in ATTRIBUTES:
        if name in ext["attributes"] and name in prim["attributes"]:
            values = np.asarray(mesh.get_attribute_by_unique_id(ext["attributes"][name])["data"])
            out[name] = dequantize(values, doc["accessors"][prim["attributes"][name]].get("normalized", False))
    faces = getattr(mesh, "faces", None)
    if faces is not None and len(faces):
        out["indices"] = np.asarray(faces, np.uint32).reshape(-1)
    return out


def _plain_primitive(doc: dict, buffers: list[bytes], prim: dict) -> dict[str, np.ndarray]:
    """The attributes (float64, dequantized) and "indices" (uint32) of a primitive stored as accessors."""
    out = {}
    for name in ATTRIBUTES:
        if name in prim["attributes"]:
            out[name] = values(doc, buffers, prim["attributes"][name])
    if "indices" in prim:
        out["indices"] = accessor(doc, buffers, prim["indices"]).reshape(-1).astype(np.uint32)
    return out


def _quantized(doc: dict) -> bool:
    """Whether a mesh attribute the loader reads is stored as integers."""
    accs = doc.get("accessors", [])
    return any(accs[p["attributes"][a]]["componentType"] != _FLOAT
               for m in doc.get("meshes", []) for p in m.get("primitives", [])
               for a in ATTRIBUTES if a in p.get("attributes", {}) and DRACO not in p.get("extensions", {}))


def _instances(doc: dict, buffers: list[bytes], node: dict) -> np.ndarray:
    """(N, 16) column-major local matrices of an instanced node's instances (T * R * S each)."""
    attrs = node["extensions"][INSTANCING]["attributes"]
    read = {k: values(doc, buffers, attrs[k]) for k in ("TRANSLATION", "ROTATION", "SCALE") if k in attrs}
    if not read:
        raise GltfError(f"node {node.get('name', '?')!r} is instanced without instance attributes")
    n = len(next(iter(read.values())))
    if any(len(v) != n for v in read.values()):
        raise GltfError(f"node {node.get('name', '?')!r}: its instance attributes differ in count")
    m = trs_matrices(read.get("TRANSLATION", np.zeros((n, 3))), read.get("ROTATION", np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))),
                     read.get("SCALE", np.ones((n, 3))))
    return m.transpose(0, 2, 1).reshape(n, 16)


def trs_matrices(t: np.ndarray, q: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(N, 4, 4) matrices T * R * S (column vectors) from (N, 3) translations, (N, 4) unit quaternions
    (x, y, z, w, glTF's order) and (N, 3) scales."""
    x, y, z, w = np.asarray(q, np.float64).T
    r = np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], 1)
    m = np.zeros((len(r), 4, 4))
    m[:, :3, :3] = r * np.asarray(s, np.float64)[:, None, :]
    m[:, :3, 3] = t
    m[:, 3, 3] = 1.0
    return m


def write_glb(doc: dict, blob: bytes) -> bytes:
    """A GLB of ``doc`` with ``blob`` as its binary chunk (buffer 0)."""
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    blob += b"\0" * (-len(blob) % 4)
    total = 12 + 8 + len(js) + 8 + len(blob)
    return (struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<II", len(js), _JSON_CHUNK) + js
            + struct.pack("<II", len(blob), _BIN_CHUNK) + blob)


def plain_glb(path: str | Path) -> bytes | None:
    """A GLB of ``path``'s meshes without Draco, quantization or GPU instancing (module docstring), or None
    when the file uses none of them and trimesh reads it as it is.

    The rewritten file keeps the nodes (names, transforms, cameras) and materials (names only: textures are
    dropped, the pipeline makes its own); its primitives hold float32 POSITION / NORMAL / TEXCOORD_0 and
    uint32 indices. Raises :class:`GltfError` for meshopt-compressed buffers and malformed data.
    """
    path = Path(path)
    doc = gltf_json(path)
    malformed = (KeyError, IndexError, TypeError, AttributeError)
    try:
        used = set(doc.get("extensionsUsed", [])) | set(doc.get("extensionsRequired", []))
        plain = not ({DRACO, INSTANCING} & used or _quantized(doc))
    except malformed:
        return None  # trimesh names what is wrong with the document
    meshopt = [e for e in MESHOPT if e in used]
    if meshopt:
        raise GltfError(f"its buffers are meshopt-compressed ({meshopt[0]}, as gltfpack -c writes), which this reader "
                        f"does not decode; write it without: npx @gltf-transform/cli copy {path.name} plain.glb")
    if plain:
        return None
    buffers = read_buffers(doc, path)
    try:
        return _rewrite(doc, buffers)
    except malformed as e:
        raise GltfError(f"malformed glTF data ({type(e).__name__}: {e})") from None


def _rewrite(doc: dict, buffers: list[bytes]) -> bytes:
    """The plain GLB of :func:`plain_glb` from a parsed document and its buffers."""
    blob = bytearray()
    views: list[dict] = []
    accessors: list[dict] = []

    def add(values: np.ndarray, kind: str, component: int) -> int:
        arr = np.ascontiguousarray(values, _DTYPES[component])
        blob.extend(b"\0" * (-len(blob) % 4))
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": arr.nbytes})
        blob.extend(arr.tobytes())
        acc = {"bufferView": len(views) - 1, "componentType": component, "count": len(arr), "type": kind}
        if kind == "VEC3" and component == _FLOAT and len(arr):
            acc["min"], acc["max"] = arr.min(0).tolist(), arr.max(0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    meshes = []
    for mesh in doc.get("meshes", []):
        prims = []
        for prim in mesh.get("primitives", []):
            read = (_draco_primitive if DRACO in prim.get("extensions", {}) else _plain_primitive)(doc, buffers, prim)
            if "POSITION" not in read:
                continue
            out = {"attributes": {a: add(read[a], kind, _FLOAT) for a, kind in ATTRIBUTES.items() if a in read},
                   "mode": prim.get("mode", 4)}
            if "indices" in read:
                out["indices"] = add(read["indices"], "SCALAR", _UINT)
            if "material" in prim:
                out["material"] = prim["material"]
            prims.append(out)
        meshes.append({"name": mesh.get("name", ""), "primitives": prims})

    nodes = [{k: v for k, v in n.items() if k in ("name", "children", "matrix", "translation", "rotation", "scale",
                                                    "mesh", "camera")} for n in doc.get("nodes", [])]
    for i, node in enumerate(doc.get("nodes", [])):
        if INSTANCING not in node.get("extensions", {}) or "mesh" not in node:
            continue
        # Each instance becomes a child drawing the node's mesh, named after the node (or, unnamed, its mesh)
        # with the instance number, which the loader reads as that object numbered per instance.
        name = node.get("name") or doc["meshes"][node["mesh"]].get("name") or "instance"
        nodes[i]["name"] = name
        kids = [{"name": f"{name}_{k}", "matrix": m.tolist(), "mesh": node["mesh"]}
                for k, m in enumerate(_instances(doc, buffers, node))]
        nodes[i].pop("mesh")
        nodes[i]["children"] = nodes[i].get("children", []) + list(range(len(nodes), len(nodes) + len(kids)))
        nodes.extend(kids)

    # Without scenes, the nodes no other node holds are the roots.
    held = {c for n in doc.get("nodes", []) for c in n.get("children", [])}
    roots = [i for i in range(len(doc.get("nodes", []))) if i not in held]
    out = {"asset": {"version": "2.0", "generator": "mi_pipeline gltf_plain"},
           "scenes": doc.get("scenes", [{"nodes": roots}]), "scene": doc.get("scene", 0),
           "nodes": nodes, "meshes": meshes,
           "materials": [{"name": m["name"]} if "name" in m else {} for m in doc.get("materials", [])],
           "accessors": accessors, "bufferViews": views, "buffers": [{"byteLength": len(blob)}]}
    if doc.get("cameras"):
        out["cameras"] = doc["cameras"]
    return write_glb(out, bytes(blob))
