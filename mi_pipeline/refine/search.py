"""Per-part choice among candidate materials, scored on each part's own pixels.

A candidate is rendered for every view with all parts set to it at once; each part then
scores it on the pixels it covers, as rendered and after fitting its own basecolor gain (so
that a metal is not judged by the dielectric's colour but by how its shading matches).
"""

from __future__ import annotations

import numpy as np


def compress(x: np.ndarray) -> np.ndarray:
    """Radiance mapped to [0, 1): ``x / (1 + x)`` (the fit's loss space)."""
    return x / (1.0 + x)


def part_scores(targets: list[np.ndarray], masks: list[np.ndarray], parts: list[np.ndarray],
                renders: list[tuple[np.ndarray, np.ndarray]], n_parts: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each part's loss under one candidate as rendered, and after the basecolor gain that minimises it.

    Args:
        targets: per view (H, W, 3) linear target radiance.
        masks: per view (H, W) bool pixels to score.
        parts: per view (H, W) int part id of each pixel.
        renders: per view two independent renders (H, W, 3) of the candidate: the squared
            error is estimated by the product of their residuals, which has no noise bias
            (a noisier candidate is not penalised for its variance).
        n_parts: number of part ids.

    Returns:
        loss: (n_parts,) summed squared error of compressed radiance (0 for parts with no pixel);
        fitted: the same with each part's radiance scaled by ``gain``;
        gain: (n_parts, 3) least-squares linear gain of each part's radiance per channel
        (1 where a part has no pixel). Right for a metal, whose whole reflection scales with
        its basecolor; a dielectric's specular does not, so among dielectrics a gain would
        favour whichever roughness puts more of its light in the diffuse lobe.
    """
    tx, xx = np.zeros((n_parts, 3)), np.zeros((n_parts, 3))
    for t, m, p, (a, b) in zip(targets, masks, parts, renders):
        ids = p[m]
        for c in range(3):
            tx[:, c] += np.bincount(ids, t[m][:, c] * 0.5 * (a[m][:, c] + b[m][:, c]), n_parts)
            xx[:, c] += np.bincount(ids, a[m][:, c] * b[m][:, c], n_parts)
    gain = np.clip(np.where(xx > 0, tx / np.maximum(xx, 1e-12), 1.0), 0.05, 20.0)
    loss, fitted = np.zeros(n_parts), np.zeros(n_parts)
    for t, m, p, (a, b) in zip(targets, masks, parts, renders):
        ids = p[m]
        ct = compress(t[m])
        for out, g in ((loss, 1.0), (fitted, gain[ids])):
            out += np.bincount(ids, ((compress(g * a[m]) - ct) * (compress(g * b[m]) - ct)).sum(-1), n_parts)
    return loss, fitted, gain
