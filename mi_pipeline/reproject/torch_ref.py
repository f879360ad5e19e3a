"""A plain torch reference of :func:`mi_pipeline.reproject.warp.reproject`.

Same math (pinhole projection, per-bilinear-neighbour relative depth test, renormalised
bilinear colour, "angle" / "first" weighting), written with ``torch.nn.functional.grid_sample``
fetching the 4 neighbours of every projected point. It exists as an independent check of
the Dr.Jit kernel and as the benchmark baseline; it has no ray-test option.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch
import torch.nn.functional as F

from mi_pipeline.camera import Camera
from mi_pipeline.reproject.warp import ANGLE_POWER, ReprojectResult, Source, check_inputs


def _fetch(packed: torch.Tensor, xi: torch.Tensor, yi: torch.Tensor) -> torch.Tensor:
    """Texels at integer pixel indices (H, W) of a (1, K, Hs, Ws) map -> (K, H, W).

    ``grid_sample`` in nearest mode at the texel centre (align_corners=False maps pixel
    coordinate x to the normalised 2 x / Ws - 1).
    """
    hs, ws = packed.shape[2:]
    grid = torch.stack([2.0 * (xi + 0.5) / ws - 1.0, 2.0 * (yi + 0.5) / hs - 1.0], dim=-1)[None]
    return F.grid_sample(packed, grid, mode="nearest", padding_mode="border", align_corners=False)[0]


def reproject_torch(
    target_cam: Camera,
    target_depth: np.ndarray,
    sources: Sequence[Source],
    depth_tol: float = 0.02,
    weighting: str = "angle",
) -> ReprojectResult:
    """The warp of :func:`~mi_pipeline.reproject.warp.reproject` in torch (float32, CPU).

    Args and returns as for ``reproject`` (no ``mi_scene``).
    """
    channels = check_inputs(target_cam, target_depth, sources, weighting)
    h, w = target_cam.height, target_cam.width
    f32 = torch.float32
    z_t = torch.as_tensor(np.asarray(target_depth, np.float32))
    v, u = torch.meshgrid(torch.arange(h, dtype=f32) + 0.5, torch.arange(w, dtype=f32) + 0.5, indexing="ij")
    f_t = float(target_cam.focal_px)
    d_cam = torch.stack([(0.5 * w - u) / f_t, (0.5 * h - v) / f_t, torch.ones_like(u)], dim=-1)
    r_t = torch.as_tensor(target_cam.to_world[:3, :3], dtype=f32)
    o_t = torch.as_tensor(target_cam.origin, dtype=f32)
    p = (d_cam * z_t[..., None]) @ r_t.T + o_t
    ray_t = F.normalize(d_cam, dim=-1) @ r_t.T
    covered = z_t > 0

    valids, colours, raw = [], [], []
    taken = torch.zeros((h, w), dtype=torch.bool)
    for cam, image, depth in sources:
        hs, ws = cam.height, cam.width
        r_s = torch.as_tensor(cam.to_world[:3, :3], dtype=f32)
        o_s = torch.as_tensor(cam.origin, dtype=f32)
        # (p - o) @ R equals R^T (p - o): world -> source camera space.
        q = (p - o_s) @ r_s
        z = q[..., 2]
        f_s = float(cam.focal_px)
        us = 0.5 * ws - f_s * q[..., 0] / z
        vs = 0.5 * hs - f_s * q[..., 1] / z
        inside = covered & (z > 0) & (us >= 0) & (us < ws) & (vs >= 0) & (vs < hs)
        x, y = us - 0.5, vs - 0.5
        x0, y0 = torch.floor(x), torch.floor(y)
        fx, fy = x - x0, y - y0
        packed = torch.cat([torch.as_tensor(np.asarray(image, np.float32)).permute(2, 0, 1),
                            torch.as_tensor(np.asarray(depth, np.float32))[None]])[None]
        wsum = torch.zeros((h, w), dtype=f32)
        acc = torch.zeros((channels, h, w), dtype=f32)
        for xi, wx in ((x0, 1.0 - fx), (x0 + 1.0, fx)):
            for yi, wy in ((y0, 1.0 - fy), (y0 + 1.0, fy)):
                texel = _fetch(packed, xi.clamp(0, ws - 1), yi.clamp(0, hs - 1))
                ok = inside & ((z - texel[channels]).abs() <= depth_tol * z)
                wk = torch.where(ok, wx * wy, 0.0)
                wsum += wk
                acc += wk * texel[:channels]
        valid = inside & (wsum >= 0.5)
        colours.append(torch.where(wsum > 0, acc / wsum.clamp_min(1e-30), 0.0))
        if weighting == "angle":
            dir_s = F.normalize(o_s - p, dim=-1)
            cos_a = -(ray_t * dir_s).sum(-1)
            raw.append(torch.where(valid, (0.5 + 0.5 * cos_a) ** ANGLE_POWER, 0.0))
        else:
            raw.append((valid & ~taken).to(f32))
            taken |= valid
        valids.append(valid)

    raw_t = torch.stack(raw)
    total = raw_t.sum(0)
    weights = torch.where(total > 0, raw_t / total.clamp_min(1e-30), 0.0)
    image_out = torch.einsum("shw,schw->hwc", weights, torch.stack(colours))
    known = torch.stack(valids).any(0)
    return ReprojectResult(image_out.numpy(), known.numpy(), weights.numpy())
