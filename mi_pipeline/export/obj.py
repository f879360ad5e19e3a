"""Wavefront OBJ + MTL export with PBR texture maps (basecolor, roughness, metallic PNGs).

OBJ texture coordinates have v pointing up (v = 0 is the bottom image row), so vt is
written as (u, 1 - v) from the project's glTF-convention uv.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mi_pipeline.export.common import check_mesh, write_texture_pngs

_MATERIAL = "atlas"


def write_obj(
    path: str | Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    uv: np.ndarray,
    basecolor: np.ndarray,
    roughness: np.ndarray,
    metallic: np.ndarray,
    normals: np.ndarray | None = None,
) -> None:
    """Write ``path`` (.obj), the .mtl of the same stem, and basecolor/roughness/metallic.png beside it.

    vertices (V, 3) world meters Y up, faces (F, 3), uv (V, 2) with v = 0 the top image row,
    normals (V, 3) or None (area-weighted normals are computed); basecolor (H, W, 3) linear,
    roughness (H, W) perceptual, metallic (H, W). The MTL uses map_Kd and the PBR extension
    keys Pr/Pm, map_Pr/map_Pm.
    """
    path = Path(path)
    v, f, t, n = check_mesh(vertices, faces, uv, normals)
    bc_png, r_png, m_png = write_texture_pngs(path.parent, basecolor, roughness, metallic)
    mtl = path.with_suffix(".mtl")
    mtl.write_text(
        f"newmtl {_MATERIAL}\n"
        "Ka 0 0 0\nKd 1 1 1\nKs 0 0 0\nd 1\nillum 2\n"
        f"map_Kd {bc_png.name}\n"
        "Pr 1\nPm 1\n"
        f"map_Pr {r_png.name}\nmap_Pm {m_png.name}\n"
    )
    vt = np.stack([t[:, 0], 1.0 - t[:, 1]], axis=1)
    # One index per corner for position, texcoord and normal alike (1-based).
    idx = np.repeat(f.astype(np.int64) + 1, 3, axis=1)
    with open(path, "w") as fh:
        fh.write(f"mtllib {mtl.name}\n")
        np.savetxt(fh, v, fmt="v %.7g %.7g %.7g")
        np.savetxt(fh, vt, fmt="vt %.7g %.7g")
        np.savetxt(fh, n, fmt="vn %.7g %.7g %.7g")
        fh.write(f"usemtl {_MATERIAL}\n")
        np.savetxt(fh, idx, fmt="f %d/%d/%d %d/%d/%d %d/%d/%d")
