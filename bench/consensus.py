"""Consensus across views in the bake, off vs on: atlas accuracy at novel views and flicker.

Usage: PYTHONPATH=. .venv/bin/python bench/consensus.py [--scenes bedroom kitchen] [--prompts demo|heldout]
       [--predictors unet-rgb baseline] [--settings off/part median/part ...] [--flicker-frames 40]
       [--schedule auto|paper|room] [--out DIR]
Per room and predictor, one run (the render generator, 320^2 views; the demo's prompt, or
with ``--prompts heldout`` each room's prompt of `bench/heldout.py`, whose rooms include those
written as modelling tools export them) is generated and predicted once, then baked into a
1024^2 atlas with each consensus setting and scored each time by the `evaluate` stage (its
metrics.json: atlas PSNR per map against the GT atlas from 4 novel views, mean FLIP flicker
along a fly-through).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import get_args

import numpy as np

from mi_pipeline.atlas.bake import BlendConfig
from mi_pipeline.atlas.stage import run_bake
from mi_pipeline.cli import DEMO_PROMPT
from mi_pipeline.configs import BakeConfig, EvaluateConfig, GenerateConfig, PredictConfig, Schedule, ViewsConfig
from mi_pipeline.evaluate.stage import run_evaluate
from mi_pipeline.generate.stage import run_generate
from mi_pipeline.render.views_stage import run_views
from mi_pipeline.svbrdf.stage import run_predict
from heldout import PROMPTS, room_spec

MAPS = ("basecolor", "roughness", "metallic")
SETTINGS = ("off/part", "median/part", "shrink/part", "median/chart")


def scores(metrics: dict) -> list[float]:
    """Atlas PSNR (dB) of the three maps, then mean flicker FLIP of roughness and metallic."""
    return ([metrics["atlas"][k]["psnr"] for k in MAPS]
            + [metrics["flicker"]["atlas"][k]["mean"] for k in ("roughness", "metallic")])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["bedroom", "kitchen"], choices=list(PROMPTS))
    ap.add_argument("--prompts", choices=("demo", "heldout"), default="demo")
    ap.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=SETTINGS, help="consensus/group to bake with")
    ap.add_argument("--predictors", nargs="+", default=["unet-rgb", "baseline"])
    ap.add_argument("--flicker-frames", type=int, default=40)
    ap.add_argument("--schedule", default="auto", choices=get_args(Schedule),
                    help="the views' schedule (auto: the room schedule for the tool rooms)")
    ap.add_argument("--out", type=Path, default=None, help="keep the runs here (default: a temporary folder)")
    args = ap.parse_args()
    root = args.out or Path(tempfile.mkdtemp())
    evaluate = EvaluateConfig(flicker_frames=args.flicker_frames)
    head = f"{'room':9s} {'predictor':9s} {'consensus':13s} {'PSNR bc':>8s} {'rough':>6s} {'metal':>6s} {'flick r':>8s} {'flick m':>8s}"
    print(head, flush=True)
    table: dict[str, list[list[float]]] = {s: [] for s in args.settings}
    for scene in args.scenes:
        for predictor in args.predictors:
            run = root / f"{scene}-{predictor}"
            run_views(room_spec(scene, root), run, ViewsConfig(res=(320, 320), schedule=args.schedule), progress=False)
            prompt = DEMO_PROMPT if args.prompts == "demo" else PROMPTS[scene]
            run_generate(run, GenerateConfig(prompt=prompt), progress=False)
            run_predict(run, PredictConfig(predictor=predictor), progress=False)
            for setting in args.settings:
                mode, group = setting.split("/")
                run_bake(run, BakeConfig(size=1024, blend=BlendConfig(consensus=mode, consensus_group=group)))
                row = scores(run_evaluate(run, evaluate))
                table[setting].append(row)
                print(f"{scene:9s} {predictor:9s} {mode + ' / ' + group:13s} "
                      f"{row[0]:8.2f} {row[1]:6.2f} {row[2]:6.2f} {row[3]:8.4f} {row[4]:8.4f}", flush=True)
    print(f"\nmean over {len(args.scenes)} rooms x {len(args.predictors)} predictors, gain vs {args.settings[0]}")
    off = np.mean(table[args.settings[0]], axis=0)
    for setting, rows in table.items():
        m = np.mean(rows, axis=0)
        print(f"{setting.replace('/', ' / '):13s} {m[0]:8.2f} {m[1]:6.2f} ({m[1] - off[1]:+.2f}) {m[2]:6.2f} ({m[2] - off[2]:+.2f})"
              f" {m[3]:8.4f} {m[4]:8.4f}")


if __name__ == "__main__":
    main()
