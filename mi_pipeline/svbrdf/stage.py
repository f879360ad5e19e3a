"""The ``predict`` stage: per-view basecolor / roughness / metallic maps from any predictor."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from mi_pipeline.io.images import read_png
from mi_pipeline.io.rundir import RunDir, RunError, hash_inputs
from mi_pipeline.io.views import read_gbuffers, read_gt, write_maps
from mi_pipeline.render.stage import read_cameras_file


def camera_normals(normal_world: np.ndarray, to_world: np.ndarray) -> np.ndarray:
    """(H, W, 3) world normals -> camera frame (+x left, +y up, +z forward)."""
    return (normal_world @ np.asarray(to_world)[:3, :3]).astype(np.float32)


def _hyperfeatures(view_dir: Path) -> list:
    """The diffusion decoder features stored by the diffusers generator for this view."""
    from mi_pipeline.generate.hyperfeatures_hook import load_hyperfeatures

    path = view_dir / "hyperfeatures.safetensors"
    if not path.is_file():
        raise RunError(f"{path} is missing: unet-hf needs `mi-pipeline generate --generator diffusers --hyperfeatures` first")
    return load_hyperfeatures(path)[0]


def run_predict(run_root: str | Path, predictor: str = "unet-rgb", weights: str | None = None, device: str = "cpu",
                progress: bool = True) -> RunDir:
    """Write views/NN/{basecolor,roughness,metallic}.png for every view of ``run_root``."""
    from mi_pipeline.svbrdf.modelio import default_weights_path
    from mi_pipeline.svbrdf.predictors import get_predictor

    run = RunDir(run_root)
    run.require("generate", "cameras.json")
    cams = read_cameras_file(run.cameras_path)
    # The weights' bytes are part of the key, so new shipped weights re-run the prediction.
    weights_file = weights if weights is not None else (default_weights_path(predictor) if predictor.startswith("unet") else None)
    key = hash_inputs({"predictor": predictor, "weights": weights, "generate": run.manifest()["stages"]["generate"]["key"]},
                      weights_file)
    if run.is_current("predict", key):
        return run
    model = get_predictor(predictor, weights=weights, device=device)
    timings = []
    with run.stage("predict", key, {"predictor": predictor, "weights": weights}) as tmp:
        for c in tqdm(cams, desc="predict", disable=not progress, leave=False):
            d = run.view_dir(c.name)
            g = read_gbuffers(d)
            feats = _hyperfeatures(d) if predictor == "unet-hf" else None
            t0 = time.perf_counter()
            maps = model.predict(read_png(d / "rgb.png"), g.depth, camera_normals(g.normal, c.to_world), g.mask,
                                 gt=read_gt(d), hyperfeatures=feats)
            timings.append(time.perf_counter() - t0)
            write_maps(tmp / "views" / c.name, maps)
    m = run.manifest()
    m["stages"]["predict"]["ms_per_view"] = round(1000 * float(np.median(timings)), 1)
    run.update_manifest(stages=m["stages"])
    return run
