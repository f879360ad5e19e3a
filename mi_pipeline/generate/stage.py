"""The ``generate`` stage: fill RUN/views/NN/rgb.png and known.png in view order."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from mi_pipeline.generate.progressive import run_progressive
from mi_pipeline.generate.protocol import Generator, ViewConditions
from mi_pipeline.io.images import read_png, write_exr, write_png
from mi_pipeline.io.rundir import RunDir, hash_inputs
from mi_pipeline.io.scene_files import read_scene
from mi_pipeline.io.views import read_gbuffers, write_gt
from mi_pipeline.render import pathtrace
from mi_pipeline.render.stage import read_cameras_file

GENERATORS = ("render", "images", "diffusers")


def _read_images(paths: list[str]) -> list[np.ndarray]:
    """(H, W, 3) sRGB images in [0, 1] (grey images repeated to three channels)."""
    imgs = []
    for p in paths:
        if not Path(p).is_file():
            raise ValueError(f"{p}: no such image")
        img = read_png(p)
        imgs.append(img[..., :3] if img.ndim == 3 else np.repeat(img[..., None], 3, -1))
    return imgs


def run_generate(
    run_root: str | Path,
    generator: str = "render",
    prompt: str = "",
    image_prompt: str | None = None,
    images: list[str] | None = None,
    seed: int = 0,
    light: str = "room",
    spp: int = pathtrace.SPP,
    dilate_px: int = 4,
    diffusers_config: dict | None = None,
    export_conditions_to: str | Path | None = None,
    progress: bool = True,
    denoise: bool = True,
) -> RunDir:
    """Generate every view's rgb.png (and, for ``render``, its GT buffers) into ``run_root``.

    ``spp`` and ``denoise`` apply to the ``render`` generator: rgb.png is its denoised
    render (``denoise=False``: the raw one), rgb_hdr.exr always the raw HDR.

    With ``export_conditions_to``, only the ControlNet conditions (depth, lineart, inpaint
    masks) are written there, for external tools; the ``images`` generator reads the
    images made there back in.
    """
    if generator not in GENERATORS:
        raise ValueError(f"unknown generator '{generator}' (have: {', '.join(GENERATORS)})")
    run = RunDir(run_root)
    run.require("views", "cameras.json", "scene/mesh.ply")
    cams = read_cameras_file(run.cameras_path)
    config = {"generator": generator, "prompt": prompt, "image_prompt": image_prompt, "images": images, "seed": seed,
              "light": light, "spp": spp, "denoise": denoise, "dilate_px": dilate_px, "diffusers": diffusers_config}
    key = hash_inputs({**config, "views": run.manifest()["stages"]["views"]["key"]}, *(images or []), image_prompt)
    if run.is_current("generate", key):
        return run
    scene = read_scene(run.scene_dir)
    views = [ViewConditions(c, read_gbuffers(run.view_dir(c.name)), i) for i, c in enumerate(cams)]
    if export_conditions_to is not None:
        from mi_pipeline.generate.conditions import export_conditions

        export_conditions(views, export_conditions_to, dilate_px=dilate_px)
        return run
    gen: Generator
    if generator == "render":
        from mi_pipeline.generate.render_gen import RenderGenerator

        ip = read_png(image_prompt)[..., :3] if image_prompt else None
        gen = RenderGenerator(scene, prompt, ip, seed, light, spp, denoise=denoise)
    elif generator == "images":
        from mi_pipeline.generate.images_gen import ImagesGenerator

        if len(images or []) > len(views):
            raise ValueError(f"{len(images)} images given for {len(views)} views")
        gen = ImagesGenerator(_read_images(images or []))
    else:
        from mi_pipeline.generate.diffusers_gen import DiffusersGenerator

        gen = DiffusersGenerator(prompt=prompt, image_prompt=image_prompt, seed=seed, **(diffusers_config or {}))
    with run.stage("generate", key, config) as tmp:
        bar = tqdm(total=len(views), desc="generate", disable=not progress, leave=False)

        def save(i: int, out) -> None:
            d = tmp / "views" / views[i].camera.name
            d.mkdir(parents=True, exist_ok=True)
            write_png(d / "rgb.png", out.rgb)
            write_png(d / "known.png", out.known)
            name = views[i].camera.name
            if generator == "render":
                write_gt(d, gen.gt(views[i]))
                write_exr(d / "rgb_hdr.exr", gen.hdr[name])
            elif generator == "diffusers" and gen.features.get(name):
                from mi_pipeline.generate.hyperfeatures_hook import save_hyperfeatures

                save_hyperfeatures(d / "hyperfeatures.safetensors", gen.features[name], gen.feature_timesteps[name],
                                   len(gen.decoder_channels))
            bar.update(1)

        run_progressive(gen, views, dilate_px=dilate_px, on_view=save)
        bar.close()
        if generator == "render":
            gt = tmp / "gt"
            gt.mkdir()
            from mi_pipeline.io.views import write_maps

            a = gen.atlas
            write_maps(gt, {"basecolor": a.basecolor, "roughness": a.roughness, "metallic": a.metallic})
            (gt / "materials.json").write_text(json.dumps(
                {"light": light, "exposure": gen.exposure,
                 "parts": {k: {"material": v.material, "tint": list(v.tint), "scale": v.scale} for k, v in gen.assignment.items()}},
                indent=2))
    return run
