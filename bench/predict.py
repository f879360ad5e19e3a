"""Milliseconds per 512² view for each SVBRDF predictor and preset (median after warm-up).

Usage: .venv/bin/python bench/predict.py [--res 512] [--repeats 5] [--device cpu|cuda] [--paper]
Predictors whose weights are not on disk are listed as unavailable.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from timing import timed

from mi_pipeline.materials.vocab import PART_CATEGORIES
from mi_pipeline.registry import PREDICTORS
from mi_pipeline.svbrdf.modelio import build_model
from mi_pipeline.svbrdf.predictors import ViewInput, get_predictor
from mi_pipeline.svbrdf.unet import count_parameters


def view(res: int, seed: int = 0, grid: int = 6) -> ViewInput:
    """A random (res, res) view with GT maps, so that every predictor can run on it, and a ``grid`` x
    ``grid`` of parts with categories (a furnished room's view shows about as many), so that the part
    heads of weights that carry them run too."""
    rng = np.random.default_rng(seed)
    n = rng.normal(size=(res, res, 3)).astype(np.float32)
    rgb = rng.uniform(size=(res, res, 3)).astype(np.float32)
    depth = rng.uniform(1, 5, (res, res)).astype(np.float32)
    gt = {"basecolor": rgb, "roughness": depth / 5, "metallic": depth / 5}
    cell = np.arange(res) * grid // res
    parts = (cell[:, None] * grid + cell[None, :] + 1).astype(np.int64)
    categories = tuple(PART_CATEGORIES[k % len(PART_CATEGORIES)] for k in range(grid * grid))
    return ViewInput(rgb, depth, n / np.linalg.norm(n, axis=-1, keepdims=True), np.ones((res, res), bool), gt,
                     parts=parts, categories=categories)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--res", type=int, default=512)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--paper", action="store_true", help="also time the paper preset (about 100 s per 512² view on 2 cores)")
    args = ap.parse_args()
    v = view(args.res)
    print(f"{args.res}x{args.res}, device {args.device}, torch threads {torch.get_num_threads()}")
    print(f"{'predictor':24s} {'params':>10s} {'first':>9s} {'ms/view':>9s}")
    for name in PREDICTORS.names():
        if "hyperfeatures" in PREDICTORS.get(name).inputs:
            print(f"{name:24s} unavailable (needs diffusion hyperfeatures)")
            continue
        try:
            p = get_predictor(name, device=args.device)
        except (FileNotFoundError, ImportError, ValueError) as e:
            print(f"{name:24s} unavailable ({str(e).splitlines()[0][:60]})")
            continue
        first, med = timed(lambda: p.predict(v), args.repeats, warmup=1)
        model = getattr(p, "model", None)
        params = f"{count_parameters(model) / 1e6:.1f}M" if model is not None else "-"
        print(f"{name:24s} {params:>10s} {first * 1000:8.0f}  {med * 1000:8.1f}")
    # Untrained presets: forward time of the architecture alone (random weights).
    for arch, preset in (("unet-rgb", "lite"),) + ((("unet-rgb", "paper"),) if args.paper else ()):
        model = build_model(arch, preset).eval().to(args.device)
        x = torch.zeros(1, 7, args.res, args.res, device=args.device)
        with torch.inference_mode():
            first, med = timed(lambda: model(x), 1 if preset == "paper" else args.repeats, warmup=1)
        print(f"{arch + ' ' + preset + ' (forward)':24s} {count_parameters(model) / 1e6:9.1f}M {first * 1000:8.0f}  {med * 1000:8.1f}")


if __name__ == "__main__":
    main()
