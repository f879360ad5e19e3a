"""Accuracy of every predictor on a dataset's held-out test split (the issue's metric table).

Usage: .venv/bin/python bench/test_split.py --data DIR [--split test] [--weights-dir DIR] [--weights NAME=FILE ...]
                                            [--json FILE]
PSNR and SSIM per map on the covered pixels of each view, averaged over views;
basecolor is scale-invariant (prediction scaled by the ratio of GT and predicted
per-channel means) and compared in sRGB, as in the paper. Then the F1 of metal / not metal
(metallic at 0.5) over the covered pixels of all views pooled (bench/diagnose.py gives its
confusion, precision and recall).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from mi_pipeline.dataset.torch_dataset import SVBRDFDataset
from mi_pipeline.evaluate.metrics import map_metrics, metal_confusion, precision_recall_f1
from mi_pipeline.registry import PREDICTORS
from mi_pipeline.svbrdf.predictors import get_predictor

MAPS = ("basecolor", "roughness", "metallic")


def evaluate(data: str, split: str, names: list[str], weights_dir: str | None,
             weights: dict[str, str] | None = None) -> dict[str, dict]:
    """name -> map -> {psnr, ssim} means over the split's views, and name -> "metal F1" (pixels pooled);
    ``weights``: name -> weights file (wins over ``weights_dir``, which holds files named as the registry's
    defaults)."""
    ds = SVBRDFDataset(data, split=split)
    if len(ds) == 0:
        raise SystemExit(f"{data}: the '{split}' split is empty")
    out = {}
    for name in names:
        chosen = (weights or {}).get(name)
        default = PREDICTORS.get(name).weights
        if chosen is None and weights_dir is not None and default is not None:
            chosen = str(Path(weights_dir) / default)
        try:
            p = get_predictor(name, weights=chosen)
        except (FileNotFoundError, ValueError) as e:
            print(f"{name}: unavailable ({e})")
            continue
        rows, confusion = [], np.zeros((2, 2), np.int64)
        for i in range(len(ds)):
            view = ds.view(i)
            pred = p.predict(view)
            rows.append(map_metrics(pred, view.gt, view.mask))
            confusion += metal_confusion(pred["metallic"], view.gt["metallic"], view.mask)
        out[name] = {k: {m: float(np.mean([row[k][m] for row in rows])) for m in ("psnr", "ssim")} for k in MAPS}
        out[name]["metal F1"] = precision_recall_f1(confusion)[2]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="test")
    ap.add_argument("--weights-dir", help="folder holding unet-rgb-lite.safetensors etc. (default: shipped weights)")
    ap.add_argument("--predictors", nargs="+", default=["unet-rgb", "unet-rgb-nogeom", "baseline", "oracle"])
    ap.add_argument("--weights", nargs="+", default=[], metavar="NAME=FILE", help="weights file of a predictor")
    ap.add_argument("--json", type=Path, help="also write the figures there (predictor -> map -> psnr, ssim; \"metal F1\")")
    args = ap.parse_args()
    pairs = dict(w.split("=", 1) for w in args.weights)
    res = evaluate(args.data, args.split, args.predictors, args.weights_dir, pairs)
    n = len(SVBRDFDataset(args.data, split=args.split))
    print(f"{args.split} split of {args.data}: {n} views")
    print("| predictor | " + " | ".join(f"{k} PSNR | {k} SSIM" for k in MAPS) + " | metal F1 |")
    print("|---" * (2 + 2 * len(MAPS)) + "|")
    for name, r in res.items():
        cells = [f"{r[k]['psnr']:.2f} | {r[k]['ssim']:.3f}" for k in MAPS] + [f"{r['metal F1']:.3f}"]
        print(f"| {name} | " + " | ".join(cells) + " |")
    if args.json is not None:
        args.json.write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
