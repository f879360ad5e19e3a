"""Dataset generation throughput per camera mode, size on disk, and how fast training reads it.

Usage: PYTHONPATH=. python bench/dataset.py [--scenes 8] [--views 8] [--sequence 16] [--res 256 256]
       [--spp 4] [--no-denoise] [--oidn fast] [--workers 0] [--modes random paper sequence]

Per mode: images/s of `mi-pipeline dataset` (scene set-up, rendering and writing included;
the backend's start-up in this process is not, the workers' is) and MB per 1,000 views.
Then the readers on the random-mode dataset: samples/s of SVBRDFDataset the first time
(decoding the frame files into the cache) and after (from the cache).
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from mi_pipeline.dataset.generate import DatasetConfig, generate_dataset
from mi_pipeline.render import pathtrace


def folder_bytes(root: Path, exclude: tuple[str, ...] = (".cache", "webdataset")) -> int:
    """Bytes of the files under ``root``, outside the ``exclude`` folders."""
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file() and not set(p.relative_to(root).parts) & set(exclude))


def read_rate(root: Path) -> tuple[float, float]:
    """Samples per second of SVBRDFDataset over every sample: cold (building the cache), then warm."""
    from mi_pipeline.dataset.torch_dataset import SVBRDFDataset

    rates = []
    for _ in range(2):
        ds = SVBRDFDataset(root, split=None, crop=128, augment=True)
        t0 = time.perf_counter()
        for i in range(len(ds)):
            ds[i]
        rates.append(len(ds) / (time.perf_counter() - t0))
    return rates[0], rates[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--views", type=int, default=8)
    ap.add_argument("--sequence", type=int, default=16)
    ap.add_argument("--res", type=int, nargs=2, default=(256, 256))
    ap.add_argument("--spp", type=int, default=pathtrace.FRAME_SPP)
    ap.add_argument("--atlas-size", type=int, default=512)
    ap.add_argument("--denoise", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--oidn", choices=("high", "balanced", "fast"), default=DatasetConfig.oidn)
    ap.add_argument("--workers", type=int, default=DatasetConfig.workers, help="0: one per core")
    ap.add_argument("--modes", nargs="+", default=["random", "paper", "sequence"])
    a = ap.parse_args()
    from mi_pipeline import backend

    backend.mitsuba()  # backend start-up is not part of the rate
    w, h = a.res
    print(f"dataset at {w}x{h}, {a.spp} spp{f', OIDN {a.oidn}' if a.denoise else ' raw'}, atlas {a.atlas_size}^2, "
          f"{a.scenes} rooms, {a.workers or os.cpu_count()} worker(s) on {os.cpu_count()} cores")
    print("| mode | views | s | images/s | s per room | MB per 1,000 views |")
    print("|---|---|---|---|---|---|")
    tmp = Path(tempfile.mkdtemp())
    try:
        for mode in a.modes:
            out = tmp / mode
            kw = {"sequence": a.sequence} if mode == "sequence" else {"schedule": mode}
            cfg = DatasetConfig(out, a.scenes, a.views, res=(w, h), spp=a.spp, denoise=a.denoise, oidn=a.oidn,
                                workers=a.workers, atlas_size=a.atlas_size, progress=False, **kw)
            t0 = time.perf_counter()
            index = generate_dataset(cfg)
            wall = time.perf_counter() - t0
            n = sum(s["frames"] for s in index["scenes"])
            mb = folder_bytes(out) / n * 1000 / 1e6
            print(f"| {mode} | {n} | {wall:.1f} | {n / wall:.2f} | {wall / a.scenes:.1f} | {mb:.0f} |")
        if "random" in a.modes:
            cold, warm = read_rate(tmp / "random")
            print(f"reader (SVBRDFDataset, 128² crops): {cold:.0f} samples/s decoding the files into the cache, "
                  f"{warm:.0f} samples/s from the cache")
    finally:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
