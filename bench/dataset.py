"""Dataset generation throughput: images per second at 256^2 on this machine.

Usage: PYTHONPATH=. python bench/dataset.py [--scenes 2] [--views 4] [--res 256] [--spp 4] [--no-denoise]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from mi_pipeline.dataset.generate import generate_dataset
from mi_pipeline.render import pathtrace


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=2)
    ap.add_argument("--views", type=int, default=4)
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--spp", type=int, default=pathtrace.FRAME_SPP)
    ap.add_argument("--atlas-size", type=int, default=512)
    ap.add_argument("--denoise", action=argparse.BooleanOptionalAction, default=True)
    a = ap.parse_args()
    from mi_pipeline import backend

    backend.mitsuba()  # backend start-up is not part of the rate
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        generate_dataset(out, a.scenes, a.views, a.res, seed=0, spp=a.spp, atlas_size=a.atlas_size, progress=False,
                         denoise=a.denoise)
        wall = time.perf_counter() - t0
    n = a.scenes * a.views
    print(f"dataset: {n} images at {a.res}^2, {a.spp} spp{'' if a.denoise else ' raw'}, atlas {a.atlas_size}^2 on {os.cpu_count()} cores: "
          f"{wall:.1f} s, {n / wall:.2f} images/s ({wall / a.scenes:.1f} s/scene incl. unwrap + atlas bake)")


if __name__ == "__main__":
    main()
