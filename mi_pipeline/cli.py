"""The ``mi-pipeline`` command: one subcommand per stage, no logic of its own."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def _scene_list(args: argparse.Namespace) -> None:
    from mi_pipeline.scene.procedural import SCENES

    for name, fn in SCENES.items():
        print(f"{name:12s} {fn.__doc__.strip().splitlines()[0]}")


def _scene_export(args: argparse.Namespace) -> None:
    from mi_pipeline.export.scene_file import write_scene_file
    from mi_pipeline.scene.procedural import SCENES
    from mi_pipeline.scene.unwrap import unwrap

    if args.name not in SCENES:
        raise ValueError(f"unknown scene '{args.name}' (have: {', '.join(SCENES)})")
    scene, _ = unwrap(SCENES[args.name](args.seed))
    write_scene_file(args.out, scene)
    print(args.out)


def _views(args: argparse.Namespace) -> None:
    from mi_pipeline.render.stage import run_views

    run = run_views(args.scene, args.out, args.cameras, tuple(args.res) if args.res else None, args.seed)
    print(f"views: {len(run.view_names())} views in {run.root}")


def _generate(args: argparse.Namespace) -> None:
    from mi_pipeline.generate.stage import run_generate

    diffusers = {k: v for k, v in (("model_dir", args.model_dir), ("steps", args.steps)) if v is not None}
    if args.hyperfeatures:
        diffusers["hyperfeatures"] = True
    run_generate(args.run, args.generator, args.prompt, args.image_prompt, args.images, args.seed, args.light, args.spp,
                 diffusers_config=diffusers or None, export_conditions_to=args.export_conditions)
    if args.export_conditions:
        print(f"generate: ControlNet conditions in {args.export_conditions}")
    else:
        print(f"generate: {args.generator} views in {args.run}")


def _predict(args: argparse.Namespace) -> None:
    from mi_pipeline.svbrdf.stage import run_predict

    run = run_predict(args.run, args.predictor, args.weights, args.device)
    print(f"predict: {args.predictor}, {run.manifest()['stages']['predict']['ms_per_view']} ms per view")


def _bake(args: argparse.Namespace) -> None:
    from mi_pipeline.atlas.stage import run_bake

    run = run_bake(args.run, args.backend, args.size)
    print(f"bake: {args.backend} {args.size}² atlas in {run.root / 'atlas'}")


def _export(args: argparse.Namespace) -> None:
    from mi_pipeline.export.stage import run_export

    run = run_export(args.run)
    print(f"export: {run.root / 'export' / 'scene.glb'}")


def _relight(args: argparse.Namespace) -> None:
    from mi_pipeline.render.relight import RelightConfig
    from mi_pipeline.render.relight_stage import run_relight

    run = run_relight(args.run, RelightConfig(frames=args.frames, width=args.res, height=args.res, spp=args.spp))
    print(f"relight: {run.root / 'relit'}")


def _evaluate(args: argparse.Namespace) -> None:
    from mi_pipeline.evaluate.report import write_report
    from mi_pipeline.evaluate.stage import format_table, run_evaluate

    print(format_table(run_evaluate(args.run, args.flicker_frames, args.flicker_res)))
    print(f"report: {write_report(args.run)}")


def _run(args: argparse.Namespace) -> None:
    from mi_pipeline.pipeline import RunConfig, run_all

    cfg = RunConfig(prompt=args.prompt, generator=args.generator, predictor=args.predictor, res=args.res, spp=args.spp,
                    atlas_size=args.atlas_size, seed=args.seed, light=args.light, images=args.images,
                    image_prompt=args.image_prompt, weights=args.weights)
    run = run_all(args.scene, args.out, cfg)
    print(f"glb:       {run.root / 'export' / 'scene.glb'}")
    print(f"turntable: {run.root / 'relit' / 'turntable_light.mp4'}")
    print(f"report:    {run.root / 'report.html'}")


def _dataset(args: argparse.Namespace) -> None:
    from mi_pipeline.dataset.generate import generate_dataset

    generate_dataset(args.out, scenes=args.scenes, views_per_scene=args.views_per_scene, res=args.res, seed=args.seed,
                     spp=args.spp, workers=args.workers, ray=args.ray, atlas_size=args.atlas_size)


def _benchmark(args: argparse.Namespace) -> None:
    from mi_pipeline.evaluate.benchmark import run_args

    run_args(args)


def _train(args: argparse.Namespace) -> None:
    from mi_pipeline.svbrdf.train import TrainConfig, train

    cfg = TrainConfig(data=args.data, out=args.out, arch=args.arch, preset=args.preset, epochs=args.epochs,
                      max_steps=args.max_steps, batch_size=args.batch_size, lr=args.lr, crop=args.crop, seed=args.seed,
                      lr_schedule=args.lr_schedule, roughness_ssim=args.roughness_ssim, init=args.init,
                      device=args.device)
    print(train(cfg))


DEMO_PROMPT = "white marble floor, walnut furniture, blue linen bed, golden vase, sage walls"


def _demo(args: argparse.Namespace) -> None:
    import dataclasses

    from mi_pipeline.pipeline import RunConfig, run_all
    from mi_pipeline.render.relight import RelightConfig
    from mi_pipeline.svbrdf.modelio import default_weights_path

    predictor = "unet-rgb" if default_weights_path("unet-rgb").is_file() else "baseline"
    if predictor == "baseline":
        print("demo: no trained unet-rgb weights shipped; predicting with the baseline")
    # Shorter than a full run's turntable and flicker fly-through, so the demo takes minutes.
    cfg = RunConfig(prompt=DEMO_PROMPT, predictor=predictor, res=320, spp=32, atlas_size=1024,
                    relight=dataclasses.replace(RelightConfig(), frames=12, env_frames=6, width=256, height=256),
                    flicker_frames=40)
    run = run_all("bedroom", args.out, cfg)
    print(f"glb:       {run.root / 'export' / 'scene.glb'}")
    print(f"turntable: {run.root / 'relit' / 'turntable_light.mp4'}")
    print(f"report:    {run.root / 'report.html'}")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mi-pipeline", description="Relightable SVBRDF atlases for 3D scenes from a prompt.")
    p.add_argument("--variant", help="Mitsuba variant (default: cuda_ad_rgb if a GPU works, else llvm_ad_rgb)")
    sub = p.add_subparsers(dest="command", required=True)

    sc = sub.add_parser("scene", help="shipped scenes").add_subparsers(dest="scene_cmd", required=True)
    sc.add_parser("list", help="list the shipped scenes").set_defaults(fn=_scene_list)
    se = sc.add_parser("export", help="export a shipped scene's geometry (glb/obj/ply)")
    se.add_argument("name")
    se.add_argument("out")
    se.add_argument("--seed", type=int, default=0)
    se.set_defaults(fn=_scene_export)

    v = sub.add_parser("views", help="scene + cameras + G-buffers into RUN")
    v.add_argument("scene", help="a shipped scene name or a mesh / Mitsuba XML file")
    v.add_argument("--out", required=True, help="run directory")
    v.add_argument("--cameras", help="cameras.json to use as is (default: the 5-view schedule)")
    v.add_argument("--res", type=int, nargs=2, metavar=("W", "H"), help="image size of every view")
    v.add_argument("--seed", type=int, default=0)
    v.set_defaults(fn=_views)

    g = sub.add_parser("generate", help="generate every view's image (progressive reproject + inpaint)")
    g.add_argument("run")
    g.add_argument("--generator", default="render", help="render (default, offline) | images | diffusers")
    g.add_argument("--prompt", default="", help='e.g. "white marble floor, walnut furniture, golden vase"')
    g.add_argument("--image-prompt", help="an example image whose palette and gloss pick the materials")
    g.add_argument("--images", nargs="+", help="images for the images generator (view 00 first)")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--light", default="room", help="lighting preset of the render generator: room | envmap")
    g.add_argument("--spp", type=int, default=64, help="samples per pixel of the render generator")
    g.add_argument("--model-dir", help="diffusers: local Stable Diffusion 1.5 folder (default: $MI_PIPELINE_MODELS/sd15)")
    g.add_argument("--steps", type=int, help="diffusers: denoising steps (default 30)")
    g.add_argument("--hyperfeatures", action="store_true", help="diffusers: store decoder features for unet-hf")
    g.add_argument("--export-conditions", metavar="DIR", help="write depth / lineart / inpaint masks for ComfyUI or A1111 and stop")
    g.set_defaults(fn=_generate)

    pr = sub.add_parser("predict", help="per-view SVBRDF maps")
    pr.add_argument("run")
    pr.add_argument("--predictor", default="unet-rgb", help="unet-rgb | unet-rgb-nogeom | unet-hf | genpercept | oracle | baseline")
    pr.add_argument("--weights", help="weights file or folder (default: the shipped ones)")
    pr.add_argument("--device", default="cpu")
    pr.set_defaults(fn=_predict)

    b = sub.add_parser("bake", help="merge the per-view maps into one texture atlas")
    b.add_argument("run")
    b.add_argument("--backend", default="drjit", help="drjit (default) | meshlab (reference; extra 'meshlab')")
    b.add_argument("--size", type=int, default=2048, help="atlas size in texels")
    b.set_defaults(fn=_bake)

    e = sub.add_parser("export", help="glb / obj / Mitsuba xml of the baked atlas")
    e.add_argument("run")
    e.set_defaults(fn=_export)

    rl = sub.add_parser("relight", help="relit turntables of the baked atlas (and GT)")
    rl.add_argument("run")
    rl.add_argument("--frames", type=int, default=16)
    rl.add_argument("--res", type=int, default=320)
    rl.add_argument("--spp", type=int, default=16)
    rl.set_defaults(fn=_relight)

    ev = sub.add_parser("evaluate", help="accuracy against GT, relit error, report.html")
    ev.add_argument("run")
    ev.add_argument("--flicker-frames", type=int, default=100, help="fly-through frames of the atlas flicker")
    ev.add_argument("--flicker-res", type=int, default=256, help="their size in pixels (square)")
    ev.set_defaults(fn=_evaluate)

    r = sub.add_parser("run", help="all stages")
    r.add_argument("scene")
    r.add_argument("--out", required=True)
    r.add_argument("--prompt", default="")
    r.add_argument("--generator", default="render")
    r.add_argument("--predictor", default="unet-rgb")
    r.add_argument("--weights")
    r.add_argument("--images", nargs="+")
    r.add_argument("--image-prompt")
    r.add_argument("--res", type=int, default=384)
    r.add_argument("--spp", type=int, default=32)
    r.add_argument("--atlas-size", type=int, default=2048)
    r.add_argument("--light", default="room")
    r.add_argument("--seed", type=int, default=0)
    r.set_defaults(fn=_run)

    ds = sub.add_parser("dataset", help="render a ground-truth training dataset")
    ds.add_argument("--out", required=True)
    ds.add_argument("--scenes", type=int, default=40)
    ds.add_argument("--views-per-scene", type=int, default=6)
    ds.add_argument("--res", type=int, default=128)
    ds.add_argument("--spp", type=int, default=32)
    ds.add_argument("--seed", type=int, default=0)
    ds.add_argument("--workers", type=int, default=1)
    ds.add_argument("--atlas-size", type=int, default=512, help="material atlas size in texels")
    ds.add_argument("--ray", help="run on a Ray cluster: auto, local or an address")
    ds.set_defaults(fn=_dataset)

    t = sub.add_parser("train", help="train an SVBRDF predictor")
    t.add_argument("--data", required=True)
    t.add_argument("--out", default="runs/train")
    t.add_argument("--arch", default="unet-rgb")
    t.add_argument("--preset", default="lite")
    t.add_argument("--epochs", type=int, default=10)
    t.add_argument("--max-steps", type=int)
    t.add_argument("--batch-size", type=int, default=8)
    t.add_argument("--lr", type=float, default=1e-4)
    t.add_argument("--lr-schedule", default="constant", choices=("constant", "cosine"),
                   help="cosine: 2%% warmup, then decay to 0 at --max-steps")
    t.add_argument("--crop", type=int, default=128)
    t.add_argument("--roughness-ssim", type=float, default=0.0,
                   help="weight of a (1 - SSIM) roughness term, relative to its L1 (0: the paper's loss)")
    t.add_argument("--init", help="weights to fine-tune from (.safetensors of the same arch and preset)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--device", default="auto")
    t.set_defaults(fn=_train)

    from mi_pipeline.evaluate.benchmark import add_arguments

    bm = sub.add_parser("benchmark", help="the paper's accuracy and consistency tables for SVBRDF predictors")
    add_arguments(bm)
    bm.set_defaults(fn=_benchmark)

    dm = sub.add_parser("demo", help="the shipped demo: bedroom textured from a prompt, end to end")
    dm.add_argument("--out", default="runs/demo")
    dm.set_defaults(fn=_demo)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; bad input ends with one line on stderr and exit status 2."""
    args = build_parser().parse_args(argv)
    from mi_pipeline import backend
    from mi_pipeline.io.rundir import RunError

    if args.variant:
        backend.set_variant(args.variant)
    try:
        args.fn(args)
    except (ValueError, RunError, backend.BackendError, FileNotFoundError, ImportError, OSError) as e:
        print(f"mi-pipeline: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mi-pipeline: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
