"""Monotone calibration of a predictor's roughness and metallic, fitted on a held-out split.

A network trained on a few thousand views is miscalibrated on new ones: its roughness
collapses towards the training mean, and its metallic says 0.2 where, among new pixels
given 0.2, far fewer are metal. The isotonic regression of the ground truth on the
prediction (pool adjacent violators) is the non-decreasing map with the least squared error
on the fitting pixels: for the metallic it turns scores into the frequency of metal among the
pixels given that score (the Brier-optimal probability), for the roughness it stretches a
collapsed range back out. Being monotone, it never reorders pixels, so it cannot invent
structure; it only re-labels the levels the network already separates.

The pooled squared error is not the metric reported, a mean of per-view PSNRs: on a view
without metal a metallic of 0.02 everywhere costs 30 dB that no pooled error sees. So the
metallic also gets the candidates of a metal / not-metal decision, dead zones (values below
tau called 0, the rest kept, :func:`dead_zone`), and the fitting split's per-view metric
picks among them and the isotonic curve.

A :class:`Curve` is stored as knots and applied by linear interpolation, clamped at the ends;
the weights file carries the curves in its metadata (svbrdf/modelio.py), so every use of
the predictor (runs, benchmarks, bench/test_split.py) sees the calibrated maps.
`mi-pipeline calibrate` fits them (:func:`calibrate`), and with them the part heads, fitted on
the parts of another split (the training split by default): the part metal head
(svbrdf/partmetal.py), its threshold picked by the fitting split's per-view metallic PSNR
after the curves, and the part roughness head (svbrdf/partroughness.py), kept where it raises
that split's per-view roughness PSNR after the curves.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from mi_pipeline.dataset.torch_dataset import SVBRDFDataset
    from mi_pipeline.svbrdf.partmetal import PartMetalHead
    from mi_pipeline.svbrdf.partroughness import PartRoughnessHead
    from mi_pipeline.svbrdf.predictors import UNetPredictor

CALIBRATED = ("roughness", "metallic")  # the maps a curve may re-map (linear values in [0, 1])
BINS = 32  # quantile bins of the prediction, and as many equal-width ones (the sparse top end)
DEAD_ZONES = (0.05, 0.1, 0.2, 0.3, 0.5)  # the metallic's candidate decision thresholds tau
# The part metal head's candidate thresholds. A false metal part costs a view without metal most of its PSNR; the
# first heads' thresholds below 0.7 lost in rooms written in modelling tools (model card, "A metal call per part"),
# the head that reads neither a part's share of the view nor saturations gains there from 0.5 ("Metal called from
# what stays true in any room").
HEAD_THRESHOLDS = (0.5, 0.6, 0.7, 0.8, 0.9)
# How far below the best threshold's mean per-view metallic PSNR (dB) a threshold that finds more metal may score.
# That mean is dominated by the views without metal (a map of zeros scores the 58.92-dB cap, one false part most of
# it), so it alone picks thresholds that miss metal (model card, "Metal called from what stays true in any room").
HEAD_PSNR_SLACK = 1.0
# The part heads and the weights-metadata keys each is stored under (the head, the split it was fitted on).
HEADS = {"metal": ("part_metal", "part_metal_fit"), "roughness": ("part_roughness", "part_roughness_fit")}
# The weights-metadata keys calibrate writes: what a copy of calibrated weights must carry over.
CALIBRATION_KEYS = ("calibration", "calibration_fit", *(k for keys in HEADS.values() for k in keys))
_STEP = 1e-4  # width of a dead zone's jump from 0 back to the identity


@dataclass(frozen=True)
class Curve:
    """A non-decreasing map of [0, 1] onto [0, 1]: knots ``x`` (increasing) -> ``y`` (non-decreasing)."""

    x: tuple[float, ...]
    y: tuple[float, ...]

    def __post_init__(self) -> None:
        x, y = np.asarray(self.x, float), np.asarray(self.y, float)
        if x.ndim != 1 or x.shape != y.shape or len(x) < 1:
            raise ValueError(f"a calibration curve needs as many x as y knots (>= 1), got {len(self.x)} and {len(self.y)}")
        if np.any(np.diff(x) <= 0) or np.any(np.diff(y) < 0) or x.min() < 0 or x.max() > 1 or y.min() < 0 or y.max() > 1:
            raise ValueError("a calibration curve's knots must be increasing in x, non-decreasing in y, all in [0, 1]")

    def __call__(self, values: np.ndarray) -> np.ndarray:
        """``values`` (any shape) re-mapped, float32 of the same shape."""
        return np.interp(np.asarray(values, np.float64), self.x, self.y).astype(np.float32)


def pool_adjacent_violators(y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(N,) the non-decreasing sequence closest to (N,) ``y`` in squared error weighted by (N,) ``w`` > 0."""
    means, weights, sizes = [], [], []
    for yi, wi in zip(np.asarray(y, float), np.asarray(w, float)):
        means.append(yi)
        weights.append(wi)
        sizes.append(1)
        # Merge the last two blocks while they violate the order; a block's value is its weighted mean.
        while len(means) > 1 and means[-2] > means[-1]:
            wt = weights[-2] + weights[-1]
            means[-2] = (means[-2] * weights[-2] + means[-1] * weights[-1]) / wt
            weights[-2], sizes[-2] = wt, sizes[-2] + sizes[-1]
            del means[-1], weights[-1], sizes[-1]
    return np.repeat(means, sizes)


def fit_curve(pred: np.ndarray, target: np.ndarray, bins: int = BINS) -> Curve:
    """The isotonic regression of (N,) ``target`` on (N,) ``pred`` (both in [0, 1]) as a :class:`Curve`.

    Pixels are pooled into the union of ``bins`` quantile bins and ``bins`` equal-width bins of
    ``pred``; each bin is a knot at its mean prediction, valued at its mean target, and the knot
    values are made non-decreasing by pool adjacent violators, weighted by pixel counts.
    """
    p, t = np.asarray(pred, np.float64).ravel(), np.asarray(target, np.float64).ravel()
    if p.shape != t.shape or p.size == 0:
        raise ValueError(f"fit_curve needs as many predictions as targets (> 0), got {p.size} and {t.size}")
    edges = np.unique(np.concatenate([np.quantile(p, np.linspace(0, 1, bins + 1)), np.linspace(0, 1, bins + 1)]))
    idx = np.clip(np.searchsorted(edges, p, side="right") - 1, 0, len(edges) - 2)
    count = np.bincount(idx, minlength=len(edges) - 1)
    used = count > 0
    n = count[used].astype(float)
    x = (np.bincount(idx, p, len(edges) - 1)[used] / n).clip(0, 1)
    y = pool_adjacent_violators(np.bincount(idx, t, len(edges) - 1)[used] / n, n).clip(0, 1)
    # Bins are disjoint intervals, so their mean predictions increase strictly.
    return Curve(tuple(float(v) for v in x), tuple(float(v) for v in y))


def dead_zone(tau: float) -> Curve:
    """The map 0 below ``tau`` (in (0, 1)) and the identity above it (a jump of width 1e-4 at tau)."""
    if not 0.0 < tau < 1.0 - _STEP:
        raise ValueError(f"a dead zone's tau must be in (0, 1), got {tau}")
    return Curve((0.0, tau, tau + _STEP, 1.0), (0.0, 0.0, tau + _STEP, 1.0))


def apply_curves(maps: dict[str, np.ndarray], curves: dict[str, Curve]) -> dict[str, np.ndarray]:
    """A copy of predictor ``maps`` with every map that has a curve re-mapped through it."""
    return {k: curves[k](v) if k in curves else v for k, v in maps.items()}


def curves_to_json(curves: dict[str, Curve]) -> str:
    """The metadata string of ``curves``: {"map": {"x": [...], "y": [...]}}."""
    return json.dumps({k: {"x": list(c.x), "y": list(c.y)} for k, c in curves.items()})


def curves_from_json(text: str | None) -> dict[str, Curve]:
    """Inverse of :func:`curves_to_json`; {} for None. Raises ValueError on an unknown map or bad knots."""
    if not text:
        return {}
    raw = json.loads(text)
    unknown = sorted(set(raw) - set(CALIBRATED))
    if unknown:
        raise ValueError(f"calibration for unknown map(s) {', '.join(unknown)}; calibrated maps: {', '.join(CALIBRATED)}")
    return {k: Curve(tuple(v["x"]), tuple(v["y"])) for k, v in raw.items()}


def choose_curve(name: str, views: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                 stride: int = 1) -> tuple[Curve | None, dict]:
    """The curve of map ``name`` over ``views`` of (H, W) prediction, GT and bool coverage mask.

    The candidates are the isotonic curve (fitted on every ``stride``-th covered pixel) and, for
    the metallic, the :data:`DEAD_ZONES`; the one with the best mean per-view PSNR (the metric
    everything reports; the first on ties) is returned when it beats the raw map, else None.
    Scores: {"before", "after", "kept", "curve"}, "curve" naming the best candidate.
    """
    from mi_pipeline.evaluate.metrics import psnr

    def mean_psnr(curve: Curve | None) -> float:
        return float(np.mean([psnr(p if curve is None else curve(p), g, m) for p, g, m in views]))

    pooled = [(p[m][::stride], g[m][::stride]) for p, g, m in views]
    candidates = [fit_curve(np.concatenate([a for a, _ in pooled]), np.concatenate([b for _, b in pooled]))]
    labels = ["isotonic"]
    if name == "metallic":
        candidates += [dead_zone(tau) for tau in DEAD_ZONES]
        labels += [f"dead zone {tau}" for tau in DEAD_ZONES]
    after = [mean_psnr(c) for c in candidates]
    best = int(np.argmax(after))
    before = mean_psnr(None)
    kept = after[best] > before
    return (candidates[best] if kept else None), {"before": before, "after": after[best], "kept": kept,
                                                 "curve": labels[best]}


@dataclass(frozen=True)
class CalibrateConfig:
    """Fit the roughness / metallic calibration of a UNet predictor's weights on a dataset split."""

    data: str
    """Dataset folder in the standard layout (`mi-pipeline dataset`)."""
    weights: str
    """Weights file (.safetensors) to calibrate; the curves of MAPS and its part metal head are replaced, other curves kept."""
    out: str | None = None
    """Where the calibrated weights go (default: overwrite WEIGHTS)."""
    arch: Literal["unet-rgb", "unet-rgb-nogeom"] = "unet-rgb"
    """The weights' predictor."""
    split: str = "val"
    """Split the curves are fitted on (never the test split you report)."""
    maps: tuple[Literal["roughness", "metallic"], ...] = CALIBRATED
    """Maps whose curves are fitted (the others keep the curves WEIGHTS carries; none: `--maps` alone)."""
    stride: int = 2
    """Fit on every STRIDE-th covered pixel of each view (row-major order)."""
    heads: tuple[Literal["metal", "roughness"], ...] = ("metal", "roughness")
    """Part heads fitted: the metal call (svbrdf/partmetal.py) and one roughness per part
    (svbrdf/partroughness.py); each is stored only where it raises SPLIT's mean per-view PSNR of
    its map, and a head not named stays as WEIGHTS carries it."""
    head_split: str = "train"
    """Split whose parts the heads are fitted on (whether each is kept is decided on SPLIT)."""
    head_stride: int = 1
    """Fit the heads on every HEAD_STRIDE-th view of HEAD_SPLIT."""
    head_data: tuple[str, ...] = ()
    """Further dataset folders (other rooms than DATA's) whose every HEAD_STRIDE-th view, of all their splits, the
    heads are fitted on as well."""
    device: str = "cpu"
    """Torch device of the predictions."""

    def __post_init__(self) -> None:
        if self.stride < 1 or self.head_stride < 1:
            raise ValueError(f"calibrate: stride and head-stride must be >= 1, got {self.stride} and {self.head_stride}")
        if self.heads and self.head_split == self.split:
            raise ValueError(f"calibrate: the heads' split must not be the one they are chosen on ({self.split})")
        if any(Path(d).resolve() == Path(self.data).resolve() for d in self.head_data):
            raise ValueError(f"calibrate: --head-data names DATA itself ({self.data}): all its splits would fit the "
                             f"heads, the {self.split} split that chooses them among them")
        if not self.maps and not self.heads:
            raise ValueError("calibrate: name at least one map or head (--maps roughness metallic, --heads metal roughness)")


def calibrate(cfg: CalibrateConfig) -> dict[str, dict]:
    """Fit ``cfg.maps``' curves on ``cfg.split`` and write the weights with them to ``cfg.out``.

    Returns map -> {"before", "after", "kept", "curve"}: the split's mean per-view PSNR (dB,
    covered pixels) of the raw map and of the best candidate curve, whether it is stored (only
    a curve that raises it is) and which it is ("isotonic", "dead zone TAU"); for the heads of
    ``cfg.heads`` also "part metal" (the metallic's, after its curve, without and with the head,
    "threshold T") and "part roughness" (the roughness's likewise). The file is written whole or
    not at all. A roughness head reads the roughness curve's output, so re-fitting the curve of
    weights that carry one needs "roughness" among the heads (ValueError otherwise).
    """
    from safetensors import safe_open

    from mi_pipeline.dataset.torch_dataset import SVBRDFDataset
    from mi_pipeline.svbrdf.modelio import save_model
    from mi_pipeline.svbrdf.partmetal import fit_head, metal_inputs, part_features
    from mi_pipeline.svbrdf.partroughness import fit_roughness_head
    from mi_pipeline.svbrdf.predictors import UNetPredictor

    ds = SVBRDFDataset(cfg.data, split=cfg.split)
    if len(ds) == 0:
        raise ValueError(f"calibrate: the '{cfg.split}' split of {cfg.data} is empty")
    predictor = UNetPredictor(cfg.arch, cfg.weights, cfg.device, calibrated=False)
    if "roughness" in cfg.maps and "roughness" not in cfg.heads and "part_roughness" in predictor.metadata:
        raise ValueError("calibrate: the weights' part roughness head reads the roughness curve being re-fitted; "
                         "fit it again too (--heads ... roughness)")
    kept_curves = {k: c for k, c in curves_from_json(predictor.metadata.get("calibration")).items() if k not in cfg.maps}
    views, parts = [], []
    for i in range(len(ds)):
        view = ds.view(i)
        raw = predictor.raw(view)
        views.append((predictor.maps(view, raw), view.gt, view.mask))
        if cfg.heads:
            parts.append((view.parts, *part_features(view.rgb, view.normals, view.parts, raw)[:2], view.categories))
    curves, scores = dict(kept_curves), {}
    for k in cfg.maps:
        curve, scores[k] = choose_curve(k, [(p[k], g[k], m) for p, g, m in views], cfg.stride)
        if curve is not None:
            curves[k] = curve
    fit = f"{cfg.data} ({cfg.split} split)"
    if not cfg.maps:
        fit = predictor.metadata.get("calibration_fit", "")
    elif kept_curves:  # say where each curve comes from
        fit = f"{', '.join(cfg.maps)}: {fit}; {', '.join(kept_curves)}: {predictor.metadata.get('calibration_fit')}"
    metadata = {"calibration": curves_to_json(curves), "calibration_fit": fit}
    metadata |= {k: predictor.metadata[k] for head, keys in HEADS.items() if head not in cfg.heads
                 for k in keys if k in predictor.metadata}
    if cfg.heads:
        sources = [SVBRDFDataset(cfg.data, split=cfg.head_split), *(SVBRDFDataset(d, split=None) for d in cfg.head_data)]
        fitted = [head_rows(predictor, d, cfg.head_stride, curves.get("roughness")) for d in sources]
        rows = {k: np.concatenate([r[k] for r in fitted]) for k in fitted[0]}
        head_fit = ", ".join([f"{cfg.data} ({cfg.head_split} split)", *(f"{d} (all splits)" for d in cfg.head_data)])
        calibrated = [({k: curves[k](p[k]) if k in curves else p[k] for k in CALIBRATED}, g, m) for p, g, m in views]
        if "metal" in cfg.heads:
            head, scores["part metal"] = choose_threshold(
                fit_head(rows["metal_inputs"], rows["metal"], rows["counts"]),
                [(p["metallic"], g["metallic"], m) for p, g, m in calibrated],
                [(q, ids, metal_inputs(f, ids, c)) for q, ids, f, c in parts])
            if head is not None:
                metadata |= {"part_metal": head.to_json(), "part_metal_fit": head_fit}
        if "roughness" in cfg.heads:
            head, scores["part roughness"] = choose_roughness_head(
                fit_roughness_head(rows["roughness_inputs"], rows["roughness"], rows["counts"]),
                [(p["roughness"], g["roughness"], m) for p, g, m in calibrated], parts)
            if head is not None:
                metadata |= {"part_roughness": head.to_json(), "part_roughness_fit": head_fit}
    with safe_open(cfg.weights, framework="pt") as f:
        half = f.get_slice(next(iter(f.keys()))).get_dtype() == "F16"  # keep the file's storage precision
    out = Path(cfg.out or cfg.weights)
    tmp = out.with_name(out.name + ".tmp")
    save_model(predictor.model, tmp, cfg.arch, half=half, metadata=metadata)
    os.replace(tmp, out)
    return scores


def head_rows(predictor: UNetPredictor, ds: SVBRDFDataset, stride: int, roughness_curve: Curve | None) -> dict[str, np.ndarray]:
    """What the part heads are fitted on, over the parts of every ``stride``-th view of ``ds``: their
    "metal_inputs" (:func:`~mi_pipeline.svbrdf.partmetal.metal_inputs`), (K,) "counts" of pixels,
    (K,) bool "metal" labels (:func:`~mi_pipeline.svbrdf.partmetal.part_is_metal`), their
    "roughness_inputs" (:func:`~mi_pipeline.svbrdf.partroughness.roughness_inputs`, of the
    uncalibrated ``predictor``'s roughness through ``roughness_curve``) and (K,) mean GT "roughness"."""
    from mi_pipeline.svbrdf.partmetal import metal_inputs, part_features, part_is_metal
    from mi_pipeline.scene.parts import part_mean
    from mi_pipeline.svbrdf.partroughness import roughness_inputs

    if len(ds) == 0:
        raise ValueError("calibrate: the part heads' split is empty")
    rows: dict[str, list] = {"metal_inputs": [], "counts": [], "metal": [], "roughness_inputs": [], "roughness": []}
    for i in range(0, len(ds), stride):
        view = ds.view(i)
        raw = predictor.raw(view)
        ids, f, n = part_features(view.rgb, view.normals, view.parts, raw)
        roughness = predictor.maps(view, raw)["roughness"]
        roughness = roughness_curve(roughness) if roughness_curve is not None else roughness
        for key, value in (("metal_inputs", metal_inputs(f, ids, view.categories)), ("counts", n),
                           ("metal", part_is_metal(view.gt["metallic"], view.parts, ids)),
                           ("roughness_inputs", roughness_inputs(roughness, view.parts, ids, f, view.categories)),
                           ("roughness", part_mean(view.gt["roughness"].astype(np.float64), view.parts, view.parts > 0,
                                                   int(view.parts.max()) + 1)[ids])):
            rows[key].append(value)
    return {k: np.concatenate(v) for k, v in rows.items()}


def choose_threshold(head: PartMetalHead, metal: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                     parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> tuple[PartMetalHead | None, dict]:
    """``head`` with the :data:`HEAD_THRESHOLDS` entry that finds metal best (the F1 of metal pixels at 0.5, pooled
    over the views) among those whose mean per-view PSNR of the views' (H, W) metallic, GT and mask in ``metal``
    (their parts, ids and head inputs in ``parts``) is within :data:`HEAD_PSNR_SLACK` of the best one's; None when
    that threshold does not beat the metallic without the head. Scores as :func:`choose_curve`'s, plus its "F1"."""
    from dataclasses import replace

    from mi_pipeline.evaluate.metrics import metal_confusion, precision_recall_f1, psnr

    def scores(threshold: float | None) -> tuple[float, float]:
        maps = [(p if threshold is None else head.apply(p, *q, threshold), g, m) for (p, g, m), q in zip(metal, parts)]
        f1 = precision_recall_f1(sum(metal_confusion(p, g, m) for p, g, m in maps))[2]
        return float(np.mean([psnr(p, g, m) for p, g, m in maps])), f1

    after = [scores(t) for t in HEAD_THRESHOLDS]
    top = max(p for p, _ in after)
    best = max((i for i, (p, _) in enumerate(after) if p >= top - HEAD_PSNR_SLACK), key=lambda i: after[i][1])
    before = scores(None)[0]
    kept = after[best][0] > before
    return (replace(head, threshold=HEAD_THRESHOLDS[best]) if kept else None), {
        "before": before, "after": after[best][0], "F1": after[best][1], "kept": kept,
        "curve": f"threshold {HEAD_THRESHOLDS[best]}"}


def choose_roughness_head(head: PartRoughnessHead, rough: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                          parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, tuple[str, ...]]]
                          ) -> tuple[PartRoughnessHead | None, dict]:
    """``head`` when it raises the mean per-view PSNR of the views' (H, W) roughness, GT and mask in
    ``rough`` (their parts, ids, part features and part categories in ``parts``), else None.
    Scores as :func:`choose_curve`'s."""
    from mi_pipeline.evaluate.metrics import psnr
    from mi_pipeline.svbrdf.partroughness import roughness_inputs

    before = float(np.mean([psnr(p, g, m) for p, g, m in rough]))
    after = float(np.mean([psnr(head.apply(p, q, ids, roughness_inputs(p, q, ids, f, c)), g, m)
                           for (p, g, m), (q, ids, f, c) in zip(rough, parts)]))
    kept = after > before
    return (head if kept else None), {"before": before, "after": after, "kept": kept, "curve": "part roughness head"}
