"""Bake benchmark: bedroom, 5 views at 768^2 into a 2048^2 atlas, three maps.

Times rasterization and our Dr.Jit bake apart, MeshLab's filter on the same input, and
each one's oracle PSNR at a held-out view (views carry ground-truth maps).
Run: PYTHONPATH=. python bench/bake.py [--res 768] [--size 2048] [--no-meshlab]
"""

from __future__ import annotations

import argparse
import importlib.util
import time

import numpy as np

from mi_pipeline import backend
from mi_pipeline.atlas.bake import BlendConfig, bake, texel_area
from mi_pipeline.atlas.gutter import push_pull
from mi_pipeline.atlas.rasterize import rasterize
from mi_pipeline.camera import _orbit, paper_schedule
from mi_pipeline.io.images import linear_to_srgb
from mi_pipeline.materials import assign, get
from mi_pipeline.render import groundtruth, mitsuba_scene
from mi_pipeline.render.gbuffers import render_gbuffers
from mi_pipeline.scene.procedural import SCENES
from mi_pipeline.scene.unwrap import unwrap


def psnr(mis_plain, held, held_g, held_gt, maps: dict, coverage: np.ndarray) -> list[float]:
    """PSNR per map at the held-out view on pixels some view saw (basecolor in sRGB)."""
    got = groundtruth.gt_buffers(mis_plain, held, groundtruth.MaterialAtlas(maps["basecolor"], maps["roughness"], maps["metallic"]))
    s = coverage.shape[0]
    ij = np.clip((held_g.uv * s).astype(int), 0, s - 1)
    seen = held_g.mask & coverage[ij[..., 1], ij[..., 0]]
    out = []
    for k in ("basecolor", "roughness", "metallic"):
        a, b = got[k][seen], held_gt[k][seen]
        if k == "basecolor":
            a, b = linear_to_srgb(a), linear_to_srgb(b)
        out.append(float(10 * np.log10(1 / max(np.mean((a - b) ** 2), 1e-12))))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--res", type=int, default=768)
    ap.add_argument("--size", type=int, default=2048)
    ap.add_argument("--no-meshlab", action="store_true")
    args = ap.parse_args()
    backend.mitsuba()
    sc = unwrap(SCENES["bedroom"](0))[0]
    asg = assign("white marble floor, walnut furniture, golden vase", list(zip(sc.part_names, sc.part_categories)))
    fns = {i + 1: (lambda p, n, a=asg[name]: get(a.material).evaluate(p, n, 0, a.tint, a.scale))
           for i, name in enumerate(sc.part_names)}
    t = time.perf_counter()
    texels = rasterize(sc, args.size)
    t_rast = time.perf_counter() - t
    raw = groundtruth.bake_materials(texels, fns)
    gt = groundtruth.MaterialAtlas(*(push_pull(x, texels.inside) for x in (raw.basecolor, raw.roughness, raw.metallic)))
    mis = mitsuba_scene.scene(sc, mitsuba_scene.principled_bsdf(gt.basecolor, gt.roughness, gt.metallic))
    first = sc.first_view.with_size(args.res, args.res)
    views = []
    for c in paper_schedule(first, sc.target):
        g = render_gbuffers(mis, sc, c)
        views.append((c, g.depth, {**groundtruth.gt_buffers(mis, c, gt), "normal": g.normal, "part": g.part}))
    held = _orbit(first, np.asarray(sc.target), 12.0, 8.0, "held")
    held_g, held_gt = render_gbuffers(mis, sc, held), groundtruth.gt_buffers(mis, held, gt)
    plain = mitsuba_scene.scene(sc)
    area = texel_area(sc, texels)
    bake(texels, views[:1], BlendConfig(), area)  # JIT warm-up
    t = time.perf_counter()
    res = bake(texels, views, BlendConfig(), area)
    t_bake = time.perf_counter() - t
    rows = [("drjit", t_bake, psnr(plain, held, held_g, held_gt, res.maps, res.coverage))]
    if not args.no_meshlab and importlib.util.find_spec("pymeshlab") is not None:
        from mi_pipeline.atlas.meshlab import bake_meshlab

        t = time.perf_counter()
        maps, t_filter = bake_meshlab(sc, views, args.size)
        t_ml = time.perf_counter() - t
        rows.append((f"meshlab (filter {t_filter:.2f} s)", t_ml, psnr(plain, held, held_g, held_gt, maps, res.coverage)))
    print(f"bedroom, {len(sc.faces)} triangles, 5 views {args.res}^2 -> {args.size}^2 atlas; "
          f"rasterize {t_rast:.2f} s; unseen {res.unseen_fraction:.1%} of the area")
    print(f"{'backend':28s} {'seconds':>8s} {'ratio':>6s} {'PSNR bc':>8s} {'rough':>7s} {'metal':>7s}")
    for name, secs, (pb, pr, pm) in rows:
        print(f"{name:28s} {secs:8.2f} {secs / rows[0][1]:6.2f} {pb:8.2f} {pr:7.2f} {pm:7.2f}")


if __name__ == "__main__":
    main()
