"""Scene size benchmark: automatic cameras, unwrap, G-buffers and bake time per mesh size.

Meshes: (a) the shipped bedroom, every triangle split in four until it has at least half
of 50k, 200k and 1M triangles (49k, 198k, 790k); (b) scan-like closed rooms: icospheres of radius 3 m with 1% radial
noise, faces pointing in (82k, 328k, 1.3M triangles; no cameras, so the automatic view
decides they are rooms). Per mesh: cameras (free-space analysis, first view, 5-view
schedule), unwrap (method, texel efficiency), G-buffers of the 5 views, texel
rasterization + bake of the views' normals into the atlas; then the total.

Run: PYTHONPATH=. .venv/bin/python bench/scene_scale.py [--res 512] [--atlas 2048] [--only bedroom|scan] [--sizes 50000 200000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mi_pipeline.atlas.bake import bake
from mi_pipeline.atlas.rasterize import rasterize
from mi_pipeline.camera import paper_schedule
from mi_pipeline.render import mitsuba_scene
from mi_pipeline.render.freespace import FreeSpace, auto_first_view
from mi_pipeline.render.gbuffers import render_gbuffers
from mi_pipeline.scene.mesh import Scene
from mi_pipeline.scene.procedural import bedroom
from mi_pipeline.scene.unwrap import unwrap
from mi_pipeline.scene.uvlayout import texel_efficiency


def subdivided_bedroom(target: int) -> Scene:
    """The bedroom with every triangle split in four (at shared edge midpoints) until it has at least half of ``target`` triangles."""
    s = bedroom(0)
    v, f, part = s.vertices.astype(np.float64), s.faces.astype(np.int64), s.face_part
    while 2 * len(f) < target:
        # One midpoint per edge, shared by the two faces on it, so the mesh stays connected.
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(edges, axis=0, return_inverse=True)
        mid = len(v) + inv.reshape(3, -1)
        v = np.concatenate([v, 0.5 * (v[uniq[:, 0]] + v[uniq[:, 1]])])
        ab, bc, ca = mid
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        f = np.concatenate([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1), np.stack([ca, bc, c], 1), np.stack([ab, bc, ca], 1)])
        part = np.tile(part, 4)
    out = Scene(v, f, part, s.part_names, s.part_categories, name=f"bedroom_{len(f)}")
    out.first_view, out.target = s.first_view, s.target
    return out


def noisy_sphere_room(subdivisions: int, seed: int = 0) -> Scene:
    """A scan-like closed room: an icosphere of radius 3 m (centre 3 m up) with 1% radial noise, faces inward."""
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=subdivisions, radius=3.0)
    rng = np.random.default_rng(seed)
    v = ico.vertices * (1.0 + 0.01 * rng.standard_normal((len(ico.vertices), 1))) + [0.0, 3.0, 0.0]
    return Scene(v, ico.faces[:, ::-1], np.zeros(len(ico.faces), np.int32), ["room"], ["wall"], name=f"scan_{len(ico.faces)}")


def run(scene: Scene, res: int, atlas: int) -> dict:
    """Seconds per step (and the unwrap's method / efficiency) for one mesh."""
    out: dict = {"triangles": len(scene.faces)}
    t0 = time.perf_counter()
    if scene.first_view is None:
        scene.first_view, scene.target, out["kind"] = auto_first_view(scene)
    else:
        out["kind"] = "shipped"
    cams = paper_schedule(scene.first_view.with_size(res, res), scene.target, free=FreeSpace(scene).free)
    out["cameras"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    scene, method = unwrap(scene, resolution=atlas, use_cache=False)
    out["unwrap"] = time.perf_counter() - t0
    out["method"], out["efficiency"] = method, texel_efficiency(scene.uv, scene.faces)
    t0 = time.perf_counter()
    mis = mitsuba_scene.scene(scene)
    gbufs = [render_gbuffers(mis, scene, c) for c in cams]
    out["gbuffers"] = time.perf_counter() - t0
    out["hit"] = float(np.mean([g.mask.mean() for g in gbufs]))
    t0 = time.perf_counter()
    texels = rasterize(scene, atlas)
    views = [(c, g.depth, {"basecolor": 0.5 + 0.5 * g.normal}) for c, g in zip(cams, gbufs)]
    bake(texels, views)
    out["bake"] = time.perf_counter() - t0
    out["total"] = out["cameras"] + out["unwrap"] + out["gbuffers"] + out["bake"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--res", type=int, default=512, help="view size in pixels")
    ap.add_argument("--atlas", type=int, default=2048, help="atlas size in texels")
    ap.add_argument("--only", choices=("bedroom", "scan"), default=None)
    ap.add_argument("--sizes", type=int, nargs="*", default=None, help="bedroom targets (default 50k 200k 1M)")
    ap.add_argument("--subdivisions", type=int, nargs="*", default=[6, 7, 8], help="icosphere levels (82k, 328k, 1.3M)")
    args = ap.parse_args()
    meshes = []
    if args.only in (None, "bedroom"):
        meshes += [lambda n=n: subdivided_bedroom(n) for n in (args.sizes or [50_000, 200_000, 1_000_000])]
    if args.only in (None, "scan"):
        meshes += [lambda k=k: noisy_sphere_room(k) for k in args.subdivisions]
    print(f"views {args.res}², atlas {args.atlas}², 5 views; seconds per step")
    print(f"{'mesh':16s} {'tris':>8s} {'kind':>7s} {'cameras':>8s} {'unwrap':>8s} {'gbuffers':>9s} {'bake':>7s} {'total':>7s}  "
          f"{'hit':>5s}  method (texel efficiency)")
    for make in meshes:
        scene = make()
        r = run(scene, args.res, args.atlas)
        print(f"{scene.name:16s} {r['triangles']:8d} {r['kind']:>7s} {r['cameras']:8.1f} {r['unwrap']:8.1f} {r['gbuffers']:9.1f} "
              f"{r['bake']:7.1f} {r['total']:7.1f}  {r['hit']:5.2f}  {r['method']} ({100 * r['efficiency']:.0f}%)", flush=True)


if __name__ == "__main__":
    main()
