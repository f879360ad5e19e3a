"""The ``refine`` stage: RUN/refine/ holds the baked atlas fitted to the views' images.

Writes refine/basecolor.png (sRGB), roughness.png, metallic.png (the texels of parts no view
saw are byte-identical to atlas/; the gutters are filled again from the charts), refine.json
(loss per iteration, seconds, the lighting used and the per-part corrections) and, with an
estimated lighting, envmap.exr (the fitted map, linear). ``export``, ``relight`` and
``evaluate`` use RUN/refine/ when it exists.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from mi_pipeline.atlas.gutter import push_pull
from mi_pipeline.configs import RefineConfig
from mi_pipeline.io.cameras import read_cameras_file
from mi_pipeline.io.images import linear_to_srgb, read_exr, read_png, read_rgb, srgb_to_linear, to_uint8, write_exr, write_png
from mi_pipeline.io.rundir import RunDir, RunError, hash_inputs
from mi_pipeline.io.scene_files import read_scene
from mi_pipeline.io.views import read_maps
from mi_pipeline.refine.lighting import estimate_emitters
from mi_pipeline.refine.optimize import FitResult, FitView, fit_atlas
from mi_pipeline.render.groundtruth import MaterialAtlas
from mi_pipeline.scene.mesh import Scene


def _area_resize(a: np.ndarray, h: int, w: int) -> np.ndarray:
    """(H, W[, C]) -> (h, w[, C]) by averaging over each output pixel's footprint."""
    import torch
    from torch.nn import functional as F

    t = torch.from_numpy(np.ascontiguousarray(a, dtype=np.float32))
    t = t[None, None] if t.ndim == 2 else t.permute(2, 0, 1)[None]
    out = F.interpolate(t, size=(h, w), mode="area")[0]
    return (out[0] if a.ndim == 2 else out.permute(1, 2, 0)).numpy()


def fit_views(run: RunDir, size: int) -> list[FitView]:
    """The generation views at ``size`` pixels on their longer side, with fully covered pixels.

    Targets are the raw HDR ``rgb_hdr.exr`` where a view has one, else its ``rgb.png``
    sRGB-decoded to linear (of unknown exposure: the fit learns one per view).
    """
    views = []
    for cam in read_cameras_file(run.cameras_path):
        d = run.view_dir(cam.name)
        k = size / max(cam.width, cam.height)
        w, h = max(1, round(cam.width * k)), max(1, round(cam.height * k))
        covered = _area_resize((read_exr(d / "depth.exr") > 0).astype(np.float32), h, w) > 0.999
        hdr = (d / "rgb_hdr.exr").is_file()
        target = read_exr(d / "rgb_hdr.exr") if hdr else srgb_to_linear(read_rgb(d / "rgb.png"))
        views.append(FitView(cam.with_size(w, h), _area_resize(target, h, w), covered, hdr))
    return views


def known_emitters(run: RunDir, scene: Scene) -> dict | None:
    """The emitters the render generator lit the views with, rebuilt from the preset it recorded in gt/materials.json.

    None when the run recorded no lighting (``images`` / ``diffusers`` generations).
    """
    from mi_pipeline.render import lighting

    materials = run.root / "gt" / "materials.json"
    if not materials.is_file():
        return None
    # The same function the render generator lit the views with (inside lights in a closed room).
    emitters, _ = lighting.scene_preset(json.loads(materials.read_text())["light"], scene)
    return emitters


def fit_lighting(run: RunDir, scene: Scene, cfg: RefineConfig) -> tuple[str, dict]:
    """The lighting mode (``cfg.lighting`` with auto resolved) and the emitters to fit the atlas under.

    ``estimate`` keeps the positions of the room's emitters where they are known (the recorded
    preset, or in a closed room the interior lights every generator's room would need) and
    fits their powers and an environment map.
    """
    from mi_pipeline.render import lighting
    from mi_pipeline.render.freespace import FreeSpace

    recorded = known_emitters(run, scene)
    mode = cfg.lighting if cfg.lighting != "auto" else ("known" if recorded is not None else "estimate")
    if mode == "known":
        if recorded is None:
            gen = run.stage_info("generate")["config"].get("generator")
            raise RunError(f"{run.root}: the lighting of this '{gen}' generation is unknown; use --lighting estimate")
        return mode, recorded
    if recorded is None:
        space = FreeSpace(scene)
        recorded = lighting.interior(space) if space.is_room else {}
    return mode, estimate_emitters(recorded, cfg.env_res)


def lighting_summary(mode: str, fit: FitResult) -> dict:
    """refine.json's record of the lighting: the mode, per-view exposures and, when estimated, what was fitted."""
    out: dict = {"mode": mode, "exposure": [round(e, 5) for e in fit.exposure]}
    if fit.envmap is not None:
        h, w, _ = fit.envmap.shape
        out.update(envmap="envmap.exr", env_res=[w, h], envmap_mean=[round(float(x), 5) for x in fit.envmap.mean((0, 1))],
                   emitters={k: [round(x, 5) for x in v] for k, v in fit.emitters.items()})
    return out


def run_refine(run_root: str | Path, cfg: RefineConfig = RefineConfig(), progress: bool = True,
               force: bool = False) -> dict:
    """Fit RUN/atlas/ to the views and write RUN/refine/; returns the stage's summary (see refine.json)."""
    from mi_pipeline.atlas.rasterize import rasterize

    run = RunDir(run_root)
    inputs = {"bake": run.require("bake", "atlas/basecolor.png", force=force),
              "generate": run.require("generate", force=force)}
    config = dataclasses.asdict(cfg)
    key = hash_inputs({**config, "inputs": inputs})
    if run.is_current("refine", key):
        return json.loads((run.root / "refine" / "refine.json").read_text())
    with run.stage("refine", key, config, inputs) as tmp:
        t0, cpu0 = time.perf_counter(), time.process_time()
        scene = read_scene(run.scene_dir)
        mode, emitters = fit_lighting(run, scene, cfg)
        baked = read_maps(run.root / "atlas")
        atlas = MaterialAtlas(baked["basecolor"], baked["roughness"], baked["metallic"])
        seen = read_png(run.root / "atlas" / "coverage.png") > 0.5
        texels = rasterize(scene, atlas.roughness.shape[0])
        bar = tqdm(total=cfg.iters, desc="refine", disable=not progress, leave=False)

        def tick(it: int, loss: float) -> None:
            bar.set_postfix(loss=f"{loss:.5f}")
            bar.update(1)

        fit = fit_atlas(scene, atlas, seen, texels.part, fit_views(run, cfg.size), emitters, cfg.iters, cfg.spp, cfg.lr,
                        cfg.prior, cfg.max_depth, cfg.metallic_step, cfg.seed, mode == "estimate", cfg.light_lr,
                        cfg.search, cfg.coarse, tick)
        bar.close()
        out = tmp / "refine"
        out.mkdir()
        # Texels the fit left alone keep the baked file's bytes (an sRGB decode / encode round trip could move
        # them by one); the gutters take the refined charts' values, so bilinear lookups and mipmaps read them.
        for name, value, color in (("basecolor", fit.atlas.basecolor, True), ("roughness", fit.atlas.roughness, False),
                                   ("metallic", fit.atlas.metallic, False)):
            old = read_png(run.root / "atlas" / f"{name}.png", as_float=False)
            # Filled in linear values, as the bake fills its gutters, then encoded.
            filled = push_pull(value, texels.inside)
            new = to_uint8(linear_to_srgb(filled) if color else filled)
            kept = texels.inside & ~fit.changed
            write_png(out / f"{name}.png", np.where(kept[..., None] if old.ndim == 3 else kept, old, new))
        summary = {"iters": cfg.iters, "seconds": round(time.perf_counter() - t0, 2),
                   "cpu_seconds": round(time.process_time() - cpu0, 2),
                   "seconds_per_iter": round(fit.seconds_per_iter, 3), "views": len(read_cameras_file(run.cameras_path)),
                   "lighting": lighting_summary(mode, fit), "loss": [round(v, 6) for v in fit.loss],
                   "corrections": {str(k): v for k, v in fit.corrections.items()}}
        if fit.envmap is not None:
            write_exr(out / "envmap.exr", fit.envmap)
        (out / "refine.json").write_text(json.dumps(summary, indent=1))
    return summary
