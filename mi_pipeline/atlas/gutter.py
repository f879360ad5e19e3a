"""Gutter and hole filling of atlas textures: push-pull (Gortler et al. 1996) and group means.

Push: a pyramid of weighted 2x2 averages of the known texels, down to one texel.
Pull: from the coarsest level up, every unknown texel takes the value of its parent, so
each hole gets the average of the nearest known texels at the finest level that has any.
Every texel ends up filled, so bilinear lookups and mipmaps never read empty gutters.

Push-pull knows nothing of charts: a hole far from its chart's known texels gets the
colours of whatever charts lie near it in the atlas. :func:`group_means` gives each texel
the mean of the known texels of its own chart or part instead, for holes inside charts.
"""

from __future__ import annotations

import numpy as np

from mi_pipeline.scene.parts import part_sums


def _push(values: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One 2x2 weighted-average level: (H, W, C) premultiplied values and (H, W) weights."""
    h, w = weight.shape
    if h % 2 or w % 2:
        # Odd sizes: pad with zero weight so the 2x2 blocks tile the image.
        values = np.pad(values, ((0, h % 2), (0, w % 2), (0, 0)))
        weight = np.pad(weight, ((0, h % 2), (0, w % 2)))
    v = values[0::2, 0::2] + values[1::2, 0::2] + values[0::2, 1::2] + values[1::2, 1::2]
    wt = weight[0::2, 0::2] + weight[1::2, 0::2] + weight[0::2, 1::2] + weight[1::2, 1::2]
    return v, wt


def push_pull(values: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Fill the unknown texels of ``values`` from the known ones.

    Args:
        values: (S, T) or (S, T, C) float texture.
        known: (S, T) bool, the texels whose values are kept.
    Returns:
        float32 array of ``values``' shape: known texels unchanged, the others filled.
        An image without known texels is returned as zeros.
    """
    squeeze = values.ndim == 2
    v = np.asarray(values, np.float32)[..., None] if squeeze else np.asarray(values, np.float32)
    k = np.asarray(known, bool)
    wt = k.astype(np.float32)
    p0 = np.zeros(v.shape, np.float32)
    np.copyto(p0, v, where=k[..., None])
    levels = [(p0, wt)]
    while max(levels[-1][1].shape) > 1:
        levels.append(_push(*levels[-1]))
    # Normalize each level; texels with no known descendant stay marked as empty.
    filled = levels[-1][0] / np.maximum(levels[-1][1], 1e-12)[..., None]
    for pv, pw in reversed(levels[:-1]):
        h, w = pw.shape
        # Nearest-parent upsampling as a broadcast view of the coarser level.
        hc, wc = filled.shape[:2]
        up = np.broadcast_to(filled[:, None, :, None], (hc, 2, wc, 2, filled.shape[2])).reshape(2 * hc, 2 * wc, -1)[:h, :w]
        filled = np.ascontiguousarray(up)
        has = pw > 0
        np.copyto(filled, pv * (1.0 / np.maximum(pw, 1e-12))[..., None], where=has[..., None])
    np.copyto(filled, v, where=k[..., None])
    return filled[..., 0] if squeeze else filled


def group_means(values: np.ndarray, known: np.ndarray, groups: list[np.ndarray],
                weight: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each texel's group mean: the weighted mean of the known texels of its first group that has any.

    Args:
        values: (S, T) or (S, T, C) float texture.
        known: (S, T) bool, the texels that are averaged.
        groups: (S, T) int labels, -1 for none, in priority order (e.g. a texel's UV chart,
            then its part): a texel takes the mean of the first one whose group has known texels.
        weight: (S, T) per-texel weight of the means (e.g. world area), None for 1.
    Returns:
        (float32 array of ``values``' shape, zero where no group applies; (S, T) bool, where one does).
    """
    squeeze = values.ndim == 2
    v = np.asarray(values, np.float32)[..., None] if squeeze else np.asarray(values, np.float32)
    k = np.asarray(known, bool).ravel()
    w = (np.ones(k.shape) if weight is None else np.asarray(weight, np.float64).ravel()) * k
    flat = v.reshape(-1, v.shape[-1])
    out = np.zeros(flat.shape, np.float32)
    done = np.zeros(k.shape, bool)
    for g in groups:
        g = np.asarray(g).ravel()
        n = int(g.max()) + 1 if g.size else 0
        if n <= 0:
            continue
        lab = np.where(g >= 0, g, n)
        total = np.bincount(lab, w, n + 1)[:n]
        means = part_sums(w[:, None] * flat, lab, n + 1)[:n]
        means /= np.maximum(total, 1e-300)[:, None]
        todo = ~done & (g >= 0)
        todo[todo] = total[g[todo]] > 0
        out[todo] = means[g[todo]]
        done |= todo
    out = out.reshape(v.shape)
    return (out[..., 0] if squeeze else out), done.reshape(np.shape(known))
