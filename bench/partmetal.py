"""The part metal head's calls on runs: its probability per part and view, and the pixel-weighted
mean over each run's views (what one decision per part per run would see), beside the GT.

Usage: PYTHONPATH=. .venv/bin/python bench/partmetal.py RUN [RUN ...] --weights FILE [--min 0.4]
FILE: unet-rgb weights that carry a head (`mi-pipeline calibrate`). Prints the parts that are metal
in the GT or that some view gives at least ``--min``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mi_pipeline.io.cameras import read_cameras_file
from mi_pipeline.io.rundir import RunDir
from mi_pipeline.io.scene_files import read_scene
from mi_pipeline.svbrdf.partmetal import metal_inputs, part_features, part_is_metal
from mi_pipeline.svbrdf.predictors import UNetPredictor
from mi_pipeline.svbrdf.stage import read_view_input


def run_calls(run: RunDir, predictor: UNetPredictor) -> dict[str, dict]:
    """Part name -> {"p": per-view probabilities, "n": per-view pixels, "metal": GT majority metal}."""
    scene = read_scene(run.scene_dir)
    names, categories = scene.part_names, tuple(scene.part_categories)
    out: dict[str, dict] = {}
    for cam in read_cameras_file(run.cameras_path):
        view = read_view_input(run, cam, ("gt",), categories)
        ids, features, counts = part_features(view.rgb, view.normals, view.parts, predictor.raw(view))
        metal = part_is_metal(view.gt["metallic"], view.parts, ids)
        probability = predictor.part_metal.probability(metal_inputs(features, ids, categories))
        for pid, p, n, m in zip(ids, probability, counts, metal):
            row = out.setdefault(names[pid - 1], {"p": [], "n": [], "metal": bool(m)})
            row["p"].append(float(p))
            row["n"].append(int(n))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--weights", required=True, type=Path)
    ap.add_argument("--min", type=float, default=0.4, help="list parts some view gives at least this")
    args = ap.parse_args()
    predictor = UNetPredictor("unet-rgb", args.weights)
    if predictor.part_metal is None:
        raise SystemExit(f"{args.weights}: these weights carry no part metal head (mi-pipeline calibrate fits one)")
    print(f"threshold {predictor.part_metal.threshold}")
    print("| run | part | GT metal | per view | run mean |\n|---|---|---|---|---|")
    for root in args.runs:
        for name, row in run_calls(RunDir(root), predictor).items():
            if row["metal"] or max(row["p"]) >= args.min:
                mean = float(np.average(row["p"], weights=row["n"]))
                views = " ".join(f"{p:.2f}" for p in row["p"])
                print(f"| {root.name} | {name} | {'yes' if row['metal'] else 'no'} | {views} | {mean:.2f} |")


if __name__ == "__main__":
    main()
