"""The ``generate`` stage: fill RUN/views/NN/rgb.png and known.png in view order."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from tqdm import tqdm

from mi_pipeline.configs import GenerateConfig
from mi_pipeline.generate.progressive import GeneratedView, run_progressive
from mi_pipeline.generate.protocol import ViewConditions
from mi_pipeline.io.cameras import read_cameras_file
from mi_pipeline.io.images import write_png
from mi_pipeline.io.rundir import RunDir, hash_inputs
from mi_pipeline.io.scene_files import read_scene
from mi_pipeline.io.views import read_gbuffers
from mi_pipeline.registry import GENERATORS


def _view_conditions(run: RunDir) -> list[ViewConditions]:
    return [ViewConditions(c, read_gbuffers(run.view_dir(c.name)), i) for i, c in enumerate(read_cameras_file(run.cameras_path))]


def export_conditions(run_root: str | Path, out: str | Path, dilate_px: int = 4, force: bool = False) -> Path:
    """Write the ControlNet conditions (depth, lineart, inpaint masks) of every view to ``out``, for external tools.

    The ``images`` generator reads the images made from them back in.
    """
    from mi_pipeline.generate.conditions import export_conditions as write_conditions

    run = RunDir(run_root)
    run.require("views", "cameras.json", "scene/mesh.ply", force=force)
    write_conditions(_view_conditions(run), out, dilate_px=dilate_px)
    return Path(out)


def run_generate(run_root: str | Path, cfg: GenerateConfig = GenerateConfig(), progress: bool = True,
                 force: bool = False) -> RunDir:
    """Generate every view's rgb.png (and whatever extra files the generator writes) into ``run_root``.

    A render generation also writes the views' ground truth and RUN/gt/; they belong to
    this stage and go away when another generation replaces it.
    """
    entry = GENERATORS.get(cfg.generator)
    run = RunDir(run_root)
    views_key = run.require("views", "cameras.json", "scene/mesh.ply", force=force)
    if "images" in entry.inputs and not cfg.images:
        raise ValueError(f"the {cfg.generator} generator needs --images (view 00 first)")
    n_views = len(run.view_names())
    if len(cfg.images) > n_views:
        raise ValueError(f"{len(cfg.images)} images given for {n_views} views")
    config = dataclasses.asdict(cfg)
    inputs = {"views": views_key}
    key = hash_inputs({**config, "inputs": inputs}, *cfg.images, cfg.image_prompt)
    if run.is_current("generate", key):
        return run
    with run.stage("generate", key, {**config, "has_gt": entry.provides_gt}, inputs) as tmp:
        views = _view_conditions(run)
        gen = entry.cls.from_config(cfg, read_scene(run.scene_dir))
        bar = tqdm(total=len(views), desc="generate", disable=not progress, leave=False)

        def save(i: int, out: GeneratedView) -> None:
            d = tmp / "views" / views[i].camera.name
            d.mkdir(parents=True, exist_ok=True)
            write_png(d / "rgb.png", out.rgb)
            write_png(d / "known.png", out.known)
            gen.save_view(views[i], d)
            bar.update(1)

        run_progressive(gen, views, dilate_px=cfg.dilate_px, on_view=save)
        bar.close()
        gen.save_run(tmp)
    return run
