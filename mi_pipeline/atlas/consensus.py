"""Part-aware consensus across views: robust per-group statistics of the bake's observations.

The views' predicted roughness and metallic of one part disagree from view to view. The
bake sees every (texel, view) observation with its blending weight; pooling all the
observations of a group of texels (a part, or one UV chart of a part) gives a statistic
that no single view's error dominates: the weighted median (the lower one: the smallest
value at which the cumulative weight reaches half the group's total).

Two ways of using it, per map and per texel t of a group g with median m_g:

- ``median``: every texel of a seen group takes m_g (the group becomes uniform);
- ``shrink``: x_t + lambda_t (m_g - x_t), an empirical-Bayes shrinkage of the texel's blend
  x_t. Its noise is the view-to-view disagreement: the group's pooled within-texel
  variance sigma_g^2 (weighted, corrected for the texels' effective numbers of views
  n_t = (sum w)^2 / sum w^2) over n_t; the group's real spread tau_g^2 is what the
  texels' variance around m_g has beyond that noise. lambda_t = noise_t / (noise_t +
  tau_g^2): texels whose views agree, in a group with real within-part variation
  (patterned materials), keep their values; a group whose texels differ no more than
  their views do becomes its median. A group in which no texel has two views takes the
  atlas-wide sigma^2.

Texels of a seen group that no view saw take m_g (lambda = 1); groups no view saw are
left alone.
"""

from __future__ import annotations

from typing import Literal

import numpy as np


CONSENSUS_MAPS = ("roughness", "metallic")
Mode = Literal["off", "median", "shrink"]


def weighted_median(values: np.ndarray, weights: np.ndarray, groups: np.ndarray, n_groups: int) -> np.ndarray:
    """(G,) float32 lower weighted median of each group's values; NaN for groups without weight.

    Args:
        values: (N,) observations.
        weights: (N,) their weights, >= 0.
        groups: (N,) int group of each observation, in [0, n_groups).
        n_groups: G.
    """
    keep = weights > 0
    v, w, g = values[keep], weights[keep].astype(np.float64), groups[keep]
    order = np.lexsort((v, g))
    v, w, g = v[order], w[order], g[order]
    cum = np.cumsum(w)
    total = np.bincount(g, w, n_groups)
    start = np.concatenate([[0.0], np.cumsum(total)[:-1]])
    out = np.full(n_groups, np.nan, np.float32)
    seen = total > 0
    # The first observation whose cumulative weight within its group reaches half the group's.
    at = np.searchsorted(cum, start[seen] + 0.5 * total[seen], side="left")
    out[seen] = v[np.minimum(at, len(v) - 1)]
    return out


def shrink_factor(blend: np.ndarray, texel: np.ndarray, weight: np.ndarray, values: np.ndarray,
                  group: np.ndarray, median: np.ndarray) -> np.ndarray:
    """(T,) float32 lambda_t in [0, 1] of the ``shrink`` mode (module docstring); 1 for unseen texels.

    Args:
        blend: (T,) the texels' blended values x_t.
        texel: (N,) texel index in [0, T) of each observation.
        weight: (N,) observation weights, > 0.
        values: (N,) observed values.
        group: (T,) group index of each texel.
        median: (G,) the groups' medians (NaN where unseen).
    """
    t, g_n = len(blend), len(median)
    w_t = np.bincount(texel, weight, t)
    w2_t = np.bincount(texel, weight.astype(np.float64) ** 2, t)
    dev_t = np.bincount(texel, weight * (values - blend[texel]).astype(np.float64) ** 2, t)
    seen = w_t > 0
    n_eff = np.where(seen, w_t ** 2 / np.maximum(w2_t, 1e-300), 1.0)
    # Pooled view-to-view variance: E[weighted variance] = sigma^2 (1 - 1 / n_eff).
    dof = w_t * (1.0 - 1.0 / n_eff)
    dev_g, dof_g = np.bincount(group, dev_t, g_n), np.bincount(group, dof, g_n)
    pooled = dev_t.sum() / dof.sum() if dof.sum() > 0 else 0.0
    sigma2 = np.where(dof_g > 0, dev_g / np.maximum(dof_g, 1e-300), pooled)
    noise = sigma2[group] / n_eff
    # Real spread: the texels' weighted variance around the median, less their noise.
    w_g = np.maximum(np.bincount(group, w_t, g_n), 1e-300)
    m = np.nan_to_num(median[group])
    spread = np.bincount(group, w_t * (blend - m).astype(np.float64) ** 2, g_n) / w_g
    tau2 = np.maximum(spread - np.bincount(group, w_t * noise, g_n) / w_g, 0.0)[group]
    lam = np.where(noise + tau2 > 0, noise / np.maximum(noise + tau2, 1e-300), 0.0)
    return np.where(seen, lam, 1.0).astype(np.float32)


def consensus(blend: np.ndarray, texel: np.ndarray, weight: np.ndarray, values: np.ndarray,
              group: np.ndarray, mode: Mode) -> tuple[np.ndarray, np.ndarray]:
    """The texels' values after consensus across views, and which texels it set.

    Args:
        blend: (T, C) float32 per-texel blend (any value where unseen).
        texel: (N,) texel index in [0, T) of each observation (a texel seen by a view).
        weight: (N,) the observations' blending weights, > 0.
        values: (N, C) the observed values.
        group: (T,) int group (part or chart) of each texel, >= 0.
        mode: "off" (unchanged), "median" or "shrink" (module docstring).
    Returns:
        ((T, C) float32 values, (T,) bool texels of groups some view saw).
    """
    if mode == "off":
        return blend, np.zeros(len(blend), bool)
    n_groups = int(group.max()) + 1 if len(group) else 0
    g_obs = group[texel]
    out = np.array(blend, np.float32)
    applied = np.zeros(len(blend), bool)
    for c in range(blend.shape[1]):
        med = weighted_median(values[:, c], weight, g_obs, n_groups)
        m_t = med[group]
        applied = ~np.isnan(m_t)
        if mode == "median":
            out[applied, c] = m_t[applied]
            continue
        lam = shrink_factor(blend[:, c], texel, weight, values[:, c], group, med)[applied]
        out[applied, c] = blend[applied, c] + lam * (m_t[applied] - blend[applied, c])
    return out, applied
