"""The ``evaluate`` stage: per-view map accuracy, atlas accuracy and flicker, relit error -> RUN/metrics.json."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mi_pipeline.camera import Camera
from mi_pipeline.evaluate.flicker import FlickerAccumulator, FlickerResult, plot_curves
from mi_pipeline.evaluate.metrics import flip, map_metrics, psnr
from mi_pipeline.io.images import read_png
from mi_pipeline.io.rundir import RunDir
from mi_pipeline.io.views import MAPS, read_gbuffers, read_gt, read_maps

if TYPE_CHECKING:
    from mi_pipeline.render.groundtruth import TextureSampler


def _mean(rows: list[dict], key: str, metric: str) -> float | None:
    vals = [r[key][metric] for r in rows if r[key][metric] is not None and np.isfinite(r[key][metric])]
    return float(np.mean(vals)) if vals else None


def _finite_mean(values: list[float]) -> float | None:
    """Mean of the finite values (a PSNR of identical frames is inf), None when there are none."""
    vals = [float(v) for v in values if np.isfinite(v)]
    return float(np.mean(vals)) if vals else None


def run_evaluate(run_root: str | Path, flicker_frames: int = 100, flicker_res: int = 256) -> dict:
    """Compute and write RUN/metrics.json (and RUN/flicker.png once the atlas exists); returns it.

    Needs the predict stage and GT buffers. ``flicker_frames`` / ``flicker_res``: the
    fly-through of :func:`atlas_flicker`.
    """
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
    flicker_result = None
    if (run.root / "atlas" / "basecolor.png").is_file():
        atlas = load_atlas_scene(run)
        if "gt" in atlas.names:
            out["atlas"] = atlas_metrics(atlas)
        flicker_result = atlas_flicker(atlas, flicker_frames, flicker_res)
        out["flicker"] = {name: {k: {"mean": v["mean"], "sum": v["sum"]} for k, v in r.per_map.items()}
                          for name, r in flicker_result.items()}
    relit = run.root / "relit"
    if relit.is_dir() and (relit / "gt_light_000.png").is_file():
        scores = []
        for f in sorted(relit.glob("light_*.png")) + sorted(relit.glob("envmap_*.png")):
            a, b = read_png(f), read_png(relit / f"gt_{f.name}")
            scores.append((psnr(a, b), flip(b, a)[1]))
        out["relit"] = {"psnr": _finite_mean([s[0] for s in scores]), "flip": _finite_mean([s[1] for s in scores])}
    with run.stage("evaluate", "") as tmp:
        (tmp / "metrics.json").write_text(json.dumps(out, indent=2, default=float))
        if flicker_result is not None:
            curves = {f"{name} {k}": v["per_frame"] for name, r in flicker_result.items() for k, v in r.per_map.items()}
            plot_curves(curves, tmp / "flicker.png", f"flicker along a {flicker_frames}-frame fly-through (FLIP, warped t -> t+1)")
    return out


@dataclass
class AtlasScene:
    """What the atlas-level measurements share, loaded once per evaluation.

    Attributes:
        scene: the run's UV-mapped scene.
        first: the run's first camera.
        geometry: its Mitsuba scene (mesh only).
        names: the atlases present: "atlas" (baked), then "gt" where the run has one.
        lookup: a sampler of every atlas map as "NAME/MAP", plus "coverage" (baked texels some view saw).
    """

    scene: Any
    first: Camera
    geometry: Any
    names: list[str]
    lookup: TextureSampler


def load_atlas_scene(run: RunDir) -> AtlasScene:
    """The run's scene, first camera, geometry and atlas textures (baked, GT where present)."""
    from mi_pipeline.io.scene_files import read_scene
    from mi_pipeline.render import mitsuba_scene
    from mi_pipeline.render.groundtruth import TextureSampler
    from mi_pipeline.render.stage import read_cameras_file

    scene = read_scene(run.scene_dir)
    geometry = mitsuba_scene.scene(scene)
    names = ["atlas"] + (["gt"] if (run.root / "gt" / "basecolor.png").is_file() else [])
    textures = {"coverage": (read_png(run.root / "atlas" / "coverage.png").astype(np.float32), False)}
    for name in names:
        maps = read_maps(run.root / name)
        textures.update({f"{name}/{k}": (maps[k], k == "basecolor") for k in MAPS})
    return AtlasScene(scene, read_cameras_file(run.cameras_path)[0], geometry, names, TextureSampler(geometry, textures))


def atlas_flicker(atlas: AtlasScene, n_frames: int = 100, res: int = 256, supersample: int = 4) -> dict[str, FlickerResult]:
    """Flicker of the baked atlas re-rendered along a fly-through (kept in free space) from the run's first view.

    Returns {"atlas": result} plus {"gt": result} where the run has a GT atlas: the same
    path over the GT maps, i.e. what the measurement itself scores on a consistent asset
    (its resampling floor). Frames are ``res`` x ``res`` atlas lookups, anti-aliased from
    ``supersample`` x ``supersample`` samples per pixel (:func:`~mi_pipeline.render.film.gaussian_film`).
    """
    from mi_pipeline.camera import fly_through
    from mi_pipeline.render.freespace import FreeSpace
    from mi_pipeline.render.gbuffers import render_gbuffers

    accumulators = {name: FlickerAccumulator() for name in atlas.names}
    maps = [f"{name}/{k}" for name in atlas.names for k in MAPS]
    free = FreeSpace(atlas.scene, atlas.geometry).free
    for cam in fly_through(atlas.first.with_size(res, res), atlas.scene.target, n_frames, free=free):
        depth = render_gbuffers(atlas.geometry, atlas.scene, cam).depth
        frame = atlas.lookup(cam, supersample, maps)
        for name, acc in accumulators.items():
            acc.add({k: frame[f"{name}/{k}"] for k in MAPS}, cam, depth)
    return {name: acc.result() for name, acc in accumulators.items()}


def atlas_metrics(atlas: AtlasScene, n_views: int = 4) -> dict:
    """Baked atlas vs GT atlas, looked up from ``n_views`` novel turntable cameras.

    Only pixels whose surface some generation view saw (atlas coverage) count.
    """
    from mi_pipeline.render.freespace import FreeSpace
    from mi_pipeline.render.relight import turntable

    first = atlas.first
    rows = []
    space = FreeSpace(atlas.scene, atlas.geometry)
    free = space.free if space.is_room else None
    for cam in turntable(first, atlas.scene.target, n_views, 60.0, first.width, first.height, free):
        s = atlas.lookup(cam)
        seen = s["coverage"] > 0.5
        if seen.sum() > 16:
            rows.append(map_metrics({k: s[f"atlas/{k}"] for k in MAPS}, {k: s[f"gt/{k}"] for k in MAPS}, seen))
    return {k: {m: _mean(rows, k, m) for m in ("psnr", "ssim", "lpips")} for k in MAPS}


def format_table(metrics: dict) -> str:
    """A plain-text table of the mean metrics."""
    def cell(x: float | None, digits: int) -> str:
        return "n/a" if x is None else f"{x:.{digits}f}"

    lines = [f"{'map':10s} {'PSNR':>8s} {'SSIM':>8s} {'LPIPS':>8s}"]
    for k, v in metrics["mean"].items():
        lines.append(f"{k:10s} {cell(v['psnr'], 2):>8s} {cell(v['ssim'], 3):>8s} {cell(v['lpips'], 3):>8s}")
    if "atlas" in metrics:
        a = metrics["atlas"]
        lines.append("atlas (novel views): " + ", ".join(f"{k} {a[k]['psnr']:.2f} dB" for k in MAPS if a[k]["psnr"] is not None))
    for name, maps in metrics.get("flicker", {}).items():
        lines.append(f"flicker of the {name} along a fly-through (mean FLIP): "
                     + ", ".join(f"{k} {v['mean']:.4f}" for k, v in maps.items()))
    if "relit" in metrics:
        lines.append(f"relit: PSNR {cell(metrics['relit']['psnr'], 2)} dB, FLIP {cell(metrics['relit']['flip'], 4)}")
    return "\n".join(lines)
