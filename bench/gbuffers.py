"""Seconds per view for the bedroom at 512²: geometry buffers, GT buffers, raw 64-spp and denoised path tracing.

Usage: .venv/bin/python bench/gbuffers.py [--res 512] [--repeats 5]
"""

from __future__ import annotations

import argparse

from timing import timed

from mi_pipeline.atlas.rasterize import rasterize
from mi_pipeline.camera import paper_schedule
from mi_pipeline.generate.render_gen import material_functions
from mi_pipeline.materials import assign
from mi_pipeline.render import groundtruth, lighting, mitsuba_scene, pathtrace
from mi_pipeline.render.gbuffers import render_gbuffers
from mi_pipeline.scene.procedural import bedroom
from mi_pipeline.scene.unwrap import unwrap


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--res", type=int, default=512)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    scene, _ = unwrap(bedroom(0))
    cams = [c.with_size(args.res, args.res) for c in paper_schedule(scene.first_view, scene.target)]
    parts = list(zip(scene.part_names, scene.part_categories))
    assignment = assign("white marble floor, walnut furniture, golden vase", parts, 0)
    atlas = groundtruth.bake_materials(rasterize(scene, 1024), material_functions(scene, assignment, 0))
    emitters, _ = lighting.preset("room", *scene.bbox)
    bsdf = mitsuba_scene.principled_bsdf(atlas.basecolor, atlas.roughness, atlas.metallic)
    mis = mitsuba_scene.scene(scene, bsdf, emitters)
    gt_lookup = groundtruth.gt_sampler(mis, atlas)
    k = iter(range(10**6))
    rows = [
        ("geometry buffers (depth, normal, position, uv, part, contour)", lambda: render_gbuffers(mis, scene, cams[next(k) % 5])),
        ("GT buffers (basecolor, roughness, metallic; textures loaded once)", lambda: gt_lookup(cams[next(k) % 5])),
        ("path-traced RGB, 64 spp, raw", lambda: pathtrace.trace(mis, cams[next(k) % 5], 64, denoise=False)),
        (f"path-traced RGB, {pathtrace.SPP} spp, denoised",
         lambda: pathtrace.trace(mis, cams[next(k) % 5], pathtrace.SPP, denoise=True)),
    ]
    print(f"bedroom, {args.res}x{args.res}, {len(scene.faces)} triangles, variant {mitsuba_scene.backend.variant()}")
    print(f"{'buffer':62s} {'first call':>11s} {'per view':>10s}")
    for name, fn in rows:
        first, med = timed(fn, args.repeats if "path" not in name else 2)
        print(f"{name:62s} {first:10.3f}s {med:9.3f}s")


if __name__ == "__main__":
    main()
