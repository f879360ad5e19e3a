"""Per-view files under ``RUN/views/NN/``: G-buffers, GT material buffers, maps, images."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mi_pipeline.io.images import linear_to_srgb, read_exr, read_png, srgb_to_linear, write_exr, write_png
from mi_pipeline.render.gbuffers import GBuffers

MAPS = ("basecolor", "roughness", "metallic")


def write_gbuffers(folder: str | Path, g: GBuffers) -> None:
    """depth/normal/position/uv EXR, part PNG (8 or 16 bit ids) and contour PNG."""
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    write_exr(d / "depth.exr", g.depth)
    write_exr(d / "normal.exr", g.normal)
    write_exr(d / "position.exr", g.position)
    write_exr(d / "uv.exr", np.concatenate([g.uv, np.zeros_like(g.uv[..., :1])], axis=-1))
    part = g.part.astype(np.uint8) if g.part.max(initial=0) < 256 else g.part.astype(np.uint16)
    write_png(d / "part.png", part)
    write_png(d / "contour.png", g.contour)


def read_gbuffers(folder: str | Path) -> GBuffers:
    """Read the G-buffers written by :func:`write_gbuffers`."""
    d = Path(folder)
    return GBuffers(
        depth=read_exr(d / "depth.exr"),
        normal=read_exr(d / "normal.exr"),
        position=read_exr(d / "position.exr"),
        uv=read_exr(d / "uv.exr")[..., :2],
        part=read_png(d / "part.png", as_float=False).astype(np.int32),
        contour=read_png(d / "contour.png"),
    )


def write_gt(folder: str | Path, gt: dict[str, np.ndarray]) -> None:
    """gt_basecolor / gt_roughness / gt_metallic as linear EXR."""
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    for k in MAPS:
        write_exr(d / f"gt_{k}.exr", gt[k])


def read_gt(folder: str | Path) -> dict[str, np.ndarray] | None:
    """The GT buffers of a view, or None when the view has none."""
    d = Path(folder)
    if not all((d / f"gt_{k}.exr").is_file() for k in MAPS):
        return None
    return {k: read_exr(d / f"gt_{k}.exr") for k in MAPS}


def write_maps(folder: str | Path, maps: dict[str, np.ndarray], prefix: str = "") -> None:
    """Predicted maps as PNG: basecolor sRGB-encoded, roughness and metallic linear 8-bit."""
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    write_png(d / f"{prefix}basecolor.png", linear_to_srgb(maps["basecolor"]))
    write_png(d / f"{prefix}roughness.png", maps["roughness"])
    write_png(d / f"{prefix}metallic.png", maps["metallic"])


def read_maps(folder: str | Path, prefix: str = "") -> dict[str, np.ndarray]:
    """Maps written by :func:`write_maps`; basecolor returned linear."""
    d = Path(folder)
    return {
        "basecolor": srgb_to_linear(read_png(d / f"{prefix}basecolor.png")),
        "roughness": read_png(d / f"{prefix}roughness.png"),
        "metallic": read_png(d / f"{prefix}metallic.png"),
    }
