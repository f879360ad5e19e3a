"""Reductions over the parts of an image or a texture atlas: arrays labelled with int part ids (0 = no part)."""

from __future__ import annotations

import numpy as np


def part_mean(values: np.ndarray, part: np.ndarray, seen: np.ndarray, n_parts: int) -> np.ndarray:
    """(n_parts,) mean of ``values`` over each part's ``seen`` elements (0 for parts with none): ``values``,
    ``part`` (int ids below ``n_parts``) and ``seen`` (bool) of one shape, (S, S) texels or (H, W) pixels."""
    n = np.bincount(part[seen], minlength=n_parts)
    return np.bincount(part[seen], values[seen], n_parts) / np.maximum(n, 1)


def part_sums(values: np.ndarray, part: np.ndarray, n_parts: int) -> np.ndarray:
    """(n_parts, C) float64 sums of the (N, C) ``values`` over each part of the (N,) int ``part`` ids (below
    ``n_parts``): one weighted bincount per channel."""
    return np.stack([np.bincount(part, values[:, c], n_parts) for c in range(values.shape[1])], axis=1)


def part_pixels(parts: np.ndarray, ids: np.ndarray) -> list[np.ndarray]:
    """The flat (row-major) pixel indices of each part of (K,) ``ids`` in the (H, W) int ``parts``,
    in row-major order within a part (the order of ``parts[parts == id]``), from one stable sort
    rather than a comparison of every pixel per part."""
    flat = np.asarray(parts).ravel()
    order = np.argsort(flat, kind="stable")
    ranked = flat[order]
    lo, hi = np.searchsorted(ranked, ids, "left"), np.searchsorted(ranked, ids, "right")
    return [order[a:b] for a, b in zip(lo, hi)]
