"""Per-part choice among candidate materials, scored on each part's own pixels.

A candidate is rendered for every view with all parts set to it at once; each part then
scores it on the pixels it covers, as rendered and after fitting its own basecolor gain (so
that a candidate is not judged by the predicted colour but by how its shading matches). A
metal's whole reflection scales with its basecolor; a dielectric's specular does not, so its
gain applies to its diffuse light only (a render with the specular lobes turned off), its
reflection of the room is kept as rendered. A few-sample render's noise moves each part's score
from candidate to candidate, so a candidate is taken only where its loss is lower by more than
that noise (:func:`clearly_lower`, the noise's variance estimated from the two renders by
:func:`product_variance`).
"""

from __future__ import annotations

import numpy as np


def compress(x: np.ndarray) -> np.ndarray:
    """Radiance mapped to [0, 1): ``x / (1 + x)`` (the fit's loss space)."""
    return x / (1.0 + x)


def part_scores(targets: list[np.ndarray], masks: list[np.ndarray], parts: list[np.ndarray],
                renders: list[tuple[np.ndarray, np.ndarray]], n_parts: int,
                fixed: list[tuple[np.ndarray, np.ndarray]] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each part's loss under one candidate as rendered, and after the basecolor gain that minimises it.

    Args:
        targets: per view (H, W, 3) linear target radiance.
        masks: per view (H, W) bool pixels to score.
        parts: per view (H, W) int part id of each pixel.
        renders: per view two independent renders (H, W, 3) of the candidate: the squared
            error is estimated by the product of their residuals, which has no noise bias
            (a noisier candidate is not penalised for its variance).
        n_parts: number of part ids.
        fixed: per view two independent renders (H, W, 3) of the light the gain does not scale
            (a dielectric's specular); None: the gain scales all of it (a metal).

    Returns:
        loss: (n_parts,) summed squared error of compressed radiance (0 for parts with no pixel);
        fitted: the same with each part's radiance scaled by ``gain``;
        gain: (n_parts, 3) least-squares linear gain per channel of each part's radiance less
        ``fixed`` (1 where a part has no pixel);
        variance: (n_parts,) the Monte Carlo variance of ``fitted`` (:func:`product_variance`), the gain
        taken as fixed and each pixel's channels as independent.
    """
    def fixed_at(i: int, m: np.ndarray) -> tuple[np.ndarray | float, np.ndarray | float]:
        """View ``i``'s fixed light on the pixels ``m``: two (N, 3) renders, or 0 for a metal."""
        return (0.0, 0.0) if fixed is None else (fixed[i][0][m], fixed[i][1][m])

    tx, xx = np.zeros((n_parts, 3)), np.zeros((n_parts, 3))
    for i, (t, m, p, (a, b)) in enumerate(zip(targets, masks, parts, renders)):
        ids = p[m]
        fa, fb = fixed_at(i, m)
        t_m, scaled_a, scaled_b = t[m] - 0.5 * (fa + fb), a[m] - fa, b[m] - fb
        for c in range(3):
            tx[:, c] += np.bincount(ids, t_m[:, c] * 0.5 * (scaled_a[:, c] + scaled_b[:, c]), n_parts)
            xx[:, c] += np.bincount(ids, scaled_a[:, c] * scaled_b[:, c], n_parts)
    gain = np.clip(np.where(xx > 0, tx / np.maximum(xx, 1e-12), 1.0), 0.05, 20.0)
    loss, fitted, variance = np.zeros(n_parts), np.zeros(n_parts), np.zeros(n_parts)
    for i, (t, m, p, (a, b)) in enumerate(zip(targets, masks, parts, renders)):
        ids = p[m]
        fa, fb = fixed_at(i, m)
        ct = compress(t[m])
        for out, g in ((loss, 1.0), (fitted, gain[ids])):
            ea, eb = compress(g * (a[m] - fa) + fa) - ct, compress(g * (b[m] - fb) + fb) - ct
            out += np.bincount(ids, (ea * eb).sum(-1), n_parts)
        variance += np.bincount(ids, product_variance(ea, eb).sum(-1), n_parts)
    return loss, fitted, gain, variance


def product_variance(ea: np.ndarray, eb: np.ndarray) -> np.ndarray:
    """Unbiased estimate of the variance of the squared-error estimate ``ea * eb``, per element.

    ea, eb: residuals ``e + na`` and ``e + nb`` of two independent renders (noise of variance s^2
    each). ``ea * eb`` has mean e^2 and variance 2 e^2 s^2 + s^4; for Gaussian noise the sum
    ``ea + eb`` and the difference ``ea - eb`` are independent, so ``2 ((ea + eb) / 2)^2 (ea - eb)^2 / 2``
    has exactly that mean.
    """
    return np.square(0.5 * (ea + eb)) * np.square(ea - eb)


def clearly_lower(loss: np.ndarray, variance: np.ndarray, best: np.ndarray, best_variance: np.ndarray,
                  margin: float, z: float) -> np.ndarray:
    """(K,) bool: where a candidate's estimated ``loss`` is below ``margin`` times ``best`` and below it by
    more than ``z`` standard errors of the two estimates' Monte Carlo noise (their variances summed: the
    renders of two candidates share their seeds, so their noise is correlated and this errs on the side of
    keeping ``best``)."""
    return (loss < margin * best) & (best - loss > z * np.sqrt(variance + best_variance))
