"""Predictors on rooms and prompts written for this check (not the demo's, not tuned): per-view
accuracy and the baked atlas at novel views, each predictor's margin over the baseline.

Usage: PYTHONPATH=. .venv/bin/python bench/heldout.py [--rooms bedroom kitchen livingroom bathroom lounge cafe den diner kids]
       [--predictors unet-rgb baseline] [--weights NAME=FILE ...] [--seed 11] [--schedule auto|paper|room] [--out DIR]

The rooms are the four shipped ones and five written as modelling tools export them
(`bench/tool_rooms.py`: a 3ds Max OBJ lounge, a Blender glb cafe, a SketchUp OBJ den, an
Omniverse-style USD kitchen-diner and a SketchUp COLLADA child's bedroom,
whose geometry the training generator never draws). Per room, one run (the render generator with the room's
prompt below, seed ``--seed``, 320² views) is generated once; each predictor then predicts,
bakes a 1024² atlas and is scored by the `evaluate` stage (its metrics.json: mean per-view PSNR
on covered pixels, atlas PSNR against the GT atlas from 4 novel views; no flicker).
``--weights NAME=FILE`` adds a row NAME: unet-rgb with those weights (e.g. a training
candidate). The procedural rooms of the training data are drawn by `dataset.rooms` from other
seeds and prompts, so these rooms' materials were never seen.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path
from typing import get_args

import numpy as np

from mi_pipeline.atlas.stage import run_bake
from mi_pipeline.configs import BakeConfig, EvaluateConfig, GenerateConfig, PredictConfig, Schedule, ViewsConfig
from mi_pipeline.evaluate.stage import run_evaluate
from mi_pipeline.generate.stage import run_generate
from mi_pipeline.render.relight import RelightConfig
from mi_pipeline.render.relight_stage import run_relight
from mi_pipeline.render.views_stage import run_views
from mi_pipeline.svbrdf.stage import run_predict
from tool_rooms import WRITERS

MAPS = ("basecolor", "roughness", "metallic")
PROMPTS = {
    "bedroom": "dark walnut floor, pale green walls, brass lamp, linen bedding, white lacquered wardrobe",
    "kitchen": "black slate floor, white tiled walls, stainless steel fridge and oven, oak table and chairs",
    "livingroom": "grey concrete floor, chrome floor lamp, brown leather sofa, glossy black tv stand",
    "bathroom": "white marble floor, chrome towel rail, ceramic basin, pale blue walls, cotton towel",
    "lounge": "scandinavian living room: light oak parquet floor, white painted walls, grey wool sofa, "
              "glass coffee table, chrome floor lamp, oak shelf, black tv",
    "cafe": "cosy coffee shop: terracotta tiled floor, warm white walls, dark walnut counter with a white "
            "marble top, red chairs, brass pendant lamps, black chalkboard",
    "den": "a writer's study: dark stained wood floor, deep green walls, cherry desk with steel legs, black "
           "leather office chair, brass floor lamp with a white shade, grey wool rug, green velvet armchair",
    "diner": "a scandinavian kitchen-diner: white lacquered cabinets, a stainless steel fridge, butcher block oak "
             "countertop, terracotta tile floor, copper pendant lamps, pale blue walls, black metal stools, a light "
             "oak dining table and bench",
    "kids": "a child's bedroom: light oak floorboards, pale yellow walls, a pine bed with a blue duvet, a cherry desk "
            "with steel legs, red plastic chairs, a chrome desk lamp, a pink rug, a white bookshelf",
}
SHIPPED = ("bedroom", "kitchen", "livingroom", "bathroom")


def scores(metrics: dict) -> list[float]:
    """Per-view mean PSNR of the three maps, then the atlas's at novel views (dB); then, where the run
    was relit, the relit frames' PSNR (dB) and FLIP against the GT frames."""
    out = [metrics["mean"][k]["psnr"] for k in MAPS] + [metrics["atlas"][k]["psnr"] for k in MAPS]
    return out + ([metrics["relit"]["psnr"], metrics["relit"]["flip"]] if "relit" in metrics else [])


def room_spec(room: str, root: Path) -> str:
    """What `views` reads for ``room``: a shipped room's name, or a tool room's file written under ``root``/files."""
    return str(WRITERS[room](root / "files")) if room in WRITERS else room


def score_rooms(rooms: list[str], rows: list[tuple[str, PredictConfig]], root: Path, seed: int = 11,
                echo: bool = False, relight: RelightConfig | None = None, schedule: str = "auto") -> dict[str, list[list[float]]]:
    """Row name -> one :func:`scores` list per room (in ``rooms``' order); the runs go under ``root``.
    With ``relight``, each run is also relit (atlas and GT alike) and its relit error scored. ``schedule``:
    the views' (:class:`~mi_pipeline.configs.ViewsConfig`; auto gives the tool rooms the room schedule)."""
    table: dict[str, list[list[float]]] = {name: [] for name, _ in rows}
    for room in rooms:
        base = root / room
        run_views(room_spec(room, root), base, ViewsConfig(res=(320, 320), schedule=schedule), progress=False)
        run_generate(base, GenerateConfig(prompt=PROMPTS[room], seed=seed), progress=False)
        for name, predict in rows:
            run = root / f"{room}-{name}"
            shutil.rmtree(run, ignore_errors=True)
            shutil.copytree(base, run)
            run_predict(run, predict, progress=False)
            run_bake(run, BakeConfig(size=1024))
            if relight is not None:
                run_relight(run, relight)
            table[name].append(scores(run_evaluate(run, EvaluateConfig(flicker_frames=0))))
            if echo:
                print(f"{room:11s} {name:11s} " + " ".join(f"{x:11.2f}" for x in table[name][-1]), flush=True)
    return table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rooms", nargs="+", default=list(PROMPTS), choices=list(PROMPTS))
    ap.add_argument("--predictors", nargs="+", default=["unet-rgb", "baseline"])
    ap.add_argument("--weights", nargs="+", default=[], metavar="NAME=FILE", help="a unet-rgb row with these weights")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--schedule", default="auto", choices=get_args(Schedule), help="the views' schedule")
    ap.add_argument("--out", type=Path, default=None, help="keep the runs here (default: a temporary folder)")
    args = ap.parse_args()
    rows = [(p, PredictConfig(predictor=p)) for p in args.predictors]
    rows += [(name, PredictConfig(weights=Path(file))) for name, file in (w.split("=", 1) for w in args.weights)]
    print(f"{'room':11s} {'predictor':11s} " + " ".join(f"{'view ' + k[:5]:>11s}" for k in MAPS)
          + " " + " ".join(f"{'atlas ' + k[:5]:>11s}" for k in MAPS), flush=True)
    table = score_rooms(args.rooms, rows, args.out or Path(tempfile.mkdtemp()), args.seed, echo=True,
                        schedule=args.schedule)
    groups = [("the shipped rooms", [r in SHIPPED for r in args.rooms]),
              ("the tool-written rooms", [r not in SHIPPED for r in args.rooms])]
    for label, keep in groups:
        if not any(keep):
            continue
        print(f"\nmean over {label} ({sum(keep)})" + (", margin over the baseline" if "baseline" in table else ""))
        ref = np.mean(np.compress(keep, table["baseline"], axis=0), axis=0) if "baseline" in table else None
        for name, vals in table.items():
            m = np.mean(np.compress(keep, vals, axis=0), axis=0)
            cells = [f"{x:6.2f}" + (f" ({x - r:+.2f})" if ref is not None and name != "baseline" else "")
                     for x, r in zip(m, ref if ref is not None else m)]
            print(f"{name:11s} " + " ".join(cells))


if __name__ == "__main__":
    main()
