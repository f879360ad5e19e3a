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

CACHE_VERSION = 2


def cache_dir() -> Path:
    """``$MI_PIPELINE_CACHE`` or ``~/.cache/mi_pipeline``."""
    root = os.environ.get("MI_PIPELINE_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "mi_pipeline")
    return Path(root)


def xatlas_unwrap(
    vertices: np.ndarray, faces: np.ndarray, resolution: int = 1024, timeout_s: float = 30.0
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


def planar_unwrap(scene: Scene, padding_px: float = 2.0, resolution: int = 1024,
                  smooth_iters: int = 16) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A fallback unwrap that always works and scales to scan-sized meshes (vectorized).

    Each face takes the dominant axis (of six directions) of its normal diffused over its
    neighbours ``smooth_iters`` times, then the majority axis of its neighbourhood, so that
    a noisy scan splits into a few large charts instead of thousands of specks; faces are grouped by part and axis,
    split into edge-connected charts, projected orthographically on their axis plane at a
    common texel density and shelf-packed. Charts of a folded surface may overlap
    themselves in rare cases; it is a fallback, not a replacement for xatlas.
    """
    fn = _smoothed_normals(scene, smooth_iters)
    axis = np.argmax(np.abs(fn), axis=1)
    direction = axis * 2 + (fn[np.arange(len(fn)), axis] > 0)
    a, b = _edge_pairs(scene.faces)
    same_part = scene.face_part[a] == scene.face_part[b]
    direction = _majority(direction, a[same_part], b[same_part], 6)
    axis = direction // 2
    chart = _connected_charts(a, b, scene.face_part.astype(np.int64) * 6 + direction)
    n_charts = int(chart.max()) + 1
    # One new vertex per (chart, old vertex) pair; its 2D point is on the chart's axis plane.
    corner_chart = np.repeat(chart, 3)
    pairs, inverse = np.unique(corner_chart * len(scene.vertices) + scene.faces.reshape(-1), return_inverse=True)
    vmap, vchart = pairs % len(scene.vertices), pairs // len(scene.vertices)
    # A chart's faces share one axis; its plane's two coordinates: X -> (z, y), Y -> (x, z), Z -> (x, y).
    plane = np.array([[2, 1], [0, 2], [0, 1]])[axis[_first_face(chart, n_charts)]]
    p = np.take_along_axis(scene.vertices[vmap].astype(np.float64), plane[vchart], axis=1)
    lo = np.full((n_charts, 2), np.inf)
    hi = np.full((n_charts, 2), -np.inf)
    np.minimum.at(lo, vchart, p)
    np.maximum.at(hi, vchart, p)
    p -= lo[vchart]
    size = np.maximum(hi - lo, 1e-6)
    # Texel density so that the charts' total bounding area fills about half of the atlas.
    scale = math.sqrt(0.5 / max(float(np.prod(size, axis=1).sum()), 1e-12))
    # Padding shrinks when there are so many charts that the gutters alone would not fit.
    pad = min(padding_px / resolution, 0.25 / math.sqrt(n_charts))
    order = np.argsort(-size[:, 1], kind="stable")
    while (placed := _shelf_pack_sizes(size[order] * scale, pad)) is None:
        scale *= 0.9
    offset = np.zeros((n_charts, 2))
    offset[order] = placed
    uv = p * scale + offset[vchart]
    return vmap, inverse.reshape(-1, 3).astype(np.int32), uv.astype(np.float32)


def _first_face(chart: np.ndarray, n_charts: int) -> np.ndarray:
    """(n_charts,) index of one face of each chart."""
    first = np.full(n_charts, len(chart), np.int64)
    np.minimum.at(first, chart, np.arange(len(chart)))
    return first


def _smoothed_normals(scene: Scene, iters: int) -> np.ndarray:
    """(F, 3) area-weighted face normals diffused ``iters`` times faces -> vertices -> faces.

    Scan noise averages out while the surface's large-scale orientation stays (a flat
    piece keeps its normal exactly).
    """
    from scipy.sparse import coo_matrix

    nf, nv = len(scene.faces), len(scene.vertices)
    inc = coo_matrix((np.ones(3 * nf), (np.repeat(np.arange(nf), 3), scene.faces.reshape(-1))), shape=(nf, nv)).tocsr()
    n = scene.face_normals().astype(np.float64) * scene.face_areas()[:, None]
    for _ in range(iters):
        n = inc @ (inc.T @ n)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    return n


def _edge_pairs(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(E,), (E,) indices of the two faces on each side of every shared edge."""
    n = len(faces)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(n), 3)
    key = edges[:, 0].astype(np.int64) * (int(faces.max()) + 1) + edges[:, 1]
    order = np.argsort(key, kind="stable")
    k, o = key[order], owner[order]
    same = k[1:] == k[:-1]
    return o[:-1][same], o[1:][same]


def _majority(label: np.ndarray, a: np.ndarray, b: np.ndarray, n_labels: int, rounds: int = 3) -> np.ndarray:
    """``label`` (F,) after ``rounds`` of each face taking the most common label among itself and its edge neighbours.

    Removes the specks a noisy surface leaves along chart borders.
    """
    from scipy.sparse import coo_matrix, identity

    n = len(label)
    adj = coo_matrix((np.ones(2 * len(a)), (np.concatenate([a, b]), np.concatenate([b, a]))), shape=(n, n)).tocsr()
    adj = adj + identity(n, format="csr")
    for _ in range(rounds):
        onehot = coo_matrix((np.ones(n), (np.arange(n), label)), shape=(n, n_labels)).tocsr()
        label = np.asarray((adj @ onehot).argmax(axis=1)).reshape(-1)
    return label


def _connected_charts(a: np.ndarray, b: np.ndarray, group: np.ndarray) -> np.ndarray:
    """(F,) chart label (0..C-1): components of faces joined across edges (a, b) when their ``group`` values agree."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(group)
    keep = group[a] == group[b]
    adj = coo_matrix((np.ones(int(keep.sum())), (a[keep], b[keep])), shape=(n, n))
    return connected_components(adj, directed=False)[1]


def _shelf_pack_sizes(sizes: np.ndarray, pad: float) -> np.ndarray | None:
    """(N, 2) offsets placing boxes of (N, 2) sizes on shelves in [0, 1]², in order, or None if they do not fit."""
    x = y = shelf_h = pad
    offsets = np.zeros((len(sizes), 2))
    for i, (w, h) in enumerate(sizes.tolist()):
        if x + w + pad > 1.0:
            x, y, shelf_h = pad, y + shelf_h + pad, pad
        if w + 2 * pad > 1.0 or y + h + pad > 1.0:
            return None
        offsets[i] = x, y
        x += w + pad
        shelf_h = max(shelf_h, h)
    return offsets


UV_CHOICES = ("keep", "xatlas")


def unwrap(scene: Scene, resolution: int = 1024, timeout_s: float = 30.0, use_cache: bool = True,
           uv: str = "keep", xatlas_max_faces: int = 200_000) -> tuple[Scene, str]:
    """``scene`` with one UV atlas, and how it was made.

    ``uv="keep"`` keeps a loaded file's texture coordinates when they form one valid
    layout (method 'file'), or, when only each part's own layout is valid (one [0, 1]²
    layout per material), repacks the parts side by side ('file-repacked'); otherwise,
    and with ``uv="xatlas"``, the scene is unwrapped: 'xatlas' or 'planar' (its fallback),
    read from the on-disk cache when it holds this geometry. A rejected file layout adds "(file UVs not used: REASON)". xatlas runs
    in a child process killed after ``timeout_s`` seconds and is not tried above
    ``xatlas_max_faces`` faces (it takes minutes there): the planar fallback finishes a
    million faces in well under a minute.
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
    unwrapped, method = _atlas_unwrap(scene, resolution, timeout_s, use_cache, len(scene.faces) <= xatlas_max_faces)
    return unwrapped, method + note


def _atlas_unwrap(scene: Scene, resolution: int, timeout_s: float, use_cache: bool, try_xatlas: bool) -> tuple[Scene, str]:
    """xatlas in its child process (when ``try_xatlas``), else the planar fallback, cached on disk by geometry hash."""
    key = f"v{CACHE_VERSION}-{scene.geometry_hash()}-{resolution}"
    path = cache_dir() / "uv" / f"{key}.npz"
    if use_cache and path.is_file():
        with np.load(path) as z:
            # The method that made the cached layout: what a run records does not depend on the cache.
            return scene.with_uv(scene.vertices[z["vmap"]], z["faces"], z["uv"], z["vmap"]), str(z["method"])
    result = xatlas_unwrap(scene.vertices, scene.faces, resolution, timeout_s) if try_xatlas else None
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
