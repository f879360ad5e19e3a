"""Example image -> material assignment per scene part.

Heuristic: the image is reduced to a palette by k-means in CIELAB (numpy only). Palette
colours are ranked by the area they cover; large areas are taken to be the room's large
flat surfaces (largest -> walls, second -> floor, the lightest -> ceiling), the following
ones furniture, soft furnishings and objects, the most saturated one accent objects.
A gloss cue, from the fraction of near-white low-saturation pixels (specular highlights)
and the local contrast, sets a target roughness. Per part category, the library material
among that category's suited ones closest in Lab colour and roughness is picked, and
tinted so that its mean basecolor matches the palette colour.
"""

from __future__ import annotations

import numpy as np

from mi_pipeline.io.images import srgb_to_linear

from . import vocab
from .library import LIBRARY, material_stats, tint_to
from .prompt import Assignment

_RGB_TO_XYZ = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
_WHITE = np.array([0.9505, 1.0, 1.089])


def linear_to_lab(rgb: np.ndarray) -> np.ndarray:
    """Linear sRGB (..., 3) -> CIELAB (..., 3), D65 white."""
    xyz = np.asarray(rgb, dtype=np.float64) @ _RGB_TO_XYZ.T / _WHITE
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(np.maximum(xyz, 0.0)), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], -1)


def kmeans(x: np.ndarray, k: int, seed: int = 0, iters: int = 15) -> tuple[np.ndarray, np.ndarray]:
    """k-means with k-means++ seeding on x (N, D). Returns centres (k', D), k' <= k, and
    labels (N,); empty clusters are dropped."""
    rng = np.random.default_rng(seed)
    centres = [x[rng.integers(len(x))]]
    for _ in range(1, min(k, len(x))):
        d = np.min(((x[:, None] - np.asarray(centres)[None]) ** 2).sum(-1), axis=1)
        if d.sum() <= 0:
            break
        centres.append(x[rng.choice(len(x), p=d / d.sum())])
    c = np.asarray(centres, dtype=np.float64)
    for _ in range(iters):
        labels = np.argmin(((x[:, None] - c[None]) ** 2).sum(-1), axis=1)
        c = np.stack([x[labels == j].mean(0) if np.any(labels == j) else c[j] for j in range(len(c))])
    labels = np.argmin(((x[:, None] - c[None]) ** 2).sum(-1), axis=1)
    used = np.unique(labels)
    return c[used], np.searchsorted(used, labels)


def gloss_cue(image: np.ndarray) -> float:
    """Glossiness in [0, 1] of an sRGB image (H, W, 3): specular-highlight area plus local
    luminance contrast."""
    img = np.asarray(image, dtype=np.float64)
    lum = img @ np.array([0.2126, 0.7152, 0.0722])
    sat = img.max(-1) - img.min(-1)
    highlights = float(np.mean((lum > 0.92) & (sat < 0.08)))
    contrast = float(np.mean(np.abs(np.diff(lum, axis=0)))) + float(np.mean(np.abs(np.diff(lum, axis=1))))
    return float(np.clip(0.7 * np.clip(highlights * 25.0, 0, 1) + 0.3 * np.clip(contrast / 0.1, 0, 1), 0, 1))


def _pick(category: str, target_lin: np.ndarray, target_rough: float) -> Assignment:
    """Suited material nearest in Lab colour and roughness, tinted to the target colour."""
    target_lab = linear_to_lab(target_lin)
    best, best_cost = None, np.inf
    for name in vocab.SUITED[category]:
        mean, rough = material_stats(LIBRARY[name])
        cost = np.linalg.norm(linear_to_lab(mean) - target_lab) / 100.0 + 0.5 * abs(rough - target_rough)
        if cost < best_cost:
            best, best_cost = name, cost
    return Assignment(best, tuple(float(v) for v in tint_to(LIBRARY[best], target_lin)), 1.0)


def assign_from_image(image: np.ndarray, parts: list[tuple[str, str]], seed: int = 0,
                      k: int = 6) -> dict[str, Assignment]:
    """Assign materials to parts from an example image (H, W, 3), sRGB floats in [0, 1].

    parts: (part_name, part_category) pairs. Returns {part_name: Assignment}; the same
    image and seed give the same result. See the module docstring for the heuristic.
    """
    vocab.check_parts(parts)
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 3 or img.shape[2] < 3:
        raise ValueError(f"image must be (H, W, 3), got {img.shape}")
    img = np.clip(img[..., :3], 0.0, 1.0)
    # Subsample to at most ~96 x 96 pixels: enough for a palette, fast for k-means.
    step = max(1, int(np.ceil(max(img.shape[:2]) / 96)))
    small = img[::step, ::step].reshape(-1, 3)
    lin = srgb_to_linear(small).astype(np.float64)
    centres_lab, labels = kmeans(linear_to_lab(lin), k, seed)
    area = np.bincount(labels, minlength=len(centres_lab)) / len(labels)
    colours = np.stack([lin[labels == j].mean(0) for j in range(len(centres_lab))])
    order = list(np.argsort(-area, kind="stable"))
    chroma = np.hypot(centres_lab[:, 1], centres_lab[:, 2])
    ranked = [colours[order[r % len(order)]] for r in range(6)]
    brightest = colours[int(np.argmax(centres_lab[:, 0]))]
    targets = {
        "wall": ranked[0], "floor": ranked[1], "ceiling": brightest, "furniture": ranked[2], "soft": ranked[3],
        "object": colours[int(np.argmax(chroma))], "appliance": ranked[4], "metal_fixture": ranked[5],
        "sanitary": brightest,
    }
    target_rough = 0.85 - 0.7 * gloss_cue(img[::step, ::step])
    picks = {cat: _pick(cat, targets[cat], target_rough) for cat in {c for _, c in parts}}
    return {name: picks[cat] for name, cat in parts}
