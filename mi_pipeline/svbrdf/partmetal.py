"""The metal / not-metal call made once per part of a view, from statistics over its pixels.

A per-pixel network trained with an L1 metallic answers the median class wherever an image
does not show metal plainly, and metal is the rarer class, so it calls no pixel metal
(README of the weights). But a part of a scene is made of one material, and what tells metal
(how its highlights stand out, how its colour relates to the network's basecolor, the
network's own hesitant scores) is spread over all of its pixels, and what the part is (its
category: a fridge, a towel rail and a tap are metal more often than a sofa) is known from the
scene. :class:`PartMetalHead`, the part heads' perceptron (svbrdf/parthead.py) over
:data:`STATISTICS`, of the :data:`FEATURES` of a part, and its category (:data:`INPUTS`),
gives the probability that the part is metal; parts above its threshold are set to metallic
1. It is fitted on a training
split's parts and its threshold picked on a held-out split by the per-view metric
(`mi-pipeline calibrate`, svbrdf/calibration.py), and stored in the weights' metadata.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from mi_pipeline.io.images import LUMINANCE
from mi_pipeline.materials.vocab import PART_CATEGORIES
from mi_pipeline.scene.parts import part_pixels, part_sums
from mi_pipeline.svbrdf.parthead import PartMLP, category_onehot, fit_mlp

FEATURES = (
    "raw metallic mean", "raw metallic p90", "roughness mean", "metallic mean",
    "basecolor r", "basecolor g", "basecolor b", "image r", "image g", "image b",
    "luminance cv", "luminance p95 / median", "highlight share",
    "saturation", "highlight saturation", "normal spread",
    "basecolor luminance cv", "basecolor saturation", "shading cv", "shading p95 / median",
    "raw roughness mean", "raw roughness p10", "raw roughness p90", "facing",
    "image gradient", "basecolor gradient", "image / basecolor gradient",
)
# The metal head's statistics: all but the saturations (a metal mirrors the room's colours: chrome legs in a yellow
# room are as saturated as a yellow plastic). How much of the view a part covers is no feature: the room's scale and
# the camera's distance decide it, not the material (a modelling tool's chair legs cover far less of a view than the
# training rooms' metal parts). With both, fitted on the same two datasets' rooms, the head called a tool room's white
# lacquered cabinets metal (model card, "Metal called from what stays true in any room").
STATISTICS = tuple(k for k in FEATURES if "saturation" not in k)
INPUTS = (*STATISTICS, *(f"category {c}" for c in PART_CATEGORIES))  # the head's: its statistics and the category
_STATISTIC_COLUMNS = [FEATURES.index(k) for k in STATISTICS]
MIN_PIXELS = 64  # smaller parts keep the network's metallic
METAL_GAIN = 1.75
"""How much brighter a part called metal's basecolor (its reflectance at normal incidence) is than the network's
albedo of it (chosen on the seed-22 dataset's val split; model card, "Metals' basecolor")."""


def part_features(rgb: np.ndarray, normals: np.ndarray, parts: np.ndarray, raw: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The :data:`FEATURES` of every part of a view that covers at least :data:`MIN_PIXELS` pixels.

    rgb: (H, W, 3) sRGB display values in [0, 1]; normals: (H, W, 3) camera-space unit normals
    (+z towards the camera or away, only |z| is read); parts: (H, W) int part ids, 0 = no
    surface; raw: (5, H, W) the network's raw outputs (basecolor, roughness, metallic before
    decoding). Saturation is (max - min) / max of the linear image (or basecolor); a highlight is a
    pixel brighter than 3 times the part's median luminance, the highlight saturation that of its
    brightest 5 % (a dielectric's highlights take the light's colour, a coloured metal's its own);
    the normal spread is 1 - |mean normal|, facing the mean |normal z|. The shading is the image's
    linear luminance over the network's basecolor luminance: smooth on a matte part, spread by the
    reflections of a glossy or metal one. A gradient is the part's mean of |d/dx| + |d/dy| of the
    log luminance (forward differences) times the image height, so that it reads the same at any
    resolution; reflections give the image edges its basecolor lacks.
    Returns ids (K,) int64, features (K, len(FEATURES)) float32 and pixel counts (K,) int64.
    """
    from mi_pipeline.io.images import srgb_to_linear
    from mi_pipeline.svbrdf.unet import decode_output

    import torch

    raw = np.asarray(raw, np.float32)
    decoded = decode_output(torch.from_numpy(raw[None]))[0].numpy().reshape(5, -1)
    h = np.shape(rgb)[0]
    linear = srgb_to_linear(np.asarray(rgb, np.float32)).reshape(-1, 3)
    luma = linear @ LUMINANCE
    basecolor = decoded[:3].T
    base_luma = basecolor @ LUMINANCE
    saturation, base_saturation = (_saturation(c) for c in (linear, basecolor))
    shading = luma / np.maximum(base_luma, 1e-3)
    image_gradient, base_gradient = (_log_gradient(v.reshape(np.shape(parts))) * h for v in (luma, base_luma))
    normals = np.asarray(normals, np.float32).reshape(-1, 3)
    parts = np.asarray(parts)
    ids, counts = np.unique(parts[parts > 0], return_counts=True)
    keep = counts >= MIN_PIXELS
    ids, counts = ids[keep].astype(np.int64), counts[keep].astype(np.int64)
    if not len(ids):
        return ids, np.zeros((0, len(FEATURES)), np.float32), counts
    # Every per-pixel quantity, one row each, gathered part after part: part means are sums over contiguous blocks.
    per_pixel = {"raw metallic": raw[4].ravel(), "roughness": decoded[3], "metallic": decoded[4],
                 **dict(zip(("basecolor r", "basecolor g", "basecolor b"), basecolor.T)),
                 **dict(zip(("image r", "image g", "image b"), linear.T)), "luminance": luma, "saturation": saturation,
                 **dict(zip(("normal x", "normal y", "normal z"), normals.T)), "basecolor luminance": base_luma,
                 "basecolor saturation": base_saturation, "shading": shading, "raw roughness": raw[3].ravel(),
                 "facing": np.abs(normals[:, 2]), "image gradient": image_gradient, "basecolor gradient": base_gradient}
    row = {k: i for i, k in enumerate(per_pixel)}
    pixels = np.concatenate(part_pixels(parts, ids))
    q = np.stack([v[pixels] for v in per_pixel.values()]).astype(np.float64)
    spread = ("luminance", "basecolor luminance", "shading")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    sums = np.add.reduceat(np.concatenate([q, q[[row[k] for k in spread]] ** 2]), starts, axis=1)
    mean = dict(zip([*per_pixel, *(f"{k} squared" for k in spread)], sums / counts))
    cv = {k: np.sqrt(np.maximum(mean[f"{k} squared"] - mean[k] ** 2, 0.0)) / (mean[k] + 1e-4) for k in spread}
    ranked = ("raw metallic", "luminance", "shading", "raw roughness")
    order = []  # per part: the ranked rows' percentiles 10, 50, 90, 95, the highlight share and saturation
    for a, n in zip(starts, counts):
        block = q[:, a:a + n]
        pct = _percentiles(block[[row[k] for k in ranked]], (10, 50, 90, 95))
        lum, median, p95 = block[row["luminance"]], pct[1, 1] + 1e-4, pct[1, 3]
        order.append([*pct.ravel(), (lum > 3.0 * median).mean(), block[row["saturation"], lum >= p95].mean()])
    order = np.asarray(order, np.float64).reshape(len(ids), 4 * len(ranked) + 2)
    pct = {(k, p): order[:, 4 * i + j] for i, k in enumerate(ranked) for j, p in enumerate((10, 50, 90, 95))}
    grads = mean["image gradient"], mean["basecolor gradient"]
    named = {"raw metallic mean": mean["raw metallic"], "raw metallic p90": pct["raw metallic", 90],
             "roughness mean": mean["roughness"], "metallic mean": mean["metallic"],
             **{k: mean[k] for k in ("basecolor r", "basecolor g", "basecolor b", "image r", "image g", "image b")},
             "luminance cv": cv["luminance"],
             "luminance p95 / median": pct["luminance", 95] / (pct["luminance", 50] + 1e-4),
             "highlight share": order[:, -2],
             "saturation": mean["saturation"], "highlight saturation": order[:, -1],
             "normal spread": 1.0 - np.linalg.norm(np.stack([mean[f"normal {a}"] for a in "xyz"]), axis=0),
             "basecolor luminance cv": cv["basecolor luminance"], "basecolor saturation": mean["basecolor saturation"],
             "shading cv": cv["shading"], "shading p95 / median": pct["shading", 95] / (pct["shading", 50] + 1e-4),
             "raw roughness mean": mean["raw roughness"], "raw roughness p10": pct["raw roughness", 10],
             "raw roughness p90": pct["raw roughness", 90], "facing": mean["facing"], "image gradient": grads[0],
             "basecolor gradient": grads[1], "image / basecolor gradient": grads[0] / (grads[1] + 1e-3 * h)}
    return ids, np.stack([named[k] for k in FEATURES], axis=1).astype(np.float32), counts


def _percentiles(rows: np.ndarray, percents: tuple[float, ...]) -> np.ndarray:
    """(R, len(percents)) percentiles of each of the (R, N) ``rows``, interpolated linearly as np.percentile's
    default (one sort per row, which costs less than np.percentile's partition for several percents)."""
    ranked = np.sort(rows, axis=1)
    at = np.asarray(percents, np.float64) / 100.0 * (rows.shape[1] - 1)
    lo = np.floor(at).astype(np.int64)
    hi = np.minimum(lo + 1, rows.shape[1] - 1)
    return ranked[:, lo] + (ranked[:, hi] - ranked[:, lo]) * (at - lo)


def _saturation(colour: np.ndarray) -> np.ndarray:
    """(N,) (max - min) / max of (N, 3) linear colours."""
    r, g, b = colour.T
    top = np.maximum(np.maximum(r, g), b)
    return (top - np.minimum(np.minimum(r, g), b)) / np.maximum(top, 1e-4)


def _log_gradient(luminance: np.ndarray) -> np.ndarray:
    """(H * W,) |d/dx| + |d/dy| of the log of an (H, W) luminance, by forward differences (0 past the last row and
    column)."""
    log = np.log(luminance + 1e-3)
    out = np.zeros_like(log)
    out[:, :-1] += np.abs(np.diff(log, axis=1))
    out[:-1] += np.abs(np.diff(log, axis=0))
    return out.ravel()


def metal_inputs(features: np.ndarray, ids: np.ndarray, categories: tuple[str, ...]) -> np.ndarray:
    """(K, len(INPUTS)) float32 head inputs: the :data:`STATISTICS` of the parts' (K, len(FEATURES)) ``features`` and
    the one-hot category of each part of ``ids`` (``categories[id - 1]``)."""
    return np.concatenate([np.asarray(features, np.float32)[:, _STATISTIC_COLUMNS], category_onehot(ids, categories)],
                          axis=1)


def metal_basecolor(basecolor: np.ndarray, metallic: np.ndarray, parts: np.ndarray) -> np.ndarray:
    """(H, W, 3) linear ``basecolor`` with the pixels of each part that (H, W) ``metallic`` calls metal (>= 0.5) set to
    one colour: their mean, :data:`METAL_GAIN` times as bright (clipped to 1), the other pixels as they are.

    A metal has no diffuse colour: its basecolor is its specular reflectance, brighter than the dark,
    dielectric-looking albedo the network gives the parts the heads call metal (a dark metal stays darker than a
    bright one). ``parts``: (H, W) int ids, 0 none.
    """
    out = np.array(basecolor, np.float32)
    called = (np.asarray(metallic) >= 0.5) & (np.asarray(parts) > 0)
    if not called.any():
        return out
    # Per-part means by bincount over the called pixels alone (no sort of the whole image).
    pid = np.asarray(parts)[called]
    count = np.maximum(np.bincount(pid), 1)
    mean = part_sums(out[called], pid, len(count)) / count[:, None]
    mean = np.maximum(mean, 1e-4)
    # The gain applies to the luminance (at most 1), keeping the mean's chromaticity.
    lum = mean @ LUMINANCE.astype(np.float64)
    colour = np.minimum(mean * (np.minimum(1.0, METAL_GAIN * lum) / lum)[:, None], 1.0)
    out[called] = colour[pid]
    return out


def part_is_metal(metallic: np.ndarray, parts: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """(K,) bool: whether each part of ``ids`` is metal in the (H, W) GT ``metallic`` (its mean above 0.5)."""
    return np.array([metallic[parts == pid].mean() > 0.5 for pid in ids], bool)


@dataclass(frozen=True, eq=False)
class PartMetalHead(PartMLP):
    """P(part is metal): the :class:`~mi_pipeline.svbrdf.parthead.PartMLP` of the standardised
    :data:`INPUTS`, with the threshold above which a part is called metal (1.0 calls none)."""

    threshold: float = 0.5

    def probability(self, inputs: np.ndarray) -> np.ndarray:
        """(K,) float32 metal probabilities of (K, len(INPUTS)) part inputs (:func:`metal_inputs`)."""
        return self.output(inputs)

    def apply(self, metallic: np.ndarray, parts: np.ndarray, ids: np.ndarray, inputs: np.ndarray,
              threshold: float | None = None) -> np.ndarray:
        """(H, W) ``metallic`` with every part of ``ids`` called metal (probability above the threshold) set to 1."""
        metal = ids[self.probability(inputs) > (self.threshold if threshold is None else threshold)]
        return np.where(np.isin(parts, metal), np.float32(1.0), metallic).astype(np.float32)

    def to_json(self) -> str:
        """The weights-metadata string of the head."""
        return json.dumps({"features": list(INPUTS), **self.params(), "threshold": float(self.threshold)})

    @classmethod
    def from_json(cls, text: str) -> PartMetalHead:
        """Inverse of :meth:`to_json`; ValueError when the inputs are not this version's."""
        raw = json.loads(text)
        if tuple(raw["features"]) != INPUTS:
            raise ValueError("the weights' part metal head was fitted on other part features; re-run mi-pipeline calibrate")
        return cls(*PartMLP.params_from(raw), float(raw["threshold"]))


def fit_head(inputs: np.ndarray, metal: np.ndarray, counts: np.ndarray, hidden: int = 32,
             l2: float = 1e-3, seed: int = 0) -> PartMetalHead:
    """The head fitted to (K, len(INPUTS)) part ``inputs`` and (K,) bool ``metal`` labels by the
    cross-entropy of :func:`~mi_pipeline.svbrdf.parthead.fit_mlp` (parts weighed by the square
    root of their (K,) pixel ``counts``); deterministic for a ``seed``; threshold 0.5."""
    mlp = fit_mlp(inputs, np.asarray(metal, bool).astype(np.float32), counts, "bce", hidden, l2, seed)
    return PartMetalHead(mlp.mean, mlp.std, mlp.w1, mlp.b1, mlp.w2, mlp.b2)
