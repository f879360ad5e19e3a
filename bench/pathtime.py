"""Where path-tracing time goes: path depth, emitter vs BSDF sampling, BSDF cost, AOVs, OIDN.

The bedroom's first view with seeded materials under the ``room`` preset (an area skylight
and two point lights), seconds per view (median of warm runs) for:
- Mitsuba ``path`` at max_depth 1..6 (1: camera rays and visible emitters only, 2: direct light),
  Russian roulette from ``pathtrace.RR_DEPTH``, and at max_depth 6 from Mitsuba's default bounce 5;
- Mitsuba ``direct`` (one bounce) with emitter sampling only, BSDF sampling only, and both;
- ``path`` max_depth 6 with a plain diffuse BSDF instead of the textured principled one;
- the albedo / normal guides: ``aov`` wrapped around ``path`` (one pass) or alone (a second pass);
- OIDN on the output.

Usage: PYTHONPATH=. .venv/bin/python bench/pathtime.py [--res 384] [--spp 8] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from timing import timed

from mi_pipeline.generate.render_gen import RenderGenerator
from mi_pipeline.render import lighting, mitsuba_scene, pathtrace
from mi_pipeline.scene.procedural import bedroom
from mi_pipeline.scene.unwrap import unwrap


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--res", type=int, default=384)
    ap.add_argument("--spp", type=int, default=pathtrace.SPP)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    from mi_pipeline import backend

    mi = backend.mitsuba()
    scene, _ = unwrap(bedroom(0))
    gen = RenderGenerator(scene, "", seed=0, spp=args.spp)
    cam = scene.first_view.with_size(args.res, args.res)
    sensor = mitsuba_scene.posed_sensor(cam, args.spp)
    # The same room and lights with Mitsuba's default diffuse BSDF: what the textured principled BSDF costs.
    diffuse = mitsuba_scene.scene(scene, None, lighting.preset("room", *scene.bbox)[0])

    def render(mi_scene, integrator) -> np.ndarray:
        return np.asarray(mi.render(mi_scene, sensor=sensor, integrator=integrator, spp=args.spp))

    def direct(emitter_samples: int, bsdf_samples: int):
        return mi.load_dict({"type": "direct", "emitter_samples": emitter_samples, "bsdf_samples": bsdf_samples})

    rows = [(f"path max_depth {d}", gen.mi_scene, pathtrace.integrator("path", d)) for d in range(1, 7)]
    rows += [("path max_depth 6, Russian roulette from 5", gen.mi_scene, pathtrace.integrator("path", 6, 5))]
    rows += [("direct: emitter sampling only", gen.mi_scene, direct(1, 0)),
             ("direct: BSDF sampling only", gen.mi_scene, direct(0, 1)),
             ("direct: both (MIS)", gen.mi_scene, direct(1, 1)),
             ("path max_depth 6, plain diffuse BSDF", diffuse, pathtrace.integrator("path", 6)),
             ("aov around path max_depth 6 (one pass)", gen.mi_scene, pathtrace.integrator("wrapped", 6)),
             ("aov alone: the guides' own pass", gen.mi_scene, pathtrace.integrator("guides"))]
    print(f"bedroom first view {args.res}², {args.spp} spp, {len(scene.faces)} triangles, variant {backend.variant()}, "
          f"{os.cpu_count()} cores; Russian roulette from bounce {pathtrace.RR_DEPTH}; seconds per view "
          f"(median of {args.repeats} warm runs)")
    print(f"{'pass':44s} {'first call':>10s} {'warm':>8s}")
    for name, mis, integ in rows:
        first, warm = timed(lambda mis=mis, integ=integ: render(mis, integ), args.repeats)
        print(f"{name:44s} {first:9.2f}s {warm:7.3f}s", flush=True)
    img = render(gen.mi_scene, pathtrace.integrator("wrapped", 6))
    raw, albedo, normal = img[..., :3], img[..., -6:-3], img[..., -3:]
    first, warm = timed(lambda: pathtrace.denoise_hdr(raw, albedo, normal), args.repeats)
    print(f"{'OIDN (albedo + normal guides, 8 px padding)':44s} {first:9.2f}s {warm:7.3f}s")


if __name__ == "__main__":
    main()
