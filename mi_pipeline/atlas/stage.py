"""The ``bake`` stage: predicted per-view maps into RUN/atlas/ textures."""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

from mi_pipeline.atlas.bake import MAP_CHANNELS, View, bake, texel_area
from mi_pipeline.atlas.rasterize import rasterize
from mi_pipeline.configs import BakeConfig
from mi_pipeline.io.images import linear_to_srgb, read_exr, read_png, write_exr, write_png
from mi_pipeline.io.rundir import RunDir, hash_inputs
from mi_pipeline.io.scene_files import read_scene
from mi_pipeline.io.views import read_maps
from mi_pipeline.io.cameras import read_cameras_file

# Peak bytes per atlas texel: texel map (face, bary, position, normal, part, chart), blend
# accumulators, the three maps, weight and the push-pull pyramid (~1.33x, float32).
_BYTES_PER_TEXEL = 4 * (1 + 3 + 3 + 3 + 1 + 1) + 4 * 6 * 2 + 4 * 5 * 3 + 8
# Per texel and view, what the consensus keeps of an observation: texel index, weight, roughness, metallic.
_BYTES_PER_OBSERVATION = 4 * 4


def atlas_bytes(size: int, views: int = 0) -> int:
    """Estimated peak memory in bytes of baking a (size, size) atlas; ``views`` observed per texel by the consensus (0: off)."""
    return int(size) * int(size) * (_BYTES_PER_TEXEL + views * _BYTES_PER_OBSERVATION)


def check_memory(size: int, fraction: float = 0.5, views: int = 0) -> None:
    """Raise ValueError when baking a (size, size) atlas would take over ``fraction`` of the available RAM."""
    need = atlas_bytes(size, views)
    avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    if need > fraction * avail:
        raise ValueError(f"atlas size {size} needs about {need / 2**30:.1f} GiB, over {fraction:.0%} of the "
                         f"{avail / 2**30:.1f} GiB of available memory: choose a smaller --size")


def _read_views(run: RunDir) -> list[View]:
    views: list[View] = []
    for cam in read_cameras_file(run.cameras_path):
        d = run.view_dir(cam.name)
        maps = read_maps(d)
        # The G-buffers guide the blend away from creases and part boundaries.
        maps["normal"] = read_exr(d / "normal.exr")
        maps["part"] = read_png(d / "part.png", as_float=False).astype(np.float32)
        views.append((cam, read_exr(d / "depth.exr"), maps))
    return views


def run_bake(run_root: str | Path, cfg: BakeConfig = BakeConfig(), force: bool = False) -> dict:
    """Bake RUN/views/NN predicted maps into RUN/atlas/ and record stats in run.json.

    Writes atlas/basecolor.png (sRGB), roughness.png, metallic.png (linear 8-bit),
    weight.exr (total blend weight; 1 on the charts for the meshlab backend, which reports
    none) and coverage.png. Returns the stats: unseen fraction (None for meshlab), seconds
    of rasterization and of the bake. Raises RunError when the views or predicted maps are
    missing or stale, ValueError when the atlas would not fit in memory.
    """
    run = RunDir(run_root)
    run.require("views", "scene/mesh.ply", "cameras.json", force=force)
    cams = read_cameras_file(run.cameras_path)
    inputs = {"predict": run.require("predict", *(f"views/{c.name}/{k}.png" for c in cams for k in MAP_CHANNELS),
                                     force=force)}
    check_memory(cfg.size, views=len(cams) if cfg.backend == "drjit" and cfg.blend.consensus != "off" else 0)
    config = dataclasses.asdict(cfg)
    # Only the files the bake reads: not the views' GT, HDR or other buffers.
    read = [run.view_dir(c.name) / f for c in cams for f in ("depth.exr", "normal.exr", "part.png")
            + tuple(f"{k}.png" for k in MAP_CHANNELS)]
    key = hash_inputs({**config, "inputs": inputs}, run.scene_dir, run.cameras_path, *read)
    if run.is_current("bake", key):
        return run.stage_info("bake")["stats"]
    with run.stage("bake", key, config, inputs) as tmp:
        scene = read_scene(run.scene_dir)
        views = _read_views(run)
        t0 = time.perf_counter()
        texels = rasterize(scene, cfg.size)
        t_rast = time.perf_counter() - t0
        t0 = time.perf_counter()
        if cfg.backend == "drjit":
            res = bake(texels, views, cfg.blend, texel_area(scene, texels))
            maps, weight, coverage, unseen = res.maps, res.weight, res.coverage, res.unseen_fraction
        else:
            from mi_pipeline.atlas.meshlab import bake_meshlab

            # MeshLab fills its own gutters and reports no per-texel weights.
            maps, _ = bake_meshlab(scene, views, cfg.size, cfg.deptheta)
            weight = texels.inside.astype(np.float32)
            coverage = texels.inside
            unseen = None
        t_bake = time.perf_counter() - t0
        out = tmp / "atlas"
        out.mkdir(parents=True)
        write_png(out / "basecolor.png", linear_to_srgb(maps["basecolor"]))
        write_png(out / "roughness.png", maps["roughness"])
        write_png(out / "metallic.png", maps["metallic"])
        write_exr(out / "weight.exr", weight)
        write_png(out / "coverage.png", coverage)
    stats = {"unseen_fraction": unseen, "rasterize_seconds": round(t_rast, 3), "bake_seconds": round(t_bake, 3)}
    run.update_stage("bake", stats=stats)
    if unseen is not None:
        # Said with or without progress, as the views stage's schedule: how much of the atlas the views gave.
        print(f"atlas: {seen_note(unseen)}", file=sys.stderr)
    return stats


def seen_note(unseen_fraction: float) -> str:
    """How much of the surface the views saw, as the bake says it and the report shows it."""
    return f"{100 * (1 - unseen_fraction):.0f}% of the surface seen by a view, the rest filled"
