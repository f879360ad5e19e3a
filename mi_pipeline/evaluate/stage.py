"""The ``evaluate`` stage: per-view map accuracy and relit error where GT exists -> RUN/metrics.json."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mi_pipeline.evaluate.metrics import flip, map_metrics, psnr
from mi_pipeline.io.images import read_png
from mi_pipeline.io.rundir import RunDir
from mi_pipeline.io.views import MAPS, read_gbuffers, read_gt, read_maps


def _mean(rows: list[dict], key: str, metric: str) -> float | None:
    vals = [r[key][metric] for r in rows if r[key][metric] is not None and np.isfinite(r[key][metric])]
    return float(np.mean(vals)) if vals else None


def run_evaluate(run_root: str | Path) -> dict:
    """Compute and write RUN/metrics.json; returns it. Needs the predict stage and GT buffers."""
    run = RunDir(run_root)
    run.require("predict")
    per_view = {}
    for name in run.view_names():
        d = run.view_dir(name)
        gt = read_gt(d)
        if gt is None:
            continue
        mask = read_gbuffers(d).mask
        per_view[name] = map_metrics(read_maps(d), gt, mask)
    if not per_view:
        raise ValueError(f"{run.root} has no ground truth to evaluate against (use the render generator)")
    rows = list(per_view.values())
    summary = {k: {m: _mean(rows, k, m) for m in ("psnr", "ssim", "lpips")} for k in MAPS}
    out = {"per_view": per_view, "mean": summary, "predictor": run.manifest()["stages"]["predict"]["config"].get("predictor")}
    relit = run.root / "relit"
    if relit.is_dir() and (relit / "gt_light_000.png").is_file():
        scores = []
        for f in sorted(relit.glob("light_*.png")) + sorted(relit.glob("envmap_*.png")):
            a, b = read_png(f), read_png(relit / f"gt_{f.name}")
            scores.append((psnr(a, b), flip(b, a)[1]))
        out["relit"] = {"psnr": float(np.mean([s[0] for s in scores])), "flip": float(np.mean([s[1] for s in scores]))}
    with run.stage("evaluate", "") as tmp:
        (tmp / "metrics.json").write_text(json.dumps(out, indent=2, default=float))
    return out


def format_table(metrics: dict) -> str:
    """A plain-text table of the mean metrics."""
    lines = [f"{'map':10s} {'PSNR':>8s} {'SSIM':>8s} {'LPIPS':>8s}"]
    for k, v in metrics["mean"].items():
        f = lambda x, p: "n/a" if x is None else f"{x:.{p}f}"  # noqa: E731
        lines.append(f"{k:10s} {f(v['psnr'], 2):>8s} {f(v['ssim'], 3):>8s} {f(v['lpips'], 3):>8s}")
    if "relit" in metrics:
        lines.append(f"relit: PSNR {metrics['relit']['psnr']:.2f} dB, FLIP {metrics['relit']['flip']:.4f}")
    return "\n".join(lines)
