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

    run_generate(args.run, args.generator, args.prompt, args.image_prompt, args.images, args.seed, args.light, args.spp)
    print(f"generate: {args.generator} views in {args.run}")


def _predict(args: argparse.Namespace) -> None:
    from mi_pipeline.svbrdf.stage import run_predict

    run = run_predict(args.run, args.predictor, args.weights, args.device)
    print(f"predict: {args.predictor}, {run.manifest()['stages']['predict']['ms_per_view']} ms per view")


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
    g.set_defaults(fn=_generate)

    pr = sub.add_parser("predict", help="per-view SVBRDF maps")
    pr.add_argument("run")
    pr.add_argument("--predictor", default="unet-rgb", help="unet-rgb | unet-rgb-nogeom | unet-hf | genpercept | oracle | baseline")
    pr.add_argument("--weights", help="weights file or folder (default: the shipped ones)")
    pr.add_argument("--device", default="cpu")
    pr.set_defaults(fn=_predict)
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
    except (ValueError, RunError, backend.BackendError, FileNotFoundError, ImportError) as e:
        print(f"mi-pipeline: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mi-pipeline: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
