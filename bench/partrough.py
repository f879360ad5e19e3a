"""Where a run's roughness error is: per part, and against what one value per part could reach.

Usage: PYTHONPATH=. .venv/bin/python bench/partrough.py RUN [RUN ...] [--parts] [--min-share 0.01]

RUN: a run with GT whose predict stage ran (e.g. the runs `bench/heldout.py --out DIR` keeps). Over
the covered pixels of its views (pooled, so large parts weigh more) it prints the GT and predicted
mean roughness, the GT's share of glossy (below 0.4) and matte (above 0.8) pixels, and the mean
per-view roughness PSNR of four maps: the prediction; the prediction with each part of a view set
to its mean (what pooling alone would give); the GT with each part set to its mean (the ceiling of
one value per part and view); the prediction shifted by the view's GT-minus-predicted mean (what
the right overall level alone would give). `--parts` adds each part's share of the pixels, GT and
predicted mean and share of the squared error.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mi_pipeline.evaluate.metrics import psnr
from mi_pipeline.io.rundir import RunDir
from mi_pipeline.io.scene_files import read_scene
from mi_pipeline.io.views import read_gbuffers, read_gt, read_maps

GLOSSY, MATTE = 0.4, 0.8  # GT roughness below / above which a pixel counts as glossy / matte


def part_means(values: np.ndarray, parts: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(H, W) float32: each covered pixel of (H, W) ``values`` replaced by the mean over its part's covered pixels."""
    ids = np.where(mask, parts, 0).ravel()
    sums = np.bincount(ids, values.ravel().astype(np.float64))
    counts = np.maximum(np.bincount(ids), 1)
    return np.where(mask, (sums / counts)[ids].reshape(values.shape), values).astype(np.float32)


def run_rows(run: RunDir) -> tuple[dict[str, float], list[tuple[str, int, float, float, float]]]:
    """The run's summary {name: value} and per part (name, pixels, GT mean, predicted mean, squared error)."""
    names = read_scene(run.scene_dir).part_names
    n_parts = len(names) + 1
    pixels, gt_sum, pred_sum, se = (np.zeros(n_parts) for _ in range(4))
    glossy = matte = 0
    psnrs: dict[str, list[float]] = {k: [] for k in ("predicted", "predicted part means", "GT part means",
                                                      "predicted + view bias")}
    for name in run.view_names():
        folder = run.view_dir(name)
        g, gt = read_gbuffers(folder), read_gt(folder)
        if gt is None:
            raise SystemExit(f"{run.root}: view {name} has no GT (run the render generator)")
        m, truth, pred = g.mask, gt["roughness"], read_maps(folder)["roughness"]
        ids = g.part[m]
        pixels += np.bincount(ids, minlength=n_parts)
        gt_sum += np.bincount(ids, truth[m], n_parts)
        pred_sum += np.bincount(ids, pred[m], n_parts)
        se += np.bincount(ids, (pred[m] - truth[m]) ** 2, n_parts)
        glossy, matte = glossy + int((truth[m] < GLOSSY).sum()), matte + int((truth[m] > MATTE).sum())
        bias = float(truth[m].mean() - pred[m].mean())
        for key, value in (("predicted", pred), ("predicted part means", part_means(pred, g.part, m)),
                           ("GT part means", part_means(truth, g.part, m)),
                           ("predicted + view bias", np.clip(pred + bias, 0.0, 1.0))):
            psnrs[key].append(psnr(value, truth, m))
    total = pixels.sum()
    summary = {"GT mean": gt_sum.sum() / total, "predicted mean": pred_sum.sum() / total,
               "GT glossy share": glossy / total, "GT matte share": matte / total,
               **{k: float(np.mean(v)) for k, v in psnrs.items()}}
    parts = [(names[i - 1], int(pixels[i]), gt_sum[i] / pixels[i], pred_sum[i] / pixels[i], se[i])
             for i in range(1, n_parts) if pixels[i] > 0]
    return summary, parts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--parts", action="store_true", help="also print every part's row")
    ap.add_argument("--min-share", type=float, default=0.01, help="parts with a smaller share of the pixels are left out")
    args = ap.parse_args()
    rows = {root: run_rows(RunDir(root)) for root in args.runs}
    keys = list(next(iter(rows.values()))[0])
    print("| run | " + " | ".join(keys) + " |\n|---|" + "---|" * len(keys))
    for root, (summary, _) in rows.items():
        print(f"| {root.name} | " + " | ".join(f"{v:.2f}" for v in summary.values()) + " |")
    if args.parts:
        print("\n| run | part | share of pixels | GT mean | predicted mean | share of squared error |\n|---|---|---|---|---|---|")
        for root, (_, parts) in rows.items():
            total, se = sum(p[1] for p in parts), sum(p[4] for p in parts)
            for name, n, gt, pred, e in sorted(parts, key=lambda p: -p[1]):
                if n / total >= args.min_share:
                    print(f"| {root.name} | {name} | {n / total:.2f} | {gt:.2f} | {pred:.2f} | {e / se:.2f} |")


if __name__ == "__main__":
    main()
