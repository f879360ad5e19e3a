"""Refinement before / after on a shipped room: atlas accuracy at novel views, flicker, relit error, seconds.

Usage: .venv/bin/python bench/refine.py [--scene bedroom] [--prompt ...] [--iters 40] [--size 192] [--coarse 0.5]
       [--lighting known estimate] [--out DIR]
Runs the demo's settings once without refinement (the baked atlas), then refines two
copies of that run, one under the lights the render generator recorded (`--lighting
known`) and one pretending they are unknown (`--lighting estimate`), and re-renders their
relit frames; all three are scored by `evaluate` against GT.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from mi_pipeline.cli import DEMO_PROMPT
from mi_pipeline.configs import BakeConfig, EvaluateConfig, GenerateConfig, RefineConfig, RelightConfig, RunConfig, ViewsConfig
from mi_pipeline.evaluate.stage import run_evaluate
from mi_pipeline.pipeline import run_all
from mi_pipeline.refine.stage import run_refine
from mi_pipeline.render.relight_stage import run_relight

MAPS = ("basecolor", "roughness", "metallic")
LIGHTING = ("known", "estimate")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="bedroom")
    ap.add_argument("--prompt", default=DEMO_PROMPT)
    ap.add_argument("--iters", type=int, default=RefineConfig().iters)
    ap.add_argument("--size", type=int, default=RefineConfig().size)
    ap.add_argument("--coarse", type=float, default=RefineConfig().coarse, help="fraction of iterations at half size")
    ap.add_argument("--lighting", nargs="+", choices=LIGHTING, default=list(LIGHTING), help="the refinements to run")
    ap.add_argument("--out", type=Path, default=None, help="keep the runs here (default: a temporary folder)")
    args = ap.parse_args()
    root = args.out or Path(tempfile.mkdtemp())
    cfg = RunConfig(generate=GenerateConfig(prompt=args.prompt), views=ViewsConfig(res=(320, 320)), bake=BakeConfig(size=1024),
                    relight=RelightConfig(frames=12, env_frames=6, res=(256, 256)), evaluate=EvaluateConfig(flicker_frames=40))
    baked = root / "baked"
    run_all(args.scene, baked, cfg, progress=False)
    before = run_evaluate(baked, cfg.evaluate)
    after = {}
    for lighting in args.lighting:
        refined = root / f"refined_{lighting}"
        shutil.rmtree(refined, ignore_errors=True)
        shutil.copytree(baked, refined)
        info = run_refine(refined, RefineConfig(iters=args.iters, size=args.size, coarse=args.coarse, lighting=lighting), progress=True)
        run_relight(refined, cfg.relight, cfg.generate.seed)
        after[lighting] = run_evaluate(refined, cfg.evaluate)
        print(f"refine --lighting {lighting}: {info['iters']} iterations at {args.size} px "
              f"({args.coarse:.0%} of them at half size), {info['views']} views: "
              f"{info['seconds']:.1f} s wall, {info['cpu_seconds']:.1f} s CPU, "
              f"{info['seconds_per_iter'] / info['views']:.2f} s per iteration per view")
    print(f"{'':24s} {'baked':>9s} " + " ".join(f"{k:>9s} {'gain':>7s}" for k in args.lighting))
    rows = [(f"atlas {k} PSNR (dB)", lambda m, k=k: m["atlas"][k]["psnr"], lambda m, k=k: m["refined_atlas"][k]["psnr"])
            for k in MAPS]
    rows += [(f"flicker {k} (FLIP)", lambda m, k=k: m["flicker"]["atlas"][k]["mean"],
              lambda m, k=k: m["flicker"]["refine"][k]["mean"]) for k in MAPS]
    rows += [("relit PSNR (dB)", lambda m: m["relit"]["psnr"], lambda m: m["relit"]["psnr"]),
             ("relit FLIP", lambda m: m["relit"]["flip"], lambda m: m["relit"]["flip"])]
    for name, base, refined in rows:
        a = base(before)
        print(f"{name:24s} {a:9.4f} " + " ".join(f"{refined(after[k]):9.4f} {refined(after[k]) - a:+7.3f}" for k in args.lighting))


if __name__ == "__main__":
    main()
