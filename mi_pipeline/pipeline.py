"""``mi-pipeline run``: every stage in order with a progress line and per-stage seconds."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from mi_pipeline.io.rundir import RunDir
from mi_pipeline.render.relight import RelightConfig


@dataclass
class RunConfig:
    """End-to-end settings (each maps to a stage's options).

    Attributes:
        prompt: text prompt for the generator.
        generator: render | images | diffusers.
        predictor: unet-rgb | unet-rgb-nogeom | unet-hf | genpercept | oracle | baseline.
        res: view size in pixels (square).
        spp: path-tracing samples per pixel of the render generator.
        atlas_size: baked atlas size in texels.
        seed: seed of every randomized step.
        light: lighting preset of the render generator.
        images: the images generator's input images (view 00 first).
        image_prompt: an example image whose palette picks the materials.
        weights: predictor weights (default: the shipped ones).
        relight: relit turntable settings.
        flicker_frames, flicker_res: the evaluate stage's fly-through over the atlas (frames, pixels).
    """

    prompt: str = ""
    generator: str = "render"
    predictor: str = "unet-rgb"
    res: int = 384
    spp: int = 32
    atlas_size: int = 2048
    seed: int = 0
    light: str = "room"
    images: list[str] | None = None
    image_prompt: str | None = None
    weights: str | None = None
    relight: RelightConfig = field(default_factory=RelightConfig)
    flicker_frames: int = 100
    flicker_res: int = 256


def run_all(scene: str, out: str | Path, cfg: RunConfig) -> RunDir:
    """views -> generate -> predict -> bake -> export -> relight -> evaluate -> report."""
    from mi_pipeline.atlas.stage import run_bake
    from mi_pipeline.evaluate.report import write_report
    from mi_pipeline.evaluate.stage import format_table, run_evaluate
    from mi_pipeline.export.stage import run_export
    from mi_pipeline.generate.stage import run_generate
    from mi_pipeline.render.relight_stage import run_relight
    from mi_pipeline.render.stage import run_views
    from mi_pipeline.svbrdf.stage import run_predict

    run = RunDir(out)
    steps = [
        ("views", lambda: run_views(scene, out, res=(cfg.res, cfg.res), seed=cfg.seed, progress=False)),
        ("generate", lambda: run_generate(out, cfg.generator, cfg.prompt, cfg.image_prompt, cfg.images, cfg.seed,
                                          cfg.light, cfg.spp, progress=False)),
        ("predict", lambda: run_predict(out, cfg.predictor, cfg.weights, progress=False)),
        ("bake", lambda: run_bake(out, "drjit", cfg.atlas_size)),
        ("export", lambda: run_export(out)),
        ("relight", lambda: run_relight(out, cfg.relight, cfg.seed)),
    ]
    total = time.perf_counter()
    for name, fn in steps:
        t0 = time.perf_counter()
        print(f"[{name:8s}] ...", end="", flush=True)
        fn()
        print(f"\r[{name:8s}] {time.perf_counter() - t0:6.1f} s", flush=True)
    if any(Path(run.view_dir(v), "gt_basecolor.exr").is_file() for v in run.view_names()):
        t0 = time.perf_counter()
        metrics = run_evaluate(out, cfg.flicker_frames, cfg.flicker_res)
        print(f"[evaluate] {time.perf_counter() - t0:6.1f} s")
        print(format_table(metrics))
    write_report(out)
    print(f"[total   ] {time.perf_counter() - total:6.1f} s")
    return run
