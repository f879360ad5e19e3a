"""The paper's two tables on our data: SVBRDF accuracy and multi-view consistency per predictor.

For every scene, the ``render`` generator gives ground-truth materials (seeded, or from a
prompt); a fly-through of N frames is rendered at one resolution: path-traced RGB, G-buffers
and GT maps per frame. Every available predictor then predicts each frame (timed alone) and
is scored for accuracy (PSNR / SSIM / LPIPS per map, scale-invariant basecolor, mean over
frames, :func:`~mi_pipeline.evaluate.metrics.map_metrics`) and consistency (Stop-the-Pop
flicker with exact warping, :mod:`~mi_pipeline.evaluate.flicker`). Frames are streamed: only
the previous frame's predictions are kept, so memory does not grow with N.

An outside method is benchmarked in two passes over the same frames (they are rendered
deterministically from the config): ``--export-inputs DIR`` writes every frame's inputs as
``DIR/<scene>-<frame>/`` (layout in :mod:`mi_pipeline.io.exchange`); the outside tool
writes its maps beside them; ``--predictors maps:DIR ...`` then scores them with the rest.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mi_pipeline.evaluate.flicker import FlickerAccumulator, plot_curves
from mi_pipeline.evaluate.metrics import MAP_KEYS, map_metrics
from mi_pipeline.render import pathtrace

METRICS = ("psnr", "ssim", "lpips")
# What the benchmark's frames can give a predictor: the render generator makes no diffusion hyperfeatures.
_AVAILABLE_INPUTS = {"rgb", "depth", "normals", "gt"}


def load_predictors(names: Sequence[str], device: str = "cpu") -> tuple[dict[str, Any], dict[str, str]]:
    """Build the predictors that can run here; ``maps:DIR`` names the maps predictor reading DIR.

    Returns ({name: predictor}, {name: why it is unavailable}); a predictor is unavailable
    when its weights (or an optional dependency) are missing. Unknown names raise ValueError.
    """
    from mi_pipeline.registry import PREDICTORS
    from mi_pipeline.svbrdf.predictors import get_predictor

    ready, missing = {}, {}
    for spec in dict.fromkeys(names):
        name, _, folder = spec.partition(":")
        entry = PREDICTORS.get(name)
        if (name == "maps") != bool(folder):
            raise ValueError(f"benchmark: the maps predictor is given as maps:DIR, not {spec!r}")
        lacking = set(entry.inputs) - _AVAILABLE_INPUTS
        if lacking:
            missing[spec] = f"needs {', '.join(sorted(lacking))}, which the render generator's frames do not have"
            continue
        try:
            ready[spec] = get_predictor(name, device=device, **({"maps": Path(folder)} if folder else {}))
        except (FileNotFoundError, ImportError, OSError, ValueError) as e:
            missing[spec] = str(e).splitlines()[0]
    return ready, missing


def _mean_metrics(per_frame: list[dict[str, dict]]) -> dict[str, dict[str, float | None]]:
    """{map: {metric: mean over frames}}; a metric that is None (LPIPS unavailable) stays None."""
    out: dict[str, dict[str, float | None]] = {}
    for key in per_frame[0]:
        out[key] = {}
        for metric in METRICS:
            values = [f[key][metric] for f in per_frame]
            out[key][metric] = None if any(v is None for v in values) else float(np.mean(values))
    return out


def scene_frames(scene_name: str, res: int = 256, n_frames: int = 100, seed: int = 0, prompt: str = "",
                 spp: int = pathtrace.SPP, atlas_size: int = 1024, denoise: bool = True,
                 progress: bool = False) -> Iterator[tuple[Any, Any, Any, float]]:
    """The benchmark's frames of one scene: (camera, G-buffers, ViewInput named ``<scene>-<frame>``, seconds to render it).

    Frames and GT maps are the render generator's (:meth:`RenderGenerator.render`, denoised
    when ``denoise``, and :meth:`RenderGenerator.gt`, anti-aliased like a render): point-sampled
    maps alias, and the oracle's flicker would then score that shimmer.
    """
    from tqdm import tqdm

    from mi_pipeline.camera import fly_through
    from mi_pipeline.generate.protocol import ViewConditions
    from mi_pipeline.generate.render_gen import RenderGenerator
    from mi_pipeline.render import lighting
    from mi_pipeline.render.freespace import FreeSpace
    from mi_pipeline.render.gbuffers import render_gbuffers
    from mi_pipeline.scene.procedural import SCENES
    from mi_pipeline.scene.unwrap import unwrap
    from mi_pipeline.svbrdf.predictors import ViewInput
    from mi_pipeline.svbrdf.stage import camera_normals

    if scene_name not in SCENES:
        raise ValueError(f"unknown scene {scene_name!r} (have: {', '.join(SCENES)})")
    scene, _ = unwrap(SCENES[scene_name](seed))
    gen = RenderGenerator(scene, prompt, seed=seed, spp=spp, atlas_size=atlas_size, denoise=denoise)
    first = scene.first_view.with_size(res, res)
    cams = fly_through(first, scene.target, n_frames, free=FreeSpace(scene, gen.geometry).free_around(first.origin))
    for i, cam in enumerate(tqdm(cams, desc=scene_name, disable=not progress, leave=False)):
        t0 = time.perf_counter()
        g = render_gbuffers(gen.geometry, scene, cam)
        # The same per-view seed as the render generator, so frames match its views.
        rgb = lighting.tonemap(gen.render(cam, i).image, gen.exposure)
        gt = gen.gt(ViewConditions(cam, g, i))
        view = ViewInput(rgb, g.depth, camera_normals(g.normal, cam.to_world), g.mask, gt,
                         name=f"{scene_name}-{cam.name}", parts=g.part, categories=tuple(scene.part_categories))
        yield cam, g, view, time.perf_counter() - t0


def benchmark_scene(
    scene_name: str,
    predictors: dict[str, Any],
    res: int = 256,
    n_frames: int = 100,
    seed: int = 0,
    prompt: str = "",
    spp: int = pathtrace.SPP,
    atlas_size: int = 1024,
    border_px: int = 8,
    progress: bool = False,
    denoise: bool = True,
) -> dict[str, Any]:
    """Accuracy, consistency and runtime of ``predictors`` on one scene's fly-through (frames: :func:`scene_frames`).

    Returns {"prompt", "render_s", "methods": {name: {"accuracy": {map: {psnr, ssim, lpips}},
    "consistency": {map: {"mean", "sum"}}, "flicker": {map: [N - 1 per-pair FLIP]},
    "ms_per_view": median prediction time, "flicker_s": {"warp", "flip"}}}}.
    """
    acc = {name: FlickerAccumulator(border_px) for name in predictors}
    metrics: dict[str, list] = {name: [] for name in predictors}
    times: dict[str, list[float]] = {name: [] for name in predictors}
    render_s = 0.0
    for cam, g, view, seconds in scene_frames(scene_name, res, n_frames, seed, prompt, spp, atlas_size, denoise, progress):
        render_s += seconds
        for name, model in predictors.items():
            t0 = time.perf_counter()
            pred = model.predict(view)
            times[name].append(time.perf_counter() - t0)
            metrics[name].append(map_metrics(pred, view.gt, g.mask))
            acc[name].add({k: pred[k] for k in MAP_KEYS}, cam, g.depth)
    methods = {}
    for name in predictors:
        fl = acc[name].result()
        methods[name] = {
            "accuracy": _mean_metrics(metrics[name]),
            "consistency": {k: {"mean": v["mean"], "sum": v["sum"]} for k, v in fl.per_map.items()},
            "flicker": {k: v["per_frame"].tolist() for k, v in fl.per_map.items()},
            "ms_per_view": 1000.0 * float(np.median(times[name])),
            "flicker_s": fl.timings,
        }
    return {"prompt": prompt, "render_s": render_s, "methods": methods}


def summarize(scenes: dict[str, dict]) -> dict[str, dict]:
    """Per predictor over all scenes: mean accuracy, mean and summed consistency, median ms per view."""
    names = list(next(iter(scenes.values()))["methods"])
    out = {}
    for name in names:
        runs = [s["methods"][name] for s in scenes.values()]
        accuracy = {}
        for key in runs[0]["accuracy"]:
            accuracy[key] = {}
            for metric in METRICS:
                values = [r["accuracy"][key][metric] for r in runs]
                accuracy[key][metric] = None if any(v is None for v in values) else float(np.mean(values))
        out[name] = {
            "accuracy": accuracy,
            "consistency": {k: float(np.mean([r["consistency"][k]["mean"] for r in runs])) for k in MAP_KEYS},
            "consistency_sum": {k: float(np.sum([r["consistency"][k]["sum"] for r in runs])) for k in MAP_KEYS},
            "ms_per_view": float(np.median([r["ms_per_view"] for r in runs])),
        }
    return out


@dataclass(frozen=True)
class BenchmarkConfig:
    """The paper's two tables (accuracy, multi-view consistency) for predictors on shipped scenes' fly-throughs."""

    out: Path
    """Output folder of benchmark.json, the tables (Markdown, CSV, HTML) and the flicker plots."""
    scenes: tuple[str, ...] = ("bedroom",)
    """Shipped scene names."""
    predictors: tuple[str, ...] = ("baseline", "oracle", "unet-rgb")
    """Predictor names, maps:DIR for maps made elsewhere from --export-inputs DIR; those that cannot run here are listed as unavailable."""
    res: int = 256
    """Square frame size in pixels."""
    frames: int = 100
    """Fly-through frames per scene."""
    seed: int = 0
    """Scene jitter, material draw and path-tracing seed."""
    prompts: tuple[str, ...] = ()
    """One material prompt per scene, cycled (default: seeded materials)."""
    spp: int = pathtrace.SPP
    """Path-tracing samples per pixel of the RGB frames."""
    denoise: bool = True
    """Denoise the RGB frames the predictors see (OIDN)."""
    atlas_size: int = 1024
    """GT material atlas size in texels."""
    border_px: int = 8
    """Image border excluded from the flicker."""
    device: str = "cpu"
    """Torch device of the predictors."""
    export_inputs: Path | None = None
    """Only write every frame's inputs into DIR/<scene>-<frame>/ for an outside tool (scored after with --predictors maps:DIR)."""

    def __post_init__(self) -> None:
        if not self.scenes:
            raise ValueError("benchmark needs at least one scene")
        for name, low in (("res", 8), ("frames", 2), ("spp", 1), ("atlas_size", 16), ("border_px", 0)):
            if getattr(self, name) < low:
                raise ValueError(f"benchmark: {name.replace('_', '-')} must be >= {low}, got {getattr(self, name)}")


def benchmark(cfg: BenchmarkConfig, progress: bool = False) -> dict[str, Any]:
    """Both tables of the paper for ``cfg.predictors`` on ``cfg.scenes``.

    Returns:
        {"config", "available": [names], "unavailable": {name: reason},
        "scenes": {scene: :func:`benchmark_scene`'s dict}, "summary": :func:`summarize`'s dict}.
    Raises:
        ValueError: an unknown scene or predictor, or no predictor can run.
    """
    ready, missing = load_predictors(cfg.predictors, cfg.device)
    if not ready:
        raise ValueError("no predictor can run: " + "; ".join(f"{k}: {v}" for k, v in missing.items()))
    prompts = list(cfg.prompts) or [""]
    per_scene = {}
    for i, name in enumerate(cfg.scenes):
        per_scene[name] = benchmark_scene(name, ready, cfg.res, cfg.frames, cfg.seed, prompts[i % len(prompts)], cfg.spp,
                                          cfg.atlas_size, cfg.border_px, progress, cfg.denoise)
    config = {**dataclasses.asdict(cfg), "prompts": prompts}
    return {"config": config, "available": list(ready), "unavailable": missing, "scenes": per_scene,
            "summary": summarize(per_scene)}


def write_outputs(result: dict[str, Any], out: str | Path) -> dict[str, Path]:
    """benchmark.json, the tables (:func:`tables.write_tables`) and per-scene flicker plots into ``out``."""
    from mi_pipeline.evaluate.tables import write_tables

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = write_tables(result, out)
    paths["json"] = out / "benchmark.json"
    paths["json"].write_text(json.dumps(result, indent=1, default=str, allow_nan=False))
    for scene, data in result["scenes"].items():
        for key in MAP_KEYS:
            curves = {name: np.asarray(m["flicker"][key]) for name, m in data["methods"].items()}
            paths[f"flicker_{scene}_{key}"] = plot_curves(curves, out / f"flicker_{scene}_{key}.png",
                                                          f"{scene}: {key} flicker (FLIP, warped t -> t+1)")
    return paths


def export_frames(cfg: BenchmarkConfig, progress: bool = False) -> Path:
    """Write the inputs of every frame :func:`benchmark` would score into ``cfg.export_inputs``/<scene>-<frame>/."""
    from mi_pipeline.io.exchange import write_inputs

    prompts = list(cfg.prompts) or [""]
    for i, name in enumerate(cfg.scenes):
        for _, _, view, _ in scene_frames(name, cfg.res, cfg.frames, cfg.seed, prompts[i % len(prompts)], cfg.spp,
                                          cfg.atlas_size, cfg.denoise, progress):
            write_inputs(cfg.export_inputs / view.name, view.rgb, view.depth, view.normals, view.mask)
    return cfg.export_inputs


def run_benchmark(cfg: BenchmarkConfig) -> dict[str, Path]:
    """Run the benchmark of ``cfg``, write its outputs into ``cfg.out`` and print the tables; returns the paths.

    With ``cfg.export_inputs`` only the frames' inputs are written (and {"inputs": folder} returned).
    """
    from mi_pipeline.evaluate.tables import markdown_tables

    if cfg.export_inputs is not None:
        print(f"benchmark: frame inputs in {export_frames(cfg, progress=True)}")
        return {"inputs": cfg.export_inputs}
    paths = write_outputs(result := benchmark(cfg, progress=True), cfg.out)
    print(markdown_tables(result))
    print(f"benchmark: {paths['html']}")
    return paths
