"""One roughness value per part of a view, from the part's category and statistics over its pixels.

The network's roughness is nearly constant within a part but at the wrong value: near its
training rooms' mean level everywhere (painted walls and fabrics of matte rooms read 0.6 where
they are 0.75-0.9), and it tells glossy parts from rough ones poorly (model card), while the
GT roughness of a view with each part set to its mean scores far above it. What a part is
(its category: a wall, a sofa, a basin) says much of its roughness in
an indoor scene, and scenes carry it: procedural rooms name it, and loaders take it from the
object names a modelling tool writes (or the part's shape). :class:`PartRoughnessHead`, the
perceptron of svbrdf/parthead.py over the part's category and :data:`STATISTICS` of its
pixels (the network's roughness there, how its highlights and reflections stand out against
the network's basecolor), gives each part one
roughness. It is fitted on a training split's parts to their mean GT roughness by a smooth
L1, kept only where it raises a held-out split's per-view roughness PSNR
(`mi-pipeline calibrate`, svbrdf/calibration.py), and stored in the weights' metadata.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from mi_pipeline.materials.vocab import PART_CATEGORIES
from mi_pipeline.scene.parts import part_pixels
from mi_pipeline.svbrdf.parthead import PartMLP, category_onehot, fit_mlp
from mi_pipeline.svbrdf.partmetal import FEATURES

# Of the part metal head's FEATURES, those that show how glossy a part looks (not its colour: a prompt gives any
# material any colour).
_IMAGE = ("luminance cv", "luminance p95 / median", "highlight share", "saturation", "highlight saturation",
          "basecolor luminance cv", "basecolor saturation", "shading cv", "shading p95 / median", "raw roughness mean",
          "raw roughness p10", "raw roughness p90", "facing", "image gradient", "basecolor gradient",
          "image / basecolor gradient")
STATISTICS = ("roughness p10", "roughness p90", "roughness mean", *_IMAGE)
INPUTS = (*STATISTICS, *(f"category {c}" for c in PART_CATEGORIES))
_IMAGE_COLUMNS = [FEATURES.index(k) for k in _IMAGE]
L2 = 1e-4
"""The fit's weight penalty (chosen among 1e-4, 3e-4 and 1e-3 on the seed-22 dataset's val split; model card)."""


def roughness_inputs(roughness: np.ndarray, parts: np.ndarray, ids: np.ndarray, features: np.ndarray,
                     categories: tuple[str, ...]) -> np.ndarray:
    """(K, len(INPUTS)) float32 head inputs of the parts ``ids``.

    roughness: (H, W) the predictor's roughness in [0, 1] (after its calibration curve); parts:
    (H, W) int part ids; ids: (K,) the parts (:func:`~mi_pipeline.svbrdf.partmetal.part_features`'
    ids) with their (K, len(FEATURES)) ``features``; categories: the category of each part id
    (``categories[id - 1]``), one of PART_CATEGORIES, one-hot encoded.
    """
    flat = np.asarray(roughness).ravel()
    rows = []
    for sel in part_pixels(parts, ids):
        r = flat[sel]
        rows.append([*np.percentile(r, [10, 90]), r.mean()])
    stats = np.asarray(rows, np.float32).reshape(len(ids), 3)
    return np.concatenate([stats, np.asarray(features, np.float32)[:, _IMAGE_COLUMNS], category_onehot(ids, categories)],
                          axis=1)


@dataclass(frozen=True, eq=False)
class PartRoughnessHead(PartMLP):
    """A part's roughness: the :class:`~mi_pipeline.svbrdf.parthead.PartMLP` of its standardised :data:`INPUTS`."""

    def apply(self, roughness: np.ndarray, parts: np.ndarray, ids: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """(H, W) ``roughness`` with every part of ``ids`` set to the head's value for it (its (K, F) ``inputs``)."""
        out = np.asarray(roughness, np.float32).copy().ravel()
        for sel, value in zip(part_pixels(parts, ids), self.output(inputs)):
            out[sel] = value
        return out.reshape(np.shape(roughness))

    def to_json(self) -> str:
        """The weights-metadata string of the head."""
        return json.dumps({"inputs": list(INPUTS), **self.params()})

    @classmethod
    def from_json(cls, text: str) -> PartRoughnessHead:
        """Inverse of :meth:`to_json`; ValueError when the inputs are not this version's."""
        raw = json.loads(text)
        if tuple(raw["inputs"]) != INPUTS:
            raise ValueError("the weights' part roughness head was fitted on other part inputs; re-run mi-pipeline calibrate")
        return cls(*PartMLP.params_from(raw))


def fit_roughness_head(inputs: np.ndarray, targets: np.ndarray, counts: np.ndarray, seed: int = 0) -> PartRoughnessHead:
    """The head fitted to (K, F) part ``inputs`` and their (K,) mean GT roughness by the smooth L1 of
    :func:`~mi_pipeline.svbrdf.parthead.fit_mlp` (parts weighed by the square root of their (K,)
    pixel ``counts``, weights penalised by :data:`L2`); deterministic for a ``seed``."""
    mlp = fit_mlp(inputs, targets, counts, "charbonnier", l2=L2, seed=seed)
    return PartRoughnessHead(mlp.mean, mlp.std, mlp.w1, mlp.b1, mlp.w2, mlp.b2)
