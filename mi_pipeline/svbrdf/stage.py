"""The ``predict`` stage: per-view basecolor / roughness / metallic maps from any registered predictor."""

from __future__ import annotations

import dataclasses
import shutil
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from mi_pipeline.camera import Camera
from mi_pipeline.configs import PredictConfig
from mi_pipeline.io.cameras import read_cameras_file
from mi_pipeline.io.images import read_png
from mi_pipeline.io.rundir import RunDir, RunError, hash_inputs
from mi_pipeline.io.scene_files import read_part_categories
from mi_pipeline.io.views import read_gbuffers, read_gt, write_maps
from mi_pipeline.registry import PREDICTORS
from mi_pipeline.svbrdf.predictors import ViewInput


def camera_normals(normal_world: np.ndarray, to_world: np.ndarray) -> np.ndarray:
    """(H, W, 3) world normals -> camera frame (+x left, +y up, +z forward)."""
    return (normal_world @ np.asarray(to_world)[:3, :3]).astype(np.float32)


def _hyperfeatures(view_dir: Path) -> list:
    """The diffusion decoder features stored by the diffusers generator for this view."""
    from mi_pipeline.generate.hyperfeatures_hook import load_hyperfeatures

    path = view_dir / "hyperfeatures.safetensors"
    if not path.is_file():
        raise RunError(f"{path} is missing: unet-hf needs `mi-pipeline generate --generator diffusers --diffusers.hyperfeatures` first")
    return load_hyperfeatures(path)[0]


def read_view_input(run: RunDir, cam: Camera, inputs: tuple[str, ...],
                    categories: tuple[str, ...] | None = None) -> ViewInput:
    """One view of a run as a predictor's input; ground truth and hyperfeatures only where ``inputs`` names them;
    ``categories``: its scene's part categories (:func:`~mi_pipeline.io.scene_files.read_part_categories`)."""
    d = run.view_dir(cam.name)
    g = read_gbuffers(d)
    gt = read_gt(d) if "gt" in inputs else None
    if "gt" in inputs and gt is None:
        raise RunError(f"{run.root}: view {cam.name} has no ground truth (the oracle needs `--generator render`)")
    feats = _hyperfeatures(d) if "hyperfeatures" in inputs else None
    return ViewInput(read_png(d / "rgb.png"), g.depth, camera_normals(g.normal, cam.to_world), g.mask, gt, feats, cam.name,
                     g.part, categories)


def weights_file(cfg: PredictConfig) -> Path | None:
    """The weights file or folder the predictor of ``cfg`` will read (None when it needs none)."""
    from mi_pipeline.svbrdf.predictors import default_weights

    return Path(cfg.weights) if cfg.weights is not None else default_weights(cfg.predictor)


def export_inputs(run_root: str | Path, out: str | Path, force: bool = False) -> Path:
    """Write every view's rgb / depth / normals / mask into ``out``/<view>/ for an outside tool (layout in io/exchange.py).

    The maps that tool writes into the same folders are read back by ``--predictor maps --maps OUT``.
    """
    from mi_pipeline.io.exchange import write_inputs

    run = RunDir(run_root)
    run.require("generate", "cameras.json", force=force)
    for c in read_cameras_file(run.cameras_path):
        v = read_view_input(run, c, ())
        write_inputs(Path(out) / c.name, v.rgb, v.depth, v.normals, v.mask)
    shutil.copyfile(run.cameras_path, Path(out) / "cameras.json")
    return Path(out)


def run_predict(run_root: str | Path, cfg: PredictConfig = PredictConfig(), progress: bool = True,
                force: bool = False) -> RunDir:
    """Write views/NN/{basecolor,roughness,metallic}.png for every view of ``run_root``."""
    from mi_pipeline.svbrdf.predictors import build_predictor

    entry = PREDICTORS.get(cfg.predictor)
    run = RunDir(run_root)
    inputs = {"generate": run.require("generate", "cameras.json", force=force)}
    if cfg.weights is not None and not Path(cfg.weights).exists():
        raise ValueError(f"{cfg.weights}: no such weights file or folder")
    config = dataclasses.asdict(cfg)
    # The weights' (or outside maps') bytes are part of the key, so new ones re-run the prediction.
    key = hash_inputs({**config, "device": None, "inputs": inputs}, weights_file(cfg), cfg.maps)
    if run.is_current("predict", key):
        return run
    model = build_predictor(cfg)
    cameras = read_cameras_file(run.cameras_path)
    if hasattr(model, "check"):
        model.check(cameras)
    categories = read_part_categories(run.scene_dir)
    timings = []
    with run.stage("predict", key, config, inputs) as tmp:
        for c in tqdm(cameras, desc="predict", disable=not progress, leave=False):
            view = read_view_input(run, c, entry.inputs, categories)
            t0 = time.perf_counter()
            maps = model.predict(view)
            timings.append(time.perf_counter() - t0)
            write_maps(tmp / "views" / c.name, maps)
    run.update_stage("predict", ms_per_view=round(1000 * float(np.median(timings)), 1))
    return run
