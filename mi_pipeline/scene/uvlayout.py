"""Checks and repacking of a scene file's own texture coordinates.

A file's UVs are kept as the atlas when they form one layout in [0, 1]² whose charts do not
overlap, which is checked by rasterizing chart coverage (how many triangles cover each
texel centre). Files with one material per object usually give every part its own
[0, 1]² layout: those overlap each other, and :func:`repack_parts` lays the parts'
layouts side by side in one atlas, each scaled uniformly (so every chart keeps its shape)
to a common texel density.
"""

from __future__ import annotations

import math

import numpy as np

# Fractions of covered texels allowed to be covered twice / of 3D area allowed on degenerate UV triangles.
OVERLAP_TOL = 2e-3
DEGENERATE_TOL = 1e-3


def coverage_counts(uv: np.ndarray, faces: np.ndarray, res: int = 512, chunk: int = 4_000_000) -> np.ndarray:
    """(res, res) int32 number of triangles covering each texel centre ((j + .5) / res, (i + .5) / res).

    Args:
        uv: (V, 2) texture coordinates in [0, 1]². faces: (F, 3) vertex indices.
        chunk: candidate texels tested at once (bounds memory).
    """
    tri = np.asarray(uv, np.float64)[np.asarray(faces)] * res - 0.5
    # Orient every triangle counter-clockwise so one tie rule serves both windings.
    cw = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]) < 0
    tri[cw] = tri[cw][:, [0, 2, 1]]
    lo = np.clip(np.ceil(tri.min(axis=1)), 0, res - 1).astype(np.int64)
    hi = np.clip(np.floor(tri.max(axis=1)), 0, res - 1).astype(np.int64)
    nx, ny = np.maximum(hi[:, 0] - lo[:, 0] + 1, 0), np.maximum(hi[:, 1] - lo[:, 1] + 1, 0)
    n_cand = nx * ny
    counts = np.zeros(res * res, np.int64)
    cum = np.cumsum(n_cand)
    # The candidate texels of each triangle's bounding box, a bounded number at a time.
    for sel in np.split(np.arange(len(tri)), np.searchsorted(cum, np.arange(chunk, cum[-1], chunk))):
        k = np.repeat(sel, n_cand[sel])
        local = np.arange(len(k)) - np.repeat(np.cumsum(n_cand[sel]) - n_cand[sel], n_cand[sel])
        x, y = lo[k, 0] + local % nx[k], lo[k, 1] + local // nx[k]
        inside = np.ones(len(k), bool)
        for i in range(3):
            p, q = tri[k, i], tri[k, (i + 1) % 3]
            e = (q[:, 0] - p[:, 0]) * (y - p[:, 1]) - (q[:, 1] - p[:, 1]) * (x - p[:, 0])
            # Centres on an edge belong to one side only (a top-left rule), so a shared edge counts once.
            d = q - p
            owner = (d[:, 1] < 0) | ((d[:, 1] == 0) & (d[:, 0] > 0))
            inside &= (e > 0) | ((e == 0) & owner)
        np.add.at(counts, (y * res + x)[inside], 1)
    return counts.reshape(res, res).astype(np.int32)


def layout_problem(uv: np.ndarray, faces: np.ndarray, areas: np.ndarray, res: int = 512) -> str | None:
    """Why ``uv`` (V, 2) over ``faces`` (F, 3) is not a usable atlas, or None when it is.

    Usable: inside [0, 1]², almost no 3D area (``areas`` (F,) m²) on zero-area UV
    triangles, and at most :data:`OVERLAP_TOL` of the covered texels covered twice.
    """
    t = np.asarray(uv, np.float64)
    if not np.all(np.isfinite(t)) or t.min() < -1e-4 or t.max() > 1 + 1e-4:
        return "they leave [0, 1]² (tiled)"
    tri = t[np.asarray(faces)]
    uv_area = 0.5 * np.abs(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
    if areas[uv_area <= 1e-12].sum() > DEGENERATE_TOL * max(areas.sum(), 1e-12):
        return "some faces have no UV area"
    # Charts that do not overlap fit in the unit square; more area is overlap, found without
    # rasterizing (per-face box UVs make every triangle's box the whole square: minutes at 512²).
    if uv_area.sum() > 1.0 + OVERLAP_TOL:
        return f"charts overlap (their UV area is {uv_area.sum():.1f}x the unit square)"
    counts = coverage_counts(np.clip(t, 0.0, 1.0), faces, res)
    covered = (counts > 0).sum()
    if covered == 0:
        return "they cover no texel"
    if (counts > 1).sum() > OVERLAP_TOL * covered:
        return f"charts overlap on {100.0 * (counts > 1).sum() / covered:.1f}% of the covered texels"
    return None


def repack_parts(uv: np.ndarray, faces: np.ndarray, face_part: np.ndarray, areas: np.ndarray,
                 padding_px: float = 4.0, resolution: int = 1024) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One atlas from per-part layouts: each part's UV bounding box becomes a tile.

    A part's tile is its layout scaled uniformly so that its texel density (UV area per
    m²) matches every other part's, then all tiles are shelf-packed into [0, 1]² with
    ``padding_px`` texels between them. Vertices shared by two parts are split.
    Returns (vmap (V',) old vertex per new vertex, faces (F, 3), uv (V', 2)).
    """
    from mi_pipeline.scene.unwrap import _shelf_pack_sizes

    faces = np.asarray(faces)
    tiles = []
    for p in np.unique(face_part):
        sel = np.flatnonzero(face_part == p)
        verts, local = np.unique(faces[sel], return_inverse=True)
        t = np.asarray(uv, np.float64)[verts]
        tri = t[local.reshape(-1, 3)]
        uv_area = max(0.5 * float(np.abs(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])).sum()), 1e-12)
        t = (t - t.min(axis=0)) * math.sqrt(max(float(areas[sel].sum()), 1e-12) / uv_area)
        tiles.append((sel, verts, local.reshape(-1, 3), t))
    # Shrink a common scale until the tiles fit (the same loop as the planar fallback).
    total = sum(max(t[:, 0].max(), 1e-6) * max(t[:, 1].max(), 1e-6) for *_, t in tiles)
    scale = math.sqrt(0.6 / max(total, 1e-12))
    order = sorted(range(len(tiles)), key=lambda i: -tiles[i][3][:, 1].max())
    sizes = np.array([tiles[i][3].max(axis=0) for i in order])
    while (placed := _shelf_pack_sizes(sizes * scale, padding_px / resolution)) is None:
        scale *= 0.9
    vmap, new_uv, new_faces, offset = [], [], np.zeros_like(faces), 0
    for k, i in enumerate(order):
        sel, verts, local, t = tiles[i]
        vmap.append(verts)
        new_uv.append(t * scale + placed[k])
        new_faces[sel] = local + offset
        offset += len(verts)
    return np.concatenate(vmap), new_faces.astype(np.int32), np.concatenate(new_uv).astype(np.float32)


def texel_efficiency(uv: np.ndarray, faces: np.ndarray, res: int = 512) -> float:
    """Fraction of the atlas' texels that some chart covers (0..1)."""
    return float((coverage_counts(np.clip(np.asarray(uv, np.float64), 0, 1), faces, res) > 0).mean())
