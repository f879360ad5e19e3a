"""Refinement before / after on a shipped room: atlas accuracy at novel views, flicker, relit error, seconds.

Usage: .venv/bin/python bench/refine.py [--scene bedroom] [--prompt ...] [--iters 40] [--size 192] [--out DIR]
Runs the demo's settings once without refinement (the baked atlas), then refines a copy
of that run and re-renders its relit frames; both are scored by `evaluate` against GT.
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="bedroom")
    ap.add_argument("--prompt", default=DEMO_PROMPT)
    ap.add_argument("--iters", type=int, default=RefineConfig().iters)
    ap.add_argument("--size", type=int, default=RefineConfig().size)
    ap.add_argument("--out", type=Path, default=None, help="keep the two runs here (default: a temporary folder)")
    args = ap.parse_args()
    root = args.out or Path(tempfile.mkdtemp())
    cfg = RunConfig(generate=GenerateConfig(prompt=args.prompt), views=ViewsConfig(res=(320, 320)), bake=BakeConfig(size=1024),
                    relight=RelightConfig(frames=12, env_frames=6, res=(256, 256)), evaluate=EvaluateConfig(flicker_frames=40))
    baked, refined = root / "baked", root / "refined"
    run_all(args.scene, baked, cfg, progress=False)
    shutil.rmtree(refined, ignore_errors=True)
    shutil.copytree(baked, refined)
    info = run_refine(refined, RefineConfig(iters=args.iters, size=args.size), progress=True)
    run_relight(refined, cfg.relight, cfg.generate.seed)
    before, after = (run_evaluate(r, cfg.evaluate) for r in (baked, refined))
    print(f"refine: {info['iters']} iterations at {args.size} px, {info['views']} views: {info['seconds']:.1f} s, "
          f"{info['seconds_per_iter'] / info['views']:.2f} s per iteration per view")
    print(f"{'':24s} {'baked':>9s} {'refined':>9s} {'gain':>7s}")
    rows = [(f"atlas {k} PSNR (dB)", before["atlas"][k]["psnr"], after["refined_atlas"][k]["psnr"]) for k in MAPS]
    rows += [(f"flicker {k} (FLIP)", before["flicker"]["atlas"][k]["mean"], after["flicker"]["refine"][k]["mean"]) for k in MAPS]
    rows += [("relit PSNR (dB)", before["relit"]["psnr"], after["relit"]["psnr"]),
             ("relit FLIP", before["relit"]["flip"], after["relit"]["flip"])]
    for name, a, b in rows:
        print(f"{name:24s} {a:9.4f} {b:9.4f} {b - a:+7.3f}")


if __name__ == "__main__":
    main()
