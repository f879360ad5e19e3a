"""The ``relight`` stage: relit turntables of the baked atlas (and of the GT, when known)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from mi_pipeline.io.images import write_png
from mi_pipeline.io.rundir import RunDir, hash_inputs
from mi_pipeline.io.scene_files import read_scene
from mi_pipeline.io.video import write_video
from mi_pipeline.io.views import read_maps
from mi_pipeline.render.groundtruth import MaterialAtlas
from mi_pipeline.render.relight import RelightConfig, relight
from mi_pipeline.io.cameras import read_cameras_file


def _atlas(folder: Path) -> MaterialAtlas:
    m = read_maps(folder)
    return MaterialAtlas(m["basecolor"], m["roughness"], m["metallic"])


def run_relight(run_root: str | Path, cfg: RelightConfig = RelightConfig(), seed: int = 0, force: bool = False) -> RunDir:
    """Write RUN/relit/{light,envmap}_NNN.png, turntable videos and, with GT, gt_* frames.

    The atlas is the refined one when the refine stage ran, else the baked one.
    """
    run = RunDir(run_root)
    folder, inputs = run.atlas_source(force)
    has_gt = bool(run.stage_info("generate").get("config", {}).get("has_gt"))
    if has_gt:
        inputs["generate"] = run.require("generate", "gt/basecolor.png", force=force)
    config = {**dataclasses.asdict(cfg), "seed": seed}
    key = hash_inputs({**config, "inputs": inputs})
    if run.is_current("relight", key):
        return run
    with run.stage("relight", key, config, inputs) as tmp:
        scene = read_scene(run.scene_dir)
        first = read_cameras_file(run.cameras_path)[0]
        target = scene.target if scene.target is not None else first.origin + 3.0 * first.forward
        variants = {"": _atlas(folder)}
        if has_gt:
            variants["gt_"] = _atlas(run.root / "gt")
        out = tmp / "relit"
        out.mkdir()
        videos = {}
        frames_all = relight(scene, variants, first, target, cfg, seed)
        for prefix, frames in frames_all.items():
            for kind, seq in frames.items():
                for i, f in enumerate(seq):
                    write_png(out / f"{prefix}{kind}_{i:03d}.png", f)
        # The turntable: baked (left) and GT (right) side by side when GT exists.
        for kind in ("light", "envmap"):
            seq = frames_all[""][kind]
            if "gt_" in frames_all:
                seq = [np.concatenate([a, b], axis=1) for a, b in zip(seq, frames_all["gt_"][kind])]
            videos[kind] = write_video(out / f"turntable_{kind}.mp4", seq).name
        (out / "relit.json").write_text(json.dumps({"videos": videos, "frames": cfg.frames, "env_frames": cfg.env_frames,
                                                     "has_gt": "gt_" in frames_all}, indent=2))
    return run
