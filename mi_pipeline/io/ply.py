"""Binary PLY for our meshes: positions, normals, uv per vertex and a part index per face.

This is the run directory's ``scene/mesh.ply`` and the mesh Mitsuba XML exports point at.
Mitsuba's PLY loader reads u, v as stored (no flip, unlike its OBJ loader).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

_VERTEX_PROPS = ("x", "y", "z", "nx", "ny", "nz", "u", "v")


def write_ply(
    path: str | Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    uv: np.ndarray,
    normals: np.ndarray | None = None,
    face_part: np.ndarray | None = None,
) -> None:
    """Write a binary little-endian PLY with vertex properties x y z nx ny nz u v.

    vertices (V, 3) world meters, faces (F, 3), uv (V, 2) with v = 0 the top image row
    (stored as is), normals (V, 3) or None (area-weighted normals are computed),
    face_part (F,) int part index per face or None (then no face property is written).
    """
    from mi_pipeline.export.common import check_mesh

    v, f, t, n = check_mesh(vertices, faces, uv, normals)
    vert = np.empty(len(v), dtype=[(k, "<f4") for k in _VERTEX_PROPS])
    for i, k in enumerate(("x", "y", "z")):
        vert[k] = v[:, i]
    for i, k in enumerate(("nx", "ny", "nz")):
        vert[k] = n[:, i]
    vert["u"], vert["v"] = t[:, 0], t[:, 1]
    # Each face is a list (a uint8 count, three int32 indices), then the optional part index.
    fields = [("n", "u1"), ("i", "<i4", (3,))] + ([("part", "<i4")] if face_part is not None else [])
    face = np.empty(len(f), dtype=fields)
    face["n"] = 3
    face["i"] = f
    if face_part is not None:
        face["part"] = np.asarray(face_part, dtype=np.int32)
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment mi_pipeline\n"
        f"element vertex {len(v)}\n"
        + "".join(f"property float {k}\n" for k in _VERTEX_PROPS)
        + f"element face {len(f)}\nproperty list uchar int vertex_indices\n"
        + ("property int part\n" if face_part is not None else "")
        + "end_header\n"
    )
    with open(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        fh.write(vert.tobytes())
        fh.write(face.tobytes())


def read_ply(path: str | Path) -> dict[str, np.ndarray]:
    """Read a PLY written by :func:`write_ply`.

    Returns a dict with vertices (V, 3), normals (V, 3), uv (V, 2), faces (F, 3) and,
    when present, face_part (F,).
    """
    data = Path(path).read_bytes()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise ValueError(f"{path}: not a PLY file")
    header = data[:end].decode("ascii").splitlines()
    counts = {ln.split()[1]: int(ln.split()[2]) for ln in header if ln.startswith("element")}
    has_part = "property int part" in header
    if "format binary_little_endian 1.0" not in header or "property float u" not in header:
        raise ValueError(f"{path}: not a mi_pipeline PLY")
    nv, nf = counts["vertex"], counts["face"]
    vdt = np.dtype([(k, "<f4") for k in _VERTEX_PROPS])
    fdt = np.dtype([("n", "u1"), ("i", "<i4", (3,))] + ([("part", "<i4")] if has_part else []))
    body = data[end + len(b"end_header\n"):]
    if len(body) != nv * vdt.itemsize + nf * fdt.itemsize:
        raise ValueError(f"{path}: truncated PLY")
    vert = np.frombuffer(body, vdt, nv)
    face = np.frombuffer(body, fdt, nf, offset=nv * vdt.itemsize)
    out = {
        "vertices": np.stack([vert["x"], vert["y"], vert["z"]], axis=1),
        "normals": np.stack([vert["nx"], vert["ny"], vert["nz"]], axis=1),
        "uv": np.stack([vert["u"], vert["v"]], axis=1),
        "faces": face["i"].astype(np.int32),
    }
    if has_part:
        out["face_part"] = face["part"].astype(np.int32)
    return out
