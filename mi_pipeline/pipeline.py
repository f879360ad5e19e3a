"""``mi-pipeline run``: every stage in order with a progress line and per-stage seconds."""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mi_pipeline.configs import RunConfig
from mi_pipeline.io.rundir import RunDir


def run_all(scene: str, out: str | Path, cfg: RunConfig = RunConfig(), progress: bool = True) -> RunDir:
    """views -> generate -> predict -> bake -> [refine] -> export -> relight -> evaluate (metrics and report.html).

    With ``progress``, each stage prints its wall and CPU seconds (the process's user + system
    time, all threads).

    The refine stage runs when ``cfg.refine.iters`` > 0; otherwise an earlier refinement of
    the run is removed, so that export and relight use the baked atlas.


    A stage whose inputs and config are unchanged is skipped; a stage whose inputs changed
    re-runs, and so does everything after it. The input images are checked before any stage
    runs, and a run directory this call created is removed again when a stage fails.
    """
    from mi_pipeline.atlas.stage import run_bake
    from mi_pipeline.evaluate.stage import format_table, run_evaluate
    from mi_pipeline.export.stage import run_export
    from mi_pipeline.generate.stage import run_generate
    from mi_pipeline.io.images import read_rgb
    from mi_pipeline.refine.stage import run_refine
    from mi_pipeline.render.relight_stage import run_relight
    from mi_pipeline.render.views_stage import run_views
    from mi_pipeline.svbrdf.stage import run_predict

    steps = [
        ("views", lambda: run_views(scene, out, cfg.views, progress=False)),
        ("generate", lambda: run_generate(out, cfg.generate, progress=False)),
        ("predict", lambda: run_predict(out, cfg.predict, progress=False)),
        ("bake", lambda: run_bake(out, cfg.bake)),
        ("refine", lambda: run_refine(out, cfg.refine, progress=False) if cfg.refine.iters else RunDir(out).drop("refine")),
        ("export", lambda: run_export(out)),
        ("relight", lambda: run_relight(out, cfg.relight, cfg.generate.seed)),
    ]
    for image in (*cfg.generate.images, *([cfg.generate.image_prompt] if cfg.generate.image_prompt else [])):
        read_rgb(image)
    created = not Path(out).exists()
    total, total_cpu = time.perf_counter(), time.process_time()
    def timed(name: str, fn: Callable[[], Any]) -> Any:
        t0, cpu0 = time.perf_counter(), time.process_time()
        if progress:
            print(f"[{name:8s}] ...", end="", flush=True)
        result = fn()
        if progress:
            print(f"\r[{name:8s}] {time.perf_counter() - t0:6.1f} s  (cpu {time.process_time() - cpu0:6.1f} s)", flush=True)
        return result

    try:
        for name, fn in steps:
            timed(name, fn)
        metrics = timed("evaluate", lambda: run_evaluate(out, cfg.evaluate))
    except BaseException:
        if progress:
            print(flush=True)
        if created:
            shutil.rmtree(out, ignore_errors=True)
        raise
    if progress:
        print(format_table(metrics))
        print(f"[total   ] {time.perf_counter() - total:6.1f} s  (cpu {time.process_time() - total_cpu:6.1f} s)")
    return RunDir(out)
