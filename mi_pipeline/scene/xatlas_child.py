"""Child process for :func:`mi_pipeline.scene.unwrap.xatlas_unwrap`: ``python -m ... IN.npz OUT.npz``.

Kept apart so that an xatlas segfault or hang only ends this process.
"""

import sys

import numpy as np
import xatlas


def main(src: str, dst: str) -> None:
    with np.load(src) as z:
        vertices, faces, resolution = z["vertices"], z["faces"], int(z["resolution"])
    atlas = xatlas.Atlas()
    atlas.add_mesh(vertices, faces)
    pack = xatlas.PackOptions()
    pack.resolution = resolution
    pack.padding = 4
    pack.bilinear = True
    atlas.generate(xatlas.ChartOptions(), pack)
    vmap, idx, uv = atlas[0]
    np.savez(dst, vmap=vmap, faces=idx, uv=uv)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
