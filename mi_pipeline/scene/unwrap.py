"""One UV atlas for the whole scene.

xatlas gives good charts but can hang or segfault on some meshes (NOTES.md), so it runs
in a child process with a time limit; when it fails, a planar-projection unwrap that
always works takes over. Results are cached on disk by geometry hash.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from mi_pipeline.scene.mesh import Scene

CACHE_VERSION = 1


def cache_dir() -> Path:
    """``$MI_PIPELINE_CACHE`` or ``~/.cache/mi_pipeline``."""
    root = os.environ.get("MI_PIPELINE_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "mi_pipeline")
    return Path(root)


def xatlas_unwrap(
    vertices: np.ndarray, faces: np.ndarray, resolution: int = 1024, timeout_s: float = 120.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Run xatlas in a child process (``python -m mi_pipeline.scene.xatlas_child``).

    Returns (vmap (V',) old-vertex index per new vertex, faces (F, 3), uv (V', 2)), or
    None when the child crashes, hangs past ``timeout_s`` or fails.
    """
    with tempfile.TemporaryDirectory(prefix="mi_xatlas_") as tmp:
        src, dst = os.path.join(tmp, "in.npz"), os.path.join(tmp, "out.npz")
        np.savez(src, vertices=vertices, faces=faces, resolution=resolution)
        try:
            proc = subprocess.run(
                [sys.executable, "-m", "mi_pipeline.scene.xatlas_child", src, dst],
                capture_output=True, timeout=timeout_s, check=False,
            )
        except subprocess.TimeoutExpired:
            return None
        if proc.returncode != 0 or not os.path.isfile(dst):
            return None
        with np.load(dst) as z:
            return z["vmap"].astype(np.int64), z["faces"].astype(np.int32), z["uv"].astype(np.float32)


def planar_unwrap(scene: Scene, padding_px: float = 4.0, resolution: int = 1024) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A fallback unwrap that always works.

    Faces are grouped by part and dominant normal axis (six directions), split into
    edge-connected charts, projected orthographically on their axis plane at a common
    texel density and shelf-packed. Charts of a folded surface may overlap themselves in
    rare cases; it is a fallback, not a replacement for xatlas.
    """
    fn = scene.face_normals()
    axis = np.argmax(np.abs(fn), axis=1)
    sign = (fn[np.arange(len(fn)), axis] > 0).astype(np.int64)
    group = scene.face_part.astype(np.int64) * 6 + axis * 2 + sign
    charts = _connected_charts(scene.faces, group)
    uv_axes = {0: (2, 1), 1: (0, 2), 2: (0, 1)}
    pieces = []
    for faces_idx in charts:
        ax = int(axis[faces_idx[0]])
        a, b = uv_axes[ax]
        verts = np.unique(scene.faces[faces_idx])
        p = scene.vertices[verts][:, [a, b]].astype(np.float64)
        p -= p.min(axis=0)
        pieces.append((faces_idx, verts, p))
    # Texel density so that the charts' total area fills about half of the atlas.
    area = sum(max(p[:, 0].max(), 1e-6) * max(p[:, 1].max(), 1e-6) for _, _, p in pieces)
    scale = math.sqrt(0.5 / max(area, 1e-12))
    pad = padding_px / resolution
    order = sorted(range(len(pieces)), key=lambda i: -pieces[i][2][:, 1].max())
    while True:
        placed = _shelf_pack([(pieces[i][2] * scale) for i in order], pad)
        if placed is not None:
            break
        scale *= 0.9
    new_vmap, new_uv, new_faces = [], [], np.zeros_like(scene.faces)
    offset = 0
    for k, i in enumerate(order):
        faces_idx, verts, p = pieces[i]
        remap = {int(v): offset + j for j, v in enumerate(verts)}
        new_vmap.append(verts)
        new_uv.append(p * scale + placed[k])
        new_faces[faces_idx] = np.vectorize(remap.get)(scene.faces[faces_idx])
        offset += len(verts)
    return np.concatenate(new_vmap), new_faces.astype(np.int32), np.concatenate(new_uv).astype(np.float32)


def _connected_charts(faces: np.ndarray, group: np.ndarray) -> list[np.ndarray]:
    """Split faces into edge-connected components of equal ``group`` value."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(faces)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(n), 3)
    key = edges[:, 0].astype(np.int64) * (faces.max() + 1) + edges[:, 1]
    order = np.argsort(key, kind="stable")
    k, o = key[order], owner[order]
    same = k[1:] == k[:-1]
    a, b = o[:-1][same], o[1:][same]
    keep = group[a] == group[b]
    adj = coo_matrix((np.ones(int(keep.sum())), (a[keep], b[keep])), shape=(n, n))
    _, labels = connected_components(adj, directed=False)
    order = np.argsort(labels, kind="stable")
    splits = np.flatnonzero(np.diff(labels[order])) + 1
    return np.split(order, splits)


def _shelf_pack(sizes_pts: list[np.ndarray], pad: float) -> list[np.ndarray] | None:
    """Offsets (2,) placing each chart's bounding box on shelves in [0, 1]², or None if they do not fit."""
    x = y = shelf_h = pad
    offsets = []
    for p in sizes_pts:
        w, h = p[:, 0].max(), p[:, 1].max()
        if x + w + pad > 1.0:
            x, y, shelf_h = pad, y + shelf_h + pad, pad
        if w + 2 * pad > 1.0 or y + h + pad > 1.0:
            return None
        offsets.append(np.array([x, y]))
        x += w + pad
        shelf_h = max(shelf_h, h)
    return offsets


UV_CHOICES = ("keep", "xatlas")


def unwrap(scene: Scene, resolution: int = 1024, timeout_s: float = 120.0, use_cache: bool = True,
           uv: str = "keep") -> tuple[Scene, str]:
    """``scene`` with one UV atlas, and how it was made.

    ``uv="keep"`` keeps a loaded file's texture coordinates when they form one valid
    layout (method 'file'), or, when only each part's own layout is valid (one [0, 1]²
    layout per material), repacks the parts side by side ('file-repacked'); otherwise,
    and with ``uv="xatlas"``, the scene is unwrapped: 'xatlas', 'planar' (its fallback)
    or 'cache:...'. A rejected file layout adds "(file UVs not used: REASON)".
    """
    from mi_pipeline.scene.uvlayout import layout_problem, repack_parts

    if uv not in UV_CHOICES:
        raise ValueError(f"unknown uv choice {uv!r} (use one of {', '.join(UV_CHOICES)})")
    note = ""
    if scene.uv is not None and uv == "keep":
        areas = scene.face_areas()
        problem = layout_problem(scene.uv, scene.faces, areas)
        if problem is None:
            return scene, "file"
        per_part = [layout_problem(scene.uv, scene.faces[scene.face_part == p], areas[scene.face_part == p])
                    for p in np.unique(scene.face_part)]
        if len(per_part) > 1 and all(q is None for q in per_part):
            vmap, faces, new_uv = repack_parts(scene.uv, scene.faces, scene.face_part, areas, resolution=resolution)
            return scene.with_uv(scene.vertices[vmap], faces, new_uv, vmap), "file-repacked"
        note = f" (file UVs not used: {problem})"
    unwrapped, method = _atlas_unwrap(scene, resolution, timeout_s, use_cache)
    return unwrapped, method + note


def _atlas_unwrap(scene: Scene, resolution: int, timeout_s: float, use_cache: bool) -> tuple[Scene, str]:
    """xatlas in its child process, else the planar fallback, cached on disk by geometry hash."""
    key = f"v{CACHE_VERSION}-{scene.geometry_hash()}-{resolution}"
    path = cache_dir() / "uv" / f"{key}.npz"
    if use_cache and path.is_file():
        with np.load(path) as z:
            return scene.with_uv(scene.vertices[z["vmap"]], z["faces"], z["uv"], z["vmap"]), f"cache:{z['method']}"
    result = xatlas_unwrap(scene.vertices, scene.faces, resolution, timeout_s)
    method = "xatlas"
    if result is None:
        result = planar_unwrap(scene, resolution=resolution)
        method = "planar"
    vmap, faces, uv = result
    if use_cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, vmap=vmap, faces=faces, uv=uv, method=method)
        os.replace(tmp, path)
    return scene.with_uv(scene.vertices[vmap], faces, uv, vmap), method
