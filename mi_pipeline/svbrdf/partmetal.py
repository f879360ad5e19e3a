"""The metal / not-metal call made once per part of a view, from statistics over its pixels.

A per-pixel network trained with an L1 metallic answers the median class wherever an image
does not show metal plainly, and metal is the rarer class, so it calls no pixel metal
(README of the weights). But a part of a scene is made of one material, and what tells metal
(how its highlights stand out, how its colour relates to the network's basecolor, the
network's own hesitant scores) is spread over all of its pixels. :class:`PartMetalHead`, a
one-hidden-layer perceptron over :data:`FEATURES` of a part, gives the probability that the
part is metal; parts above its threshold are set to metallic 1. It is fitted on a training
split's parts and its threshold picked on a held-out split by the per-view metric
(`mi-pipeline calibrate`, svbrdf/calibration.py), and stored in the weights' metadata.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

FEATURES = (
    "raw metallic mean", "raw metallic p90", "roughness mean", "metallic mean",
    "basecolor r", "basecolor g", "basecolor b", "image r", "image g", "image b",
    "luminance cv", "luminance p95 / median", "log share of view", "highlight share",
    "saturation", "highlight saturation", "normal spread",
)
MIN_PIXELS = 64  # smaller parts keep the network's metallic
_LUMA = np.array([0.2126, 0.7152, 0.0722], np.float32)


def part_features(rgb: np.ndarray, normals: np.ndarray, parts: np.ndarray, raw: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The :data:`FEATURES` of every part of a view that covers at least :data:`MIN_PIXELS` pixels.

    rgb: (H, W, 3) sRGB display values in [0, 1]; normals: (H, W, 3) unit normals (any frame);
    parts: (H, W) int part ids, 0 = no surface; raw: (5, H, W) the network's raw outputs
    (basecolor, roughness, metallic before decoding). Saturation is (max - min) / max of the
    linear image; a highlight is a pixel brighter than 3 times the part's median luminance, the
    highlight saturation that of its brightest 5 % (a dielectric's highlights take the light's
    colour, a coloured metal's its own); the normal spread is 1 - |mean normal|.
    Returns ids (K,) int64, features (K, len(FEATURES)) float32 and pixel counts (K,) int64.
    """
    from mi_pipeline.io.images import srgb_to_linear
    from mi_pipeline.svbrdf.unet import decode_output

    import torch

    decoded = decode_output(torch.from_numpy(np.asarray(raw, np.float32)[None]))[0].numpy()
    linear = srgb_to_linear(np.asarray(rgb, np.float32))
    luma = linear @ _LUMA
    saturation = (linear.max(axis=2) - linear.min(axis=2)) / np.maximum(linear.max(axis=2), 1e-4)
    normals = np.asarray(normals, np.float32)
    parts = np.asarray(parts)
    ids, counts = np.unique(parts[parts > 0], return_counts=True)
    keep = counts >= MIN_PIXELS
    ids, counts = ids[keep].astype(np.int64), counts[keep].astype(np.int64)
    rows = []
    for pid in ids:
        sel = parts == pid
        lum = luma[sel]
        median = float(np.median(lum)) + 1e-4
        raw_metal, sat = raw[4][sel], saturation[sel]
        top = lum >= np.percentile(lum, 95)
        rows.append([raw_metal.mean(), np.percentile(raw_metal, 90), decoded[3][sel].mean(), decoded[4][sel].mean(),
                     *decoded[:3, sel].mean(axis=1), *linear[sel].mean(axis=0), lum.std() / (lum.mean() + 1e-4),
                     np.percentile(lum, 95) / median, np.log(sel.mean()), (lum > 3.0 * median).mean(),
                     sat.mean(), sat[top].mean(), 1.0 - np.linalg.norm(normals[sel].mean(axis=0))])
    return ids, np.asarray(rows, np.float32).reshape(len(ids), len(FEATURES)), counts


def part_is_metal(metallic: np.ndarray, parts: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """(K,) bool: whether each part of ``ids`` is metal in the (H, W) GT ``metallic`` (its mean above 0.5)."""
    return np.array([metallic[parts == pid].mean() > 0.5 for pid in ids], bool)


@dataclass(frozen=True, eq=False)
class PartMetalHead:
    """P(part is metal) = sigmoid(w2 . silu(W1^T z + b1) + b2) of the standardised features z.

    Attributes:
        mean, std: (F,) feature standardisation; w1: (F, N); b1: (N,); w2: (N,); b2: scalar.
        threshold: parts with a probability above it are called metal (1.0 calls none).
    """

    mean: np.ndarray
    std: np.ndarray
    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: float
    threshold: float = 0.5

    def probability(self, features: np.ndarray) -> np.ndarray:
        """(K,) float32 metal probabilities of (K, F) part features."""
        z = (np.asarray(features, np.float64) - self.mean) / self.std
        h = z @ self.w1 + self.b1
        h = h / (1.0 + np.exp(-h))
        return (1.0 / (1.0 + np.exp(-(h @ self.w2 + self.b2)))).astype(np.float32)

    def apply(self, metallic: np.ndarray, parts: np.ndarray, ids: np.ndarray, features: np.ndarray,
              threshold: float | None = None) -> np.ndarray:
        """(H, W) ``metallic`` with every part of ``ids`` called metal (probability above the threshold) set to 1."""
        metal = ids[self.probability(features) > (self.threshold if threshold is None else threshold)]
        return np.where(np.isin(parts, metal), np.float32(1.0), metallic).astype(np.float32)

    def to_json(self) -> str:
        """The weights-metadata string of the head."""
        return json.dumps({"features": list(FEATURES), "mean": self.mean.tolist(), "std": self.std.tolist(),
                           "w1": self.w1.tolist(), "b1": self.b1.tolist(), "w2": self.w2.tolist(),
                           "b2": float(self.b2), "threshold": float(self.threshold)})

    @classmethod
    def from_json(cls, text: str) -> PartMetalHead:
        """Inverse of :meth:`to_json`; ValueError when the features are not this version's."""
        raw = json.loads(text)
        if tuple(raw["features"]) != FEATURES:
            raise ValueError("the weights' part metal head was fitted on other part features; re-run mi-pipeline calibrate")
        return cls(*(np.asarray(raw[k], np.float64) for k in ("mean", "std", "w1", "b1", "w2")), float(raw["b2"]),
                   float(raw["threshold"]))


def fit_head(features: np.ndarray, metal: np.ndarray, counts: np.ndarray, hidden: int = 32,
             l2: float = 1e-3, seed: int = 0) -> PartMetalHead:
    """The head fitted by L-BFGS to (K, F) part ``features`` and (K,) bool ``metal`` labels.

    The cross-entropy weighs each part by the square root of its (K,) pixel ``counts`` (large
    parts matter more to a view's error, without letting walls drown everything else), plus
    ``l2`` times the squared weights. Deterministic for a ``seed``; threshold 0.5.
    """
    import torch

    x = np.asarray(features, np.float64)
    mean, std = x.mean(axis=0), x.std(axis=0) + 1e-6
    z = torch.tensor((x - mean) / std, dtype=torch.float32)
    y = torch.tensor(np.asarray(metal, bool), dtype=torch.float32)
    w = torch.tensor(np.sqrt(counts) / np.sqrt(counts).mean(), dtype=torch.float32)
    torch.manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(z.shape[1], hidden), torch.nn.SiLU(), torch.nn.Linear(hidden, 1))
    opt = torch.optim.LBFGS(net.parameters(), max_iter=500, line_search_fn="strong_wolfe")

    def closure() -> torch.Tensor:
        opt.zero_grad()
        loss = (torch.nn.functional.binary_cross_entropy_with_logits(net(z)[:, 0], y, reduction="none") * w).mean()
        loss = loss + l2 * sum((p**2).sum() for p in net.parameters())
        loss.backward()
        return loss

    opt.step(closure)
    first, last = net[0], net[2]
    return PartMetalHead(mean, std, first.weight.detach().double().numpy().T, first.bias.detach().double().numpy(),
                         last.weight.detach().double().numpy()[0], float(last.bias.detach()[0]))
