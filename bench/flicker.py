"""Benchmark: Stop-the-Pop flicker of one predictor over a fly-through of the bedroom.

Renders N frames (path-traced RGB, G-buffers, GT maps anti-aliased from 4 x 4 samples per
pixel by default) of the bedroom with seeded materials, predicts every frame with the chosen predictor,
then times :func:`mi_pipeline.evaluate.flicker.flicker` alone: rendering and prediction are
excluded. ``--predictor oracle`` returns the GT maps: its scores are the measure's floor on
a perfectly consistent sequence. Prints the total seconds and the breakdown
(warp = Dr.Jit reprojection + masks, FLIP = the official flip_evaluator, three maps per pair)
and the process CPU time, which the machine's load does not inflate.

    PYTHONPATH=. python bench/flicker.py [--frames 100] [--res 256] [--predictor baseline]
        [--gt-supersample 4] [--interpolation cubic]
"""

from __future__ import annotations

import argparse
import os
import time

from mi_pipeline.camera import fly_through
from mi_pipeline.evaluate.flicker import flicker
from mi_pipeline.generate.render_gen import RenderGenerator
from mi_pipeline.render import groundtruth, lighting
from mi_pipeline.render.gbuffers import render_gbuffers
from mi_pipeline.scene.procedural import SCENES
from mi_pipeline.scene.unwrap import unwrap
from mi_pipeline.svbrdf.predictors import ViewInput, get_predictor
from mi_pipeline.svbrdf.stage import camera_normals


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--predictor", default="baseline")
    ap.add_argument("--spp", type=int, default=4, help="RGB samples per pixel (setup only, not timed)")
    ap.add_argument("--gt-supersample", type=int, default=4, help="GT lookups per pixel and axis (1 = point-sampled)")
    ap.add_argument("--interpolation", default="cubic", choices=("cubic", "bilinear"), help="the warp's")
    args = ap.parse_args()

    t0 = time.perf_counter()
    scene, _ = unwrap(SCENES["bedroom"](0))
    gen = RenderGenerator(scene, "", seed=0, spp=args.spp)
    model = get_predictor(args.predictor)
    cams = fly_through(scene.first_view.with_size(args.res, args.res), scene.target, args.frames)
    gt_lookup = groundtruth.gt_sampler(gen.geometry, gen.atlas)
    frames, depths = [], []
    for i, cam in enumerate(cams):
        g = render_gbuffers(gen.geometry, scene, cam)
        rgb = lighting.tonemap(gen.render(cam, i).image, gen.exposure)
        gt = gt_lookup(cam, args.gt_supersample)
        frames.append(model.predict(ViewInput(rgb, g.depth, camera_normals(g.normal, cam.to_world), g.mask, gt,
                                               parts=g.part, categories=tuple(scene.part_categories))))
        depths.append(g.depth)
    setup = time.perf_counter() - t0

    t0, c0 = time.perf_counter(), time.process_time()
    result = flicker(frames, cams, depths, interpolation=args.interpolation)
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    w, f = result.timings["warp"], result.timings["flip"]
    load = os.getloadavg()[0]
    print(f"flicker of {args.frames} frames at {args.res}² ({args.predictor}, GT {args.gt_supersample}² samples per pixel, "
          f"{args.interpolation} warp; setup {setup:.1f} s not timed; "
          f"load average {load:.1f} on {os.cpu_count()} cores)")
    print(f"  total {total:.2f} s wall ({cpu:.2f} s CPU, all threads)  = warp {w:.2f} s + FLIP {f:.2f} s + other {total - w - f:.2f} s")
    print(f"  per pair: warp {1e3 * w / (args.frames - 1):.1f} ms, FLIP {1e3 * f / (3 * (args.frames - 1)):.1f} ms per map")
    for k, v in result.per_map.items():
        print(f"  {k:10s} mean {v['mean']:.4f}  sum {v['sum']:.3f}")


if __name__ == "__main__":
    main()
