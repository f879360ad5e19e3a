"""Where a predictor's error is: a dataset split broken down per material class, part category and lighting.

Usage: PYTHONPATH=. python bench/diagnose.py --data DIR [--split test] [--predictors unet-rgb baseline]
       [--weights-dir DIR]

For each predictor, over the covered pixels of every view of the split (pixels pooled, so
large parts weigh more): roughness and metallic PSNR, the GT and predicted mean roughness
and the predicted roughness's spread (a model that collapses to the mean has a spread near
0), and basecolor PSNR (sRGB, each view scale-invariant as in the paper's metric), per
group: material class (metal / dielectric x glossy / rough, from parts.json: glossy = the
material's roughness range tops out at 0.45), part category and lighting preset, and over all
covered pixels (the split's roughness level, to hold against a run's: bench/partrough.py). Then the
confusion of metal / not metal at 0.5 per pixel, with precision, recall and F1, and the
per-view metallic PSNR of the metric tables split into the views with and without GT metal
(a view without metal scores by how close to 0 the prediction stays, up to the 58.92-dB cap
for a map of zeros, so a few such views move the mean). Then the mean per-view metallic PSNR
with a dead zone: predicted values below tau set to 0, the rest kept (the calibration's
candidate curves, svbrdf/calibration.py). Last, per lighting preset, the basecolor's colour
cast: each view's predicted mean over its covered pixels divided by the GT mean, per channel,
averaged over views, with its red / blue ratio. The scale-invariant metric does not see a cast
(it rescales each channel); relit frames do.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from mi_pipeline.dataset.torch_dataset import SVBRDFDataset
from mi_pipeline.evaluate.metrics import QUANTIZATION_MSE, metal_confusion, precision_recall_f1, psnr, scale_invariant
from mi_pipeline.io.images import linear_to_srgb
from mi_pipeline.registry import PREDICTORS
from mi_pipeline.svbrdf.calibration import DEAD_ZONES, dead_zone
from mi_pipeline.svbrdf.predictors import get_predictor


def part_table(root: Path, scene_id: str) -> dict[int, dict]:
    """part id -> parts.json entry of one scene."""
    return {p["id"]: p for p in json.loads((root / scene_id / "parts.json").read_text())["parts"]}


def material_class(part: dict) -> str:
    """metal / dielectric, glossy / rough, of a parts.json entry."""
    return f"{'metal' if part['metallic'] >= 0.5 else 'dielectric'} {'glossy' if part['roughness_range'][1] <= 0.45 else 'rough'}"


def metric_maps(pred: dict, gt: dict, mask: np.ndarray) -> tuple[dict, dict]:
    """(scored, truth): predicted and GT maps as the per-view metric compares them, (H, W)
    roughness and metallic, (H, W, 3) sRGB basecolor, the prediction's scale-invariant over ``mask``."""
    shape = mask.shape
    scored = {k: np.asarray(pred[k], np.float32).reshape(shape) for k in ("roughness", "metallic")}
    truth = {k: np.asarray(gt[k], np.float32).reshape(shape) for k in ("roughness", "metallic")}
    scored["basecolor"] = linear_to_srgb(scale_invariant(pred["basecolor"], gt["basecolor"], mask))
    truth["basecolor"] = linear_to_srgb(gt["basecolor"])
    return scored, truth


class Groups:
    """Per-group pooled squared errors and sums over pixels."""

    def __init__(self) -> None:
        self.acc: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))

    def add(self, group: str, sel: np.ndarray, pred: dict, gt: dict) -> None:
        n = int(sel.sum())
        if n == 0:
            return
        a = self.acc[group]
        a["n"] += n
        for k in ("roughness", "metallic"):
            a[f"se_{k}"] += float(((pred[k][sel] - gt[k][sel]) ** 2).sum())
        a["se_basecolor"] += float(((pred["basecolor"][sel] - gt["basecolor"][sel]) ** 2).mean(axis=-1).sum())
        a["gt_r"] += float(gt["roughness"][sel].sum())
        a["pred_r"] += float(pred["roughness"][sel].sum())
        a["pred_r2"] += float((pred["roughness"][sel] ** 2).sum())

    def rows(self) -> list[tuple]:
        out = []
        for g, a in sorted(self.acc.items()):
            n = a["n"]
            # The MSE floored at 8-bit quantization noise, as the per-view PSNR is (at most PSNR_MAX_DB).
            ps = {k: 10 * np.log10(1.0 / max(a[f"se_{k}"] / n, QUANTIZATION_MSE)) for k in ("basecolor", "roughness", "metallic")}
            mean_p = a["pred_r"] / n
            spread = np.sqrt(max(a["pred_r2"] / n - mean_p**2, 0.0))
            out.append((g, n, ps["basecolor"], ps["roughness"], ps["metallic"], a["gt_r"] / n, mean_p, spread))
        return out


def diagnose(data: Path, split: str, name: str, weights: str | None
             ) -> tuple[dict[str, Groups], np.ndarray, dict[bool, list[float]], dict[float, list[float]],
                        dict[str, list[np.ndarray]]]:
    """Groups by material class / category / lighting (and all covered pixels), the 2x2 metal
    confusion [[TN, FP], [FN, TP]] (pixels), the per-view metallic PSNRs of the views with (True)
    and without (False) GT metal, per dead zone tau of ``DEAD_ZONES`` every view's metallic PSNR
    with values below tau set to 0, and per lighting preset every view's (3,) predicted / GT mean
    linear basecolor."""
    ds = SVBRDFDataset(data, split=split)
    lighting = {s["id"]: s["lighting"] for s in ds.scenes}
    predictor = get_predictor(name, weights=weights)
    groups = {"material class": Groups(), "part category": Groups(), "lighting": Groups(), "all": Groups()}
    confusion = np.zeros((2, 2), np.int64)
    tables: dict[str, dict] = {}
    per_view: dict[bool, list[float]] = {True: [], False: []}
    zones: dict[float, list[float]] = {tau: [] for tau in DEAD_ZONES}
    casts: dict[str, list[np.ndarray]] = defaultdict(list)
    for i, (sid, _) in enumerate(ds.samples):
        view = ds.view(i)
        mask, gt = view.mask, view.gt
        pred = predictor.predict(view)
        scored, truth = metric_maps(pred, gt, mask)
        parts = tables.setdefault(sid, part_table(data, sid))
        part = ds.raw(i)["part"].astype(int)
        for pid, info in parts.items():
            sel = mask & (part == pid)
            groups["material class"].add(material_class(info), sel, scored, truth)
            groups["part category"].add(info["category"], sel, scored, truth)
        groups["lighting"].add(lighting[sid], mask, scored, truth)
        groups["all"].add("covered pixels", mask, scored, truth)
        casts[lighting[sid]].append(pred["basecolor"][mask].mean(axis=0) / np.maximum(gt["basecolor"][mask].mean(axis=0), 1e-6))
        per_view[bool((truth["metallic"][mask] >= 0.5).any())].append(psnr(scored["metallic"], truth["metallic"], mask))
        metal = scored["metallic"]
        for tau, scores in zones.items():
            scores.append(psnr(dead_zone(tau)(metal), truth["metallic"], mask))
        confusion += metal_confusion(metal, truth["metallic"], mask)
    return groups, confusion, per_view, zones, dict(casts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--split", default="test")
    ap.add_argument("--predictors", nargs="+", default=["unet-rgb", "baseline"])
    ap.add_argument("--weights-dir", help="folder holding the predictors' weights files (default: shipped weights)")
    a = ap.parse_args()
    for name in a.predictors:
        default = PREDICTORS.get(name).weights
        weights = str(Path(a.weights_dir) / default) if a.weights_dir and default else None
        groups, c, per_view, zones, casts = diagnose(a.data, a.split, name, weights)
        print(f"\n### {name} on the {a.split} split of {a.data}\n")
        print("| group | pixels | basecolor dB | roughness dB | metallic dB | GT roughness mean | predicted mean | predicted spread |")
        print("|---|---|---|---|---|---|---|---|")
        for title, g in groups.items():
            for row in g.rows():
                print(f"| {title}: {row[0]} | {int(row[1])} | {row[2]:.2f} | {row[3]:.2f} | {row[4]:.2f} | {row[5]:.3f} | "
                      f"{row[6]:.3f} | {row[7]:.3f} |")
        tn, fp, fn, tp = c.ravel()
        precision, recall, f1 = precision_recall_f1(c)
        print(f"\nmetal at 0.5 (pixels): TN {tn}, FP {fp}, FN {fn}, TP {tp}; "
              f"precision {precision:.3f}, recall {recall:.3f}, F1 {f1:.3f}")
        print("per-view metallic PSNR: " + "; ".join(
            f"{len(v)} views {'with' if has else 'without'} metal {np.mean(v):.2f} dB"
            for has, v in per_view.items() if v))
        print("metallic with values below tau set to 0, mean per-view PSNR: "
              + "; ".join(f"tau {tau} {np.mean(v):.2f} dB" for tau, v in zones.items()))
        print("basecolor colour cast, predicted / GT mean per channel (R G B, red / blue): " + "; ".join(
            f"{light} {' '.join(f'{x:.2f}' for x in np.mean(r, axis=0))}, {np.mean([x[0] / x[2] for x in r]):.2f}"
            for light, r in sorted(casts.items())))


if __name__ == "__main__":
    main()
