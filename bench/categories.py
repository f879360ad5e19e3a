"""What a run's predictor says per part category (or per part): accuracy, GT and predicted mean roughness.

Usage: PYTHONPATH=. .venv/bin/python bench/categories.py RUN [RUN ...] [--by part]

For each run (a run directory with predicted maps and GT buffers in ``views/NN/``, e.g. the
runs ``bench/heldout.py --out DIR`` or ``scripts/train_default.sh``'s gate leave behind), the
pixels of every view are pooled per part category (``scene/parts.json``), or per part with
``--by part``, and scored as
``bench/diagnose.py`` scores a dataset split's groups (its ``Groups``): pixels, basecolor
(scale-invariant, sRGB), roughness and metallic PSNR, the GT and predicted mean roughness and
the predicted spread. A predictor that answers with its training set's prior shows it here as
a category mean far from the GT one.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from diagnose import Groups, metric_maps
from mi_pipeline.io.images import read_png
from mi_pipeline.io.views import read_gt, read_maps

PARTS_JSON_KEY = {"category": "category", "part": "name"}  # what --by groups by, as parts.json names it


def category_groups(run: Path, by: str = "category") -> Groups:
    """The run's covered pixels of every view, grouped by part category (``by`` "category") or part ("name")."""
    parts = {p["id"]: p[by] for p in json.loads((run / "scene" / "parts.json").read_text())["parts"]}
    groups = Groups()
    for d in sorted(d for d in (run / "views").iterdir() if d.is_dir()):
        gt, pred = read_gt(d), read_maps(d)
        if gt is None:
            raise SystemExit(f"{d}: no GT buffers (a run of the render generator has them)")
        part = read_png(d / "part.png", as_float=False).astype(np.int64)
        scored, truth = metric_maps(pred, gt, part > 0)
        for pid, cat in parts.items():
            groups.add(cat, part == pid, scored, truth)
    return groups


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--by", choices=("category", "part"), default="category")
    args = ap.parse_args()
    for run in args.runs:
        print(f"\n### {run}\n")
        print(f"| {args.by} | pixels | basecolor dB | roughness dB | metallic dB | GT roughness mean | predicted mean | predicted spread |")
        print("|---|---|---|---|---|---|---|---|")
        for row in sorted(category_groups(run, PARTS_JSON_KEY[args.by]).rows(), key=lambda r: -r[1]):
            print(f"| {row[0]} | {int(row[1])} | {row[2]:.2f} | {row[3]:.2f} | {row[4]:.2f} | {row[5]:.2f} | "
                  f"{row[6]:.2f} | {row[7]:.2f} |")


if __name__ == "__main__":
    main()
