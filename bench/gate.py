"""The shipping gate of `scripts/train_default.sh` (its step 5): does the candidate replace the default?

The candidate ships (float16, with its calibration curves and part heads, replacing the old file) only where it is at
least as good as the previous default on every map of the val split (as step 4 scored it:
RUN/test_split-val-{previous,candidate}.json; the split its curves were fitted on, so this favours it
slightly), and, within ``MARGIN_DB``, on every per-view map of the rooms written as modelling tools
export them (`bench/tool_rooms.py`: geometry the training generator never draws; a fine-tune that
passed the val split lost 1.6-2.0 dB of roughness on two of them) and on their relit frames (the atlas
and the GT relit alike with the demo's turntable settings, PSNR against the GT frames: what a user sees). Tool-room figures are means
over the rooms; each room's are printed too. The test split stays for reporting.

The margin: three rooms under one generator seed do not resolve smaller differences. The same two
weights scored under seeds 11 and 12 gave mean per-view basecolor differences of -0.06 and +0.30 dB
(the model card), so a tool-room mean up to 0.1 dB below the previous weights' is a tie, not a loss.

Usage: PYTHONPATH=. .venv/bin/python bench/gate.py RUN SHIP_TO
RUN holds previous/ and candidate/ weights and step 4's figures; the tool-room runs go to RUN/tool-rooms.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from heldout import MAPS, score_rooms
from mi_pipeline.cli import DEMO_RELIGHT
from mi_pipeline.configs import PredictConfig
from mi_pipeline.svbrdf.calibration import CALIBRATION_KEYS
from mi_pipeline.svbrdf.modelio import load_model, save_model
from tool_rooms import WRITERS

NAMES = ("previous", "candidate")
# Columns of a score_rooms row with relighting: per-view maps, atlas maps, relit PSNR and FLIP.
COLUMNS = [f"view {k}" for k in MAPS] + [f"atlas {k}" for k in MAPS] + ["relit PSNR", "relit FLIP"]
GATED = ("view basecolor", "view roughness", "view metallic", "relit PSNR")
MARGIN_DB = 0.1  # how far below the previous weights a tool-room mean may be (see above)


def worse(val: dict[str, dict], tool: dict[str, list[list[float]]]) -> list[str]:
    """What the candidate is worse at than the previous weights: each val map (``val``: name -> map ->
    {"psnr": dB}, as bench/test_split.py --json writes it) and each gated column of the tool rooms'
    means (``tool``: name -> one score_rooms row per room) by more than ``MARGIN_DB``."""
    out = [f"val {k}" for k in MAPS if val["candidate"][k]["psnr"] < val["previous"][k]["psnr"]]
    mean = {w: np.mean(tool[w], axis=0) for w in NAMES}
    i = {c: COLUMNS.index(c) for c in GATED}
    return out + [f"tool-room {c}" for c in GATED if mean["candidate"][i[c]] < mean["previous"][i[c]] - MARGIN_DB]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("ship_to", type=Path)
    args = ap.parse_args()
    val = {w: json.loads((args.run / f"test_split-val-{w}.json").read_text())["unet-rgb"] for w in NAMES}
    rows = [(w, PredictConfig(weights=args.run / w / "unet-rgb-lite.safetensors")) for w in NAMES]
    rooms = list(WRITERS)
    tool = score_rooms(rooms, rows, args.run / "tool-rooms", relight=DEMO_RELIGHT)
    mean = {w: np.mean(tool[w], axis=0) for w in NAMES}
    print("| room | weights | " + " | ".join(COLUMNS) + " |\n" + "|---" * (2 + len(COLUMNS)) + "|")
    for i, room in enumerate(rooms + ["mean"]):
        for w in NAMES:
            row = tool[w][i] if room != "mean" else mean[w]
            print(f"| {room} | {w} | " + " | ".join(f"{x:.3f}" if c == "relit FLIP" else f"{x:.2f}"
                                                    for c, x in zip(COLUMNS, row)) + " |")
    for w in NAMES:
        print(f"{w}: tool-written rooms per view " + " / ".join(f"{x:.2f}" for x in mean[w][:3])
              + f" dB, relit {mean[w][COLUMNS.index('relit PSNR')]:.2f} dB")
    losses = worse(val, tool)
    if losses:
        print("kept the previous weights: the candidate is worse in " + ", ".join(losses))
        return
    ship(args.run / "candidate" / "unet-rgb-lite.safetensors", args.ship_to)
    print(f"shipped {args.ship_to}")


def ship(candidate: Path, ship_to: Path) -> None:
    """Write the ``candidate`` weights to ``ship_to`` as float16, with everything calibrate stored in them."""
    model, meta = load_model(candidate, "unet-rgb")
    save_model(model, ship_to, "unet-rgb", half=True, metadata={k: meta[k] for k in CALIBRATION_KEYS if k in meta})


if __name__ == "__main__":
    main()
