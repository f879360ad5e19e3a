"""What the refinement's per-part search does to each part's roughness level, from the GT atlas and from the baked one.

Usage: PYTHONPATH=. .venv/bin/python bench/refine_search.py RUN [RUN ...] [--z 0 3] [--size 192] [--spp 4]

RUN: a baked run of the `render` generator (its lights are known), e.g. the runs `bench/heldout.py --out
DIR` keeps. For each noise threshold z (`SEARCH_Z`; 0 is the margin alone) and each start, the GT atlas
and the baked one, the search runs once on the run's views under their recorded lights (no gradient step
moves the maps: one step of a learning rate of 1e-9 follows it). Per row: the seen parts, how many the
search moved, how many of those it moved closer to their GT mean roughness, and the mean absolute error of
the seen parts' mean roughness against GT before and after (each part weighted by its seen texels). From
the GT atlas every move is a wrong one.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mi_pipeline.atlas.rasterize import rasterize
from mi_pipeline.configs import RefineConfig
from mi_pipeline.io.images import read_png
from mi_pipeline.io.rundir import RunDir
from mi_pipeline.io.scene_files import read_scene
from mi_pipeline.io.views import read_maps
from mi_pipeline.refine import optimize
from mi_pipeline.refine.stage import fit_views, known_emitters
from mi_pipeline.render.groundtruth import MaterialAtlas
from mi_pipeline.scene.parts import part_mean


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--z", nargs="+", type=float, default=[0.0, optimize.SEARCH_Z], help="noise thresholds to try")
    ap.add_argument("--size", type=int, default=RefineConfig().size, help="longer side of the views the search renders")
    ap.add_argument("--spp", type=int, default=RefineConfig().spp, help="samples per pixel of each render")
    args = ap.parse_args()
    print("| run | z | start | seen parts | moved | moved closer | roughness level error before | after |")
    print("|---|---|---|---|---|---|---|---|")
    for root in args.runs:
        run = RunDir(root)
        scene = read_scene(run.scene_dir)
        emitters = known_emitters(run, scene)
        if emitters is None:
            raise SystemExit(f"refine_search: {root} recorded no lighting (not a render-generator run)")
        views = fit_views(run, args.size)
        seen = read_png(run.root / "atlas" / "coverage.png") > 0.5
        gt = read_maps(run.root / "gt")
        part = rasterize(scene, gt["roughness"].shape[0]).part
        ids = np.array([p for p in np.unique(part[seen]) if p > 0])
        n_parts = int(part.max()) + 1
        weight = np.bincount(part[seen], minlength=n_parts)[ids].astype(float)
        truth = part_mean(gt["roughness"], part, seen, n_parts)[ids]
        for z in args.z:
            for start in ("gt", "atlas"):
                m = read_maps(run.root / start)
                atlas = MaterialAtlas(m["basecolor"], m["roughness"], m["metallic"])
                fit = optimize.fit_atlas(scene, atlas, seen, part, views, emitters, iters=1, spp=args.spp, lr=1e-9,
                                         max_depth=RefineConfig().max_depth, search_z=z)
                before, after = (part_mean(a.roughness, part, seen, n_parts)[ids]
                                 for a in (atlas, fit.atlas))
                moved = np.abs(after - before) > 1e-3
                closer = moved & (np.abs(after - truth) < np.abs(before - truth))
                err = [float(np.average(np.abs(x - truth), weights=weight)) for x in (before, after)]
                print(f"| {root.name} | {z:g} | {start} | {len(ids)} | {moved.sum()} | {closer.sum()} "
                      f"| {err[0]:.3f} | {err[1]:.3f} |", flush=True)


if __name__ == "__main__":
    main()
