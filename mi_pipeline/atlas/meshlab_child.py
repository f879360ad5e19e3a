"""Child process of :mod:`mi_pipeline.atlas.meshlab`: run MeshLab's raster projection filter.

``python -m mi_pipeline.atlas.meshlab_child JOB.json`` where the job holds ``texsize``,
``deptheta`` and ``bakes``: a list of {"project": .mlp path, "out": PNG path}. It must
start with the environment :func:`mi_pipeline.atlas.meshlab.meshlab_env` builds (Qt's
xcb platform on an X display, pymeshlab's ``lib`` on ``LD_LIBRARY_PATH``).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path


def main(job_path: str) -> None:
    import pymeshlab

    job = json.loads(Path(job_path).read_text())
    seconds = []
    for b in job["bakes"]:
        ms = pymeshlab.MeshSet()
        ms.load_project(b["project"])
        name = Path(b["out"]).name
        t0 = time.perf_counter()
        ms.compute_color_and_texture_from_active_rasters_projection(
            textname=name, texsize=int(job["texsize"]), dorefill=True, deptheta=float(job["deptheta"]),
            useangle=True, usedistance=True, useborders=True, usesilhouettes=True, usealpha=False)
        seconds.append(time.perf_counter() - t0)
        # pymeshlab keeps the baked texture in memory only.
        ms.current_mesh().texture(name).save(b["out"])
    Path(job["result"]).write_text(json.dumps({"seconds": seconds}))


if __name__ == "__main__":
    main(sys.argv[1])
