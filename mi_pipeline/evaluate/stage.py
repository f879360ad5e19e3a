"""The ``evaluate`` stage: per-view map accuracy, atlas accuracy and flicker, relit error -> RUN/metrics.json."""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mi_pipeline.camera import Camera, NoFreePath
from mi_pipeline.configs import EvaluateConfig
from mi_pipeline.evaluate.flicker import FlickerAccumulator, FlickerResult, plot_curves
from mi_pipeline.evaluate.metrics import flip, map_metrics, psnr
from mi_pipeline.io.images import read_png
from mi_pipeline.io.rundir import RunDir, hash_inputs
from mi_pipeline.io.views import MAPS, read_gbuffers, read_gt, read_maps

if TYPE_CHECKING:
    from mi_pipeline.render.groundtruth import TextureSampler


def _mean(rows: list[dict], key: str, metric: str) -> float | None:
    """Mean of a metric over rows, None where it was not measured (LPIPS without weights)."""
    vals = [r[key][metric] for r in rows if r[key][metric] is not None]
    return float(np.mean(vals)) if vals else None


def _relit_error(run: RunDir) -> dict:
    """Mean PSNR / FLIP of the relit frames against the GT frames the relight stage wrote."""
    relit = run.root / "relit"
    info = json.loads((relit / "relit.json").read_text())
    names = [f"light_{i:03d}.png" for i in range(info["frames"])] + [f"envmap_{i:03d}.png" for i in range(info["env_frames"])]
    psnrs, flips = [], []
    for name in names:
        a, b = read_png(relit / name), read_png(relit / f"gt_{name}")
        psnrs.append(psnr(a, b))
        flips.append(flip(b, a)[1])
    return {"psnr": float(np.mean(psnrs)), "flip": float(np.mean(flips)), "frames": len(names)}


def run_evaluate(run_root: str | Path, cfg: EvaluateConfig = EvaluateConfig(), force: bool = False) -> dict:
    """Score what the run's current stages produced; write RUN/metrics.json, flicker.png and report.html.

    Needs the predict stage. Per-view accuracy needs the generation's ground truth; the
    atlas (when baked) is scored against the GT atlas and measured for flicker along a
    fly-through; relit frames against the GT frames. A baked atlas or relit frames that are
    stale refuse the evaluation (unless ``force``). Returns the metrics.
    """
    from mi_pipeline.evaluate.report import write_report

    run = RunDir(run_root)
    inputs = {"predict": run.require("predict", force=force)}
    # The report's 3D view shows the exported glb, so a stale export is refused like the rest.
    for stage, needed in (("bake", "atlas/basecolor.png"), ("refine", "refine/basecolor.png"),
                          ("export", "export/scene.glb"), ("relight", "relit/relit.json")):
        if run.stage_info(stage):
            inputs[stage] = run.require(stage, needed, force=force)
    generate = run.stage_info("generate")["config"]
    has_gt = bool(generate.get("has_gt"))
    key = hash_inputs({**dataclasses.asdict(cfg), "inputs": inputs})
    if run.is_current("evaluate", key):
        return json.loads((run.root / "metrics.json").read_text())
    with run.stage("evaluate", key, dataclasses.asdict(cfg), inputs) as tmp:
        t0 = time.perf_counter()
        bake = run.stage_info("bake").get("config", {})
        out: dict[str, Any] = {"scored": {"generator": generate.get("generator"), "prompt": generate.get("prompt"),
                                          "predictor": run.stage_info("predict")["config"].get("predictor"),
                                          "atlas": {k: bake[k] for k in ("backend", "size")} if "bake" in inputs else None,
                                          "has_gt": has_gt}}
        if has_gt:
            per_view = {}
            for name in run.view_names():
                d = run.view_dir(name)
                per_view[name] = map_metrics(read_maps(d), read_gt(d), read_gbuffers(d).mask)
            rows = list(per_view.values())
            out["per_view"] = per_view
            out["mean"] = {k: {m: _mean(rows, k, m) for m in ("psnr", "ssim", "lpips")} for k in MAPS}
        flicker_result = None
        if "bake" in inputs:
            atlas = load_atlas_scene(run, has_gt)
            if has_gt:
                out["atlas"] = atlas_metrics(atlas, cfg.atlas_views)
                if "refine" in atlas.names:
                    out["refined_atlas"] = atlas_metrics(atlas, cfg.atlas_views, "refine")
            if cfg.flicker_frames:
                try:
                    flicker_result = atlas_flicker(atlas, cfg.flicker_frames, cfg.flicker_res)
                except NoFreePath as e:
                    out["flicker_skipped"] = f"flicker not measured: {e}"
                    print(f"evaluate: {out['flicker_skipped']}", file=sys.stderr)
                else:
                    out["flicker"] = {name: {k: {"mean": v["mean"], "sum": v["sum"]} for k, v in r.per_map.items()}
                                      for name, r in flicker_result.items()}
        if "relight" in inputs and json.loads((run.root / "relit" / "relit.json").read_text())["has_gt"]:
            out["relit"] = _relit_error(run)
        (tmp / "metrics.json").write_text(json.dumps(out, indent=2, default=float))
        if flicker_result is not None:
            curves = {f"{name} {k}": v["per_frame"] for name, r in flicker_result.items() for k, v in r.per_map.items()}
            plot_curves(curves, tmp / "flicker.png",
                        f"flicker along a {cfg.flicker_frames}-frame fly-through (FLIP, warped t -> t+1)")
        write_report(run, out, tmp, time.perf_counter() - t0)
    return out


@dataclass
class AtlasScene:
    """What the atlas-level measurements share, loaded once per evaluation.

    Attributes:
        scene: the run's UV-mapped scene.
        first: the run's first camera.
        geometry: its Mitsuba scene (mesh only).
        names: the atlases present: "atlas" (baked), "refine" (refined) where the refine stage
            ran, then "gt" where the run has one.
        lookup: a sampler of every atlas map as "NAME/MAP", plus "coverage" (baked texels some view saw).
        space: the scene's free space (its ray casts are made once, for every camera path).
    """

    scene: Any
    first: Camera
    geometry: Any
    names: list[str]
    lookup: TextureSampler
    space: Any


def load_atlas_scene(run: RunDir, with_gt: bool) -> AtlasScene:
    """The run's scene, first camera, geometry and atlas textures (baked, and GT when ``with_gt``)."""
    from mi_pipeline.io.scene_files import read_scene
    from mi_pipeline.render import mitsuba_scene
    from mi_pipeline.io.cameras import read_cameras_file
    from mi_pipeline.render.freespace import FreeSpace
    from mi_pipeline.render.groundtruth import TextureSampler

    scene = read_scene(run.scene_dir)
    geometry = mitsuba_scene.scene(scene)
    names = ["atlas"] + (["refine"] if run.stage_info("refine") else []) + (["gt"] if with_gt else [])
    textures = {"coverage": (read_png(run.root / "atlas" / "coverage.png").astype(np.float32), False)}
    for name in names:
        maps = read_maps(run.root / name)
        textures.update({f"{name}/{k}": (maps[k], k == "basecolor") for k in MAPS})
    return AtlasScene(scene, read_cameras_file(run.cameras_path)[0], geometry, names, TextureSampler(geometry, textures),
                      FreeSpace(scene, geometry))


def atlas_flicker(atlas: AtlasScene, n_frames: int = 100, res: tuple[int, int] = (256, 256),
                  supersample: int = 4) -> dict[str, FlickerResult]:
    """Flicker of the baked atlas re-rendered along a fly-through (kept in free space) from the run's first view.

    Returns {"atlas": result} plus {"gt": result} where the run has a GT atlas: the same
    path over the GT maps, i.e. what the measurement itself scores on a consistent asset
    (its resampling floor). Frames are ``res`` (W, H) atlas lookups, anti-aliased from
    ``supersample`` x ``supersample`` samples per pixel (:func:`~mi_pipeline.render.film.gaussian_film`).
    """
    from mi_pipeline.camera import fly_through
    from mi_pipeline.render.gbuffers import render_gbuffers

    accumulators = {name: FlickerAccumulator() for name in atlas.names}
    maps = [f"{name}/{k}" for name in atlas.names for k in MAPS]
    free = atlas.space.free_around(atlas.first.origin)
    for cam in fly_through(atlas.first.with_size(*res), atlas.scene.target, n_frames, free=free):
        depth = render_gbuffers(atlas.geometry, atlas.scene, cam).depth
        frame = atlas.lookup(cam, supersample, maps)
        for name, acc in accumulators.items():
            acc.add({k: frame[f"{name}/{k}"] for k in MAPS}, cam, depth)
    return {name: acc.result() for name, acc in accumulators.items()}


def atlas_metrics(atlas: AtlasScene, n_views: int = 4, name: str = "atlas") -> dict:
    """Atlas ``name`` (baked "atlas" or refined "refine") vs the GT atlas, looked up from ``n_views`` novel turntable cameras.

    Only pixels whose surface some generation view saw (atlas coverage) count.
    """
    from mi_pipeline.render.relight import turntable

    first = atlas.first
    rows = []
    free = atlas.space.enclosure_test
    for cam in turntable(first, atlas.scene.target, n_views, 60.0, first.width, first.height, free):
        s = atlas.lookup(cam)
        seen = s["coverage"] > 0.5
        if seen.sum() > 16:
            rows.append(map_metrics({k: s[f"{name}/{k}"] for k in MAPS}, {k: s[f"gt/{k}"] for k in MAPS}, seen))
    return {k: {m: _mean(rows, k, m) for m in ("psnr", "ssim", "lpips")} for k in MAPS}


def format_table(metrics: dict) -> str:
    """A plain-text table of the mean metrics."""
    def cell(x: float | None, digits: int) -> str:
        return "n/a" if x is None else f"{x:.{digits}f}"

    sc = metrics["scored"]
    lines = [f"scored: generator {sc['generator']}, predictor {sc['predictor']}, "
             + (f"atlas {sc['atlas']['backend']} {sc['atlas']['size']}²" if sc["atlas"] else "no atlas")]
    if "mean" in metrics:
        lines.append(f"{'map':10s} {'PSNR':>8s} {'SSIM':>8s} {'LPIPS':>8s}")
        for k, v in metrics["mean"].items():
            lines.append(f"{k:10s} {cell(v['psnr'], 2):>8s} {cell(v['ssim'], 3):>8s} {cell(v['lpips'], 3):>8s}")
    else:
        lines.append("no ground truth: per-view and atlas accuracy not measured (the render generator has it)")
    for key, label in (("atlas", "atlas"), ("refined_atlas", "refined atlas")):
        if key in metrics:
            a = metrics[key]
            lines.append(f"{label} (novel views): "
                         + ", ".join(f"{k} {a[k]['psnr']:.2f} dB" for k in MAPS if a[k]["psnr"] is not None))
    if "flicker_skipped" in metrics:
        lines.append(metrics["flicker_skipped"])
    for name, maps in metrics.get("flicker", {}).items():
        lines.append(f"flicker of the {name} along a fly-through (mean FLIP): "
                     + ", ".join(f"{k} {v['mean']:.4f}" for k, v in maps.items()))
    if "relit" in metrics:
        r = metrics["relit"]
        lines.append(f"relit: PSNR {r['psnr']:.2f} dB, FLIP {r['flip']:.4f}")
    return "\n".join(lines)
