"""Render a relit turntable of any run directory's baked atlas.

Usage: .venv/bin/python scripts/turntable.py RUN [--frames 36] [--res 384] [--spp 32] [--sweep 90]
Writes RUN/relit/ (frames, turntable_light.mp4, turntable_envmap.mp4), baked beside GT when known.
"""

from __future__ import annotations

import argparse
import sys

from mi_pipeline.io.rundir import RunError
from mi_pipeline.render.relight import RelightConfig
from mi_pipeline.render.relight_stage import run_relight


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--frames", type=int, default=36)
    ap.add_argument("--env-frames", type=int, default=12)
    ap.add_argument("--res", type=int, default=384)
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--sweep", type=float, default=90.0, help="degrees of longitude swept")
    args = ap.parse_args(argv)
    cfg = RelightConfig(frames=args.frames, env_frames=args.env_frames, sweep_deg=args.sweep, width=args.res,
                        height=args.res, spp=args.spp)
    try:
        run = run_relight(args.run, cfg)
    except (RunError, ValueError) as e:
        print(f"turntable: error: {e}", file=sys.stderr)
        return 2
    print(run.root / "relit")
    return 0


if __name__ == "__main__":
    sys.exit(main())
