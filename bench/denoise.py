"""Quality per second of path tracing: raw 64 spp against OIDN-denoised N spp.

For two shipped rooms (seeded materials, ``room`` lighting, their first view), mean FLIP
(LDR, of the tonemapped sRGB frames) against a high-spp raw reference, with the seconds of
each setting (median of warm runs: rendering + denoising). The reference is accumulated in
passes of 64 spp with distinct seeds and cached under .cache/bench_denoise/ (it takes
minutes on 2 cores). ``--oidn`` compares OIDN's filter qualities (``high``, ``balanced``,
``fast``, each optionally ``+clean``: guides taken as noise-free, not prefiltered) on the
same renders (one render per spp and path setting); a denoised setting's seconds are the
render's (path tracing and guides) plus its own filter's. ``--samplers`` and ``--rr-depths``
compare Mitsuba's pixel samplers and the bounce where Russian roulette starts,
``--raw-samplers`` and ``--raw-rr-depths`` those of the raw settings (times and "beats raw"
are against the first; the reference uses the defaults).

Usage: PYTHONPATH=. .venv/bin/python bench/denoise.py [--res 512] [--ref-spp 1024]
           [--scenes bedroom kitchen] [--spp 2 4 8 16 32] [--raw-spp 64] [--depths 6]
           [--rr-depths 2 5] [--samplers multijitter independent]
           [--raw-samplers multijitter independent] [--raw-rr-depths 2 5]
           [--oidn high fast high+clean] [--repeats 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from timing import timed

from mi_pipeline.generate.render_gen import RenderGenerator
from mi_pipeline.render import lighting, mitsuba_scene, pathtrace
from mi_pipeline.scene.procedural import SCENES
from mi_pipeline.scene.unwrap import unwrap

_PASS_SPP = 64
_CACHE = Path(__file__).resolve().parents[1] / ".cache" / "bench_denoise"


def reference(gen: RenderGenerator, cam, spp: int, key: str) -> np.ndarray:
    """(H, W, 3) raw HDR at ``spp`` samples per pixel: the mean of passes of 64 spp (cached)."""
    path = _CACHE / f"{key}.npy"
    if path.is_file():
        return np.load(path)
    passes = max(1, spp // _PASS_SPP)
    acc = np.zeros((cam.height, cam.width, 3), np.float64)
    for p in range(passes):
        # Seeds far from the settings' own (0): the reference shares no noise with them.
        acc += pathtrace.trace(gen.mi_scene, cam, _PASS_SPP, 10_000 + p, denoise=False).raw
    ref = (acc / passes).astype(np.float32)
    _CACHE.mkdir(parents=True, exist_ok=True)
    np.save(path, ref)
    return ref


def mean_flip(ref_srgb: np.ndarray, test_srgb: np.ndarray) -> float:
    """Mean LDR FLIP of two (H, W, 3) sRGB images in [0, 1]."""
    import flip_evaluator as flip

    _, mean, _ = flip.evaluate(ref_srgb, test_srgb, "LDR", inputsRGB=True, applyMagma=False, computeMeanError=True,
                               parameters={"ppd": 67})
    return float(mean)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["bedroom", "kitchen"])
    ap.add_argument("--res", type=int, default=512)
    ap.add_argument("--ref-spp", type=int, default=1024)
    ap.add_argument("--spp", type=int, nargs="+", default=[2, 4, 8, 16, 32], help="denoised settings")
    ap.add_argument("--raw-spp", type=int, default=64, help="the raw setting to beat")
    ap.add_argument("--depths", type=int, nargs="+", default=[pathtrace.MAX_DEPTH],
                    help="max_depth of the denoised settings (the reference and raw keep the default)")
    ap.add_argument("--rr-depths", type=int, nargs="+", default=[pathtrace.RR_DEPTH],
                    help="bounce where Russian roulette starts in the denoised settings")
    ap.add_argument("--samplers", nargs="+", default=[mitsuba_scene.SAMPLER],
                    help="Mitsuba pixel samplers of the denoised settings (independent, multijitter, ...)")
    ap.add_argument("--raw-samplers", nargs="+", default=[mitsuba_scene.SAMPLER], help="pixel samplers of the raw settings")
    ap.add_argument("--raw-rr-depths", type=int, nargs="+", default=[pathtrace.RR_DEPTH], help="rr_depth of the raw settings")
    ap.add_argument("--oidn", nargs="+", default=["high"],
                    help="OIDN settings of the denoised renders: high, balanced or fast, each optionally +clean")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--out", default=None, help="write denoise.json and the frames (PNG) here")
    args = ap.parse_args()
    for oidn in args.oidn:
        quality, _, extra = oidn.partition("+")
        if quality not in ("high", "balanced", "fast") or extra not in ("", "clean"):
            ap.error(f"--oidn {oidn}: use high, balanced or fast, optionally +clean")
    from mi_pipeline import backend
    from mi_pipeline.io.images import write_png

    out = Path(args.out) if args.out else None
    if out:
        out.mkdir(parents=True, exist_ok=True)
    full, rr, sampler = pathtrace.MAX_DEPTH, pathtrace.RR_DEPTH, mitsuba_scene.SAMPLER
    # (kind, spp, max_depth, rr_depth, sampler, OIDN setting)
    settings = [("raw", args.raw_spp, full, r, s, "high") for s in args.raw_samplers for r in args.raw_rr_depths] + [
        ("denoised", n, d, r, s, q) for q in args.oidn for s in args.samplers for r in args.rr_depths
        for d in args.depths for n in args.spp]

    def label(kind: str, n: int, depth: int, rr_depth: int, samp: str, oidn: str) -> str:
        return (f"{kind} {n} spp" + ("" if depth == full else f", max_depth {depth}")
                + ("" if rr_depth == rr else f", rr_depth {rr_depth}") + ("" if samp == sampler else f", {samp}")
                + ("" if oidn == "high" or kind == "raw" else f", OIDN {oidn}"))

    rows: dict[str, dict] = {label(*s): {"flip": [], "s": []} for s in settings}
    print(f"{len(args.scenes)} rooms at {args.res}², reference {args.ref_spp} spp, variant {backend.variant()}, "
          f"{os.cpu_count()} cores; defaults max_depth {full}, rr_depth {rr}, sampler {sampler}")
    for name in args.scenes:
        scene, _ = unwrap(SCENES[name](0))
        gen = RenderGenerator(scene, "", seed=0)
        cam = scene.first_view.with_size(args.res, args.res)
        ref = lighting.tonemap(reference(gen, cam, args.ref_spp, f"{name}_{args.res}_{args.ref_spp}_{backend.variant()}"),
                               gen.exposure)
        if out:
            write_png(out / f"{name}_reference.png", ref)
        # One render (and its timing) per spp and path setting: the OIDN variants re-filter the same pixels.
        renders: dict[tuple, tuple[pathtrace.Traced, float]] = {}
        for kind, n, depth, rr_depth, samp, oidn in settings:
            denoise = kind == "denoised"
            key = (kind, n, depth, rr_depth, samp)
            if key not in renders:
                def render():
                    return pathtrace.trace(gen.mi_scene, cam, n, 0, denoise, depth, rr_depth, samp)

                traced = render()
                _, seconds = timed(render, args.repeats)
                if denoise:
                    # The default filter's own time, which a variant's replaces.
                    seconds -= timed(lambda: pathtrace.denoise_hdr(traced.raw, traced.albedo, traced.normal),
                                     args.repeats)[1]
                renders[key] = traced, seconds
            traced, seconds = renders[key]
            image = traced.image
            if denoise:
                quality, _, extra = oidn.partition("+")

                def variant():
                    return pathtrace.denoise_hdr(traced.raw, traced.albedo, traced.normal, extra == "clean", quality)

                if oidn != "high":
                    image = variant()
                seconds += timed(variant, args.repeats)[1]
            img = lighting.tonemap(image, gen.exposure)
            row = rows[label(kind, n, depth, rr_depth, samp, oidn)]
            row["flip"].append(mean_flip(ref, img))
            row["s"].append(seconds)
            if out:
                write_png(out / f"{name}_{kind}_{n:03d}spp_depth{depth}_rr{rr_depth}_{samp}_{oidn.replace('+', '_')}.png",
                          img)
            print(f"  {name:10s} {label(kind, n, depth, rr_depth, samp, oidn):52s} FLIP {row['flip'][-1]:.4f}  "
                  f"{seconds:6.2f} s", flush=True)
    base_label = label(*settings[0])
    base_flip, base_s = float(np.mean(rows[base_label]["flip"])), float(np.mean(rows[base_label]["s"]))
    print(f"\n| setting | mean FLIP ({', '.join(args.scenes)}) | s per view | time vs {base_label} |")
    print("|---|---|---|---|")
    for setting, row in rows.items():
        f, s = float(np.mean(row["flip"])), float(np.mean(row["s"]))
        mark = " (beats raw)" if setting.startswith("denoised") and f <= base_flip else ""
        print(f"| {setting} | {f:.4f}{mark} | {s:.2f} | 1/{base_s / s:.1f} |")
    if out:
        (out / "denoise.json").write_text(json.dumps({"res": args.res, "ref_spp": args.ref_spp, "scenes": args.scenes,
                                                      "variant": backend.variant(), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
