"""What a run's predictor says per part category: GT and predicted mean roughness and metallic.

Usage: PYTHONPATH=. .venv/bin/python bench/categories.py RUN [RUN ...]

For each run (a run directory with predicted maps and GT buffers in ``views/NN/``, e.g. the
runs ``bench/heldout.py --out DIR`` or ``scripts/train_default.sh``'s gate leave behind), the
pixels of every view are pooled per part category (``scene/parts.json``): the table gives
their count, the GT and predicted mean roughness and metallic, and the predicted roughness's
spread within the category. A predictor that answers with its training set's prior shows it
here as a category mean far from the GT one.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from mi_pipeline.io.images import read_png
from mi_pipeline.io.views import read_gt, read_maps


def category_means(run: Path) -> dict[str, dict[str, float]]:
    """category -> pixels, GT / predicted mean roughness and metallic, predicted roughness spread,
    over the covered pixels of the run's views (largest category first)."""
    parts = {p["id"]: p["category"] for p in json.loads((run / "scene" / "parts.json").read_text())["parts"]}
    acc: dict[str, dict[str, list[np.ndarray]]] = defaultdict(lambda: defaultdict(list))
    views = sorted(d for d in (run / "views").iterdir() if d.is_dir())
    for d in views:
        gt, pred = read_gt(d), read_maps(d)
        if gt is None:
            raise SystemExit(f"{d}: no GT buffers (a run of the render generator has them)")
        part = read_png(d / "part.png", as_float=False).astype(np.int64)
        for pid, cat in parts.items():
            sel = part == pid
            if sel.any():
                for k in ("roughness", "metallic"):
                    acc[cat][f"gt_{k}"].append(np.asarray(gt[k], np.float32).reshape(sel.shape)[sel])
                    acc[cat][k].append(np.asarray(pred[k], np.float32).reshape(sel.shape)[sel])
    out = {}
    for cat, a in acc.items():
        v = {k: np.concatenate(x) for k, x in a.items()}
        out[cat] = {"pixels": float(len(v["roughness"])), "spread": float(v["roughness"].std()),
                    **{k: float(x.mean()) for k, x in v.items()}}
    return dict(sorted(out.items(), key=lambda kv: -kv[1]["pixels"]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    for run in ap.parse_args().runs:
        print(f"\n### {run}\n")
        print("| category | pixels | GT roughness | predicted | spread | GT metallic | predicted |")
        print("|---|---|---|---|---|---|---|")
        for cat, m in category_means(run).items():
            print(f"| {cat} | {int(m['pixels'])} | {m['gt_roughness']:.2f} | {m['roughness']:.2f} | {m['spread']:.2f} | "
                  f"{m['gt_metallic']:.2f} | {m['metallic']:.2f} |")


if __name__ == "__main__":
    main()
