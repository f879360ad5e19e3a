"""Benchmark: warp views 00-03 of the bedroom's 5-view schedule into view 04.

Times the Dr.Jit kernel (:func:`mi_pipeline.reproject.warp.reproject`; the first call,
which traces and compiles or loads the kernel, is reported apart) against the torch
``grid_sample`` reference, both on the same inputs in the same process, and checks that
they agree. "ms/view" is the time to fill one target view from all four sources.

    PYTHONPATH=. python bench/reproject.py [--size 768] [--runs 10] [--weighting angle] [--threads N]
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Callable

import numpy as np
import torch

from mi_pipeline import backend
from mi_pipeline.camera import paper_schedule
from mi_pipeline.render import mitsuba_scene
from mi_pipeline.render.gbuffers import render_gbuffers
from mi_pipeline.reproject.torch_ref import reproject_torch
from mi_pipeline.reproject.warp import ReprojectResult, reproject
from mi_pipeline.scene.procedural import SCENES


def timed(fn: Callable[[], ReprojectResult], runs: int) -> tuple[float, float, ReprojectResult]:
    """(first call ms, median ms of ``runs`` later calls, last result)."""
    t0 = time.perf_counter()
    res = fn()
    first = (time.perf_counter() - t0) * 1e3
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        res = fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return first, statistics.median(times), res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=768, help="image width and height in pixels")
    ap.add_argument("--runs", type=int, default=10, help="timed calls after the first")
    ap.add_argument("--weighting", default="angle", choices=["angle", "first"])
    ap.add_argument("--threads", type=int, default=0, help="worker threads for both (0: each library's default)")
    args = ap.parse_args()

    mi = backend.mitsuba()
    import drjit as dr

    if args.threads > 0:
        dr.set_thread_count(args.threads)
        torch.set_num_threads(args.threads)
    scene = SCENES["bedroom"](0)
    mi_scene = mitsuba_scene.scene(scene)
    cams = paper_schedule(scene.first_view.with_size(args.size, args.size), scene.target)
    gbs = [render_gbuffers(mi_scene, scene, c) for c in cams]
    # Images: world normals mapped to [0, 1], taken as linear colour.
    images = [np.ascontiguousarray(0.5 + 0.5 * g.normal, dtype=np.float32) for g in gbs]
    sources = [(cams[i], images[i], gbs[i].depth) for i in range(4)]
    target, depth = cams[4], gbs[4].depth

    dj_first, dj, a = timed(lambda: reproject(target, depth, sources, weighting=args.weighting), args.runs)
    th_first, th, b = timed(lambda: reproject_torch(target, depth, sources, weighting=args.weighting), args.runs)

    both = a.known & b.known
    print(f"bedroom {args.size}x{args.size}, sources 00-03 -> 04, weighting {args.weighting}, "
          f"{mi.variant()} ({dr.thread_count()} threads), torch {torch.__version__} ({torch.get_num_threads()} threads)")
    print(f"known: {a.known.mean():.1%} of the view; drjit/torch masks agree on {(a.known == b.known).mean():.4%}, "
          f"max |diff| {np.abs(a.image - b.image)[both].max():.2e}")
    print(f"first call: drjit {dj_first:.1f} ms  torch {th_first:.1f} ms")
    print(f"drjit: {dj:.1f} ms/view  torch: {th:.1f} ms/view  speedup: {th / dj:.1f}x")


if __name__ == "__main__":
    main()
