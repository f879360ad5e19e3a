"""Where a run's roughness error is: against what one value per part, or the right level, would reach.

Usage: PYTHONPATH=. .venv/bin/python bench/partrough.py RUN [RUN ...]

RUN: a run with GT whose predict stage ran (e.g. the runs `bench/heldout.py --out DIR` keeps). Over
the covered pixels of its views (pooled, so large parts weigh more) it prints the GT and predicted
mean roughness and the GT's share of glossy (below 0.4) and matte (above 0.8) pixels, then the mean
per-view roughness PSNR of four maps: the prediction; the prediction with each part of a view set
to its mean (what pooling alone would give); the GT with each part set to its mean (the ceiling of
one value per part and view); the prediction shifted by the view's GT-minus-predicted mean (what
the right overall level alone would give). `bench/categories.py RUN --by part` lists the parts.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mi_pipeline.evaluate.metrics import psnr
from mi_pipeline.io.rundir import RunDir
from mi_pipeline.io.views import read_gbuffers, read_gt, read_maps
from mi_pipeline.scene.parts import part_mean

GLOSSY, MATTE = 0.4, 0.8  # GT roughness below / above which a pixel counts as glossy / matte


def part_means(values: np.ndarray, parts: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(H, W) float32: each covered pixel of (H, W) ``values`` replaced by the mean over its part's covered pixels."""
    means = part_mean(values.astype(np.float64), parts, mask, int(parts.max()) + 1)
    return np.where(mask, means[parts], values).astype(np.float32)


def run_summary(run: RunDir) -> dict[str, float]:
    """The run's roughness levels and the mean per-view PSNR of the four maps of the module's description."""
    gt_sum = pred_sum = pixels = glossy = matte = 0.0
    psnrs: dict[str, list[float]] = {k: [] for k in ("predicted", "predicted part means", "GT part means",
                                                      "predicted + view bias")}
    for name in run.view_names():
        folder = run.view_dir(name)
        g, gt = read_gbuffers(folder), read_gt(folder)
        if gt is None:
            raise SystemExit(f"{run.root}: view {name} has no GT (a run of the render generator has it)")
        m, truth, pred = g.mask, gt["roughness"], read_maps(folder)["roughness"]
        gt_sum, pred_sum, pixels = gt_sum + float(truth[m].sum()), pred_sum + float(pred[m].sum()), pixels + int(m.sum())
        glossy, matte = glossy + int((truth[m] < GLOSSY).sum()), matte + int((truth[m] > MATTE).sum())
        bias = float(truth[m].mean() - pred[m].mean())
        for key, value in (("predicted", pred), ("predicted part means", part_means(pred, g.part, m)),
                           ("GT part means", part_means(truth, g.part, m)),
                           ("predicted + view bias", np.clip(pred + bias, 0.0, 1.0))):
            psnrs[key].append(psnr(value, truth, m))
    return {"GT mean": gt_sum / pixels, "predicted mean": pred_sum / pixels, "GT glossy share": glossy / pixels,
            "GT matte share": matte / pixels, **{k: float(np.mean(v)) for k, v in psnrs.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    rows = {root: run_summary(RunDir(root)) for root in ap.parse_args().runs}
    keys = list(next(iter(rows.values())))
    print("| run | " + " | ".join(keys) + " |\n|---|" + "---|" * len(keys))
    for root, summary in rows.items():
        print(f"| {root.name} | " + " | ".join(f"{v:.2f}" for v in summary.values()) + " |")


if __name__ == "__main__":
    main()
