"""Tests of mi_pipeline.svbrdf.partmetal: part features, the head's fit, storage and use by the predictor."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mi_pipeline.io.images import LUMINANCE
from mi_pipeline.svbrdf.calibration import choose_threshold
from mi_pipeline.svbrdf.modelio import build_model, save_model
from mi_pipeline.svbrdf.partmetal import (FEATURES, INPUTS, METAL_GAIN, MIN_PIXELS, STATISTICS, PartMetalHead,
                                          fit_head, metal_basecolor, metal_inputs, part_features, part_is_metal)
from mi_pipeline.svbrdf.predictors import UNetPredictor, ViewInput
from tests.test_svbrdf import random_view


def _two_parts(h: int = 16, w: int = 16) -> np.ndarray:
    """Part 1 on the left half, part 2 on the right half but for a few pixels of part 3, row 0 uncovered."""
    parts = np.ones((h, w), np.int64)
    parts[:, w // 2:] = 2
    parts[1, :3] = 3
    parts[0] = 0
    return parts


def test_part_features_closed_form():
    parts = _two_parts()
    rgb = np.full((16, 16, 3), 0.5, np.float32)
    raw = np.zeros((5, 16, 16), np.float32)
    raw[4][parts == 1], raw[4][parts == 2] = -0.5, 0.5  # decoded metallic 0.25 and 0.75
    normals = np.zeros((16, 16, 3), np.float32)
    normals[..., 2] = 1.0
    normals[:, 12:] = [1.0, 0.0, 0.0]  # part 2 folds: half of it faces +z, half +x
    ids, features, counts = part_features(rgb, normals, parts, raw)
    # Part 3 has 3 pixels, below MIN_PIXELS; uncovered pixels are no part.
    assert ids.tolist() == [1, 2] and counts.tolist() == [(parts == 1).sum(), (parts == 2).sum()]
    assert MIN_PIXELS > 3 and features.shape == (2, len(FEATURES))
    f = dict(zip(FEATURES, features.T))
    np.testing.assert_allclose(f["raw metallic mean"], [-0.5, 0.5])
    np.testing.assert_allclose(f["metallic mean"], [0.25, 0.75])
    np.testing.assert_allclose(f["roughness mean"], 0.5)
    # A flat grey image: no spread of luminance, no highlight, no saturation.
    np.testing.assert_allclose(f["luminance cv"], 0.0, atol=1e-6)
    np.testing.assert_allclose(f["highlight share"], 0.0)
    np.testing.assert_allclose(f["saturation"], 0.0, atol=1e-6)
    # Part 1 is flat; part 2's mean normal is (1, 0, 1) / 2 over its 15 rows of 8 pixels.
    np.testing.assert_allclose(f["normal spread"], [0.0, 1.0 - np.sqrt(0.5)], atol=1e-6)
    np.testing.assert_allclose(f["facing"], [1.0, 0.5])
    # A flat image over a flat basecolor: the shading is one value, no edge anywhere.
    for name in ("basecolor luminance cv", "basecolor saturation", "shading cv", "image gradient", "basecolor gradient",
                 "image / basecolor gradient", "raw roughness mean", "raw roughness p10", "raw roughness p90"):
        np.testing.assert_allclose(f[name], 0.0, atol=1e-6)
    np.testing.assert_allclose(f["shading p95 / median"], 1.0, rtol=1e-3)
    # A part is metal where its GT metallic averages above one half.
    metallic = np.where(parts == 1, 0.4, 0.6).astype(np.float32)
    assert part_is_metal(metallic, parts, ids).tolist() == [False, True]
    # The head's inputs: the features, then the category one-hot (part 1 a sofa, part 2 a fridge).
    x = metal_inputs(features, ids, ("soft", "appliance", "object"))
    n = len(STATISTICS)
    assert x.shape == (2, len(INPUTS)) and INPUTS[:n] == STATISTICS and set(STATISTICS) <= set(FEATURES)
    np.testing.assert_array_equal(x[:, :n], features[:, [FEATURES.index(k) for k in STATISTICS]])
    onehot = dict(zip(INPUTS[n:], x[:, n:].T))
    assert onehot["category soft"].tolist() == [1, 0] and onehot["category appliance"].tolist() == [0, 1]
    assert x[:, n:].sum() == 2


@pytest.mark.parametrize("size", [16, 32])
def test_gradients_read_an_edge_of_the_image_the_same_at_any_resolution(size):
    from mi_pipeline.io.images import linear_to_srgb

    # One part, the image's linear grey steps from 0.2 to 0.8 halfway across, the basecolor is flat.
    grey = np.where(np.arange(size) < size // 2, 0.2, 0.8).astype(np.float32)
    rgb = np.repeat(linear_to_srgb(np.broadcast_to(grey, (size, size)))[..., None], 3, axis=2)
    normals = np.zeros((size, size, 3), np.float32)
    normals[..., 2] = 1.0
    _, features, _ = part_features(rgb, normals, np.ones((size, size), np.int64), np.zeros((5, size, size), np.float32))
    f = dict(zip(FEATURES, features[0]))
    # Each of the `size` rows crosses the edge once: mean step size / size pixels, times the image height.
    step = np.log(0.8 + 1e-3) - np.log(0.2 + 1e-3)
    np.testing.assert_allclose(f["image gradient"], step, rtol=1e-3)
    assert f["basecolor gradient"] == 0.0 and f["image / basecolor gradient"] == pytest.approx(step / (1e-3 * size),
                                                                                                  rel=1e-3)


def _separable(n: int = 1000, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    inputs = rng.normal(size=(n, len(INPUTS))).astype(np.float32)
    return inputs, inputs[:, 0] + 0.5 * inputs[:, 3] > 0.3, rng.integers(64, 5000, n)


def test_fit_head_separates_a_separable_problem_and_is_deterministic():
    features, metal, counts = _separable()
    head = fit_head(features, metal, counts)
    test_features, test_metal, _ = _separable(seed=1)
    p = head.probability(test_features)
    assert p.dtype == np.float32 and np.mean((p > 0.5) == test_metal) > 0.95
    np.testing.assert_array_equal(fit_head(features, metal, counts).probability(test_features), p)


def test_apply_calls_whole_parts_metal():
    features, metal, counts = _separable(8)
    head = fit_head(*_separable())
    parts = np.repeat(np.arange(1, 9), 16).reshape(8, 16)
    metallic = np.full(parts.shape, 0.1, np.float32)
    out = head.apply(metallic, parts, np.arange(1, 9), features)
    called = head.probability(features) > 0.5
    assert called.any() and not called.all()
    np.testing.assert_array_equal(out, np.where(called[parts - 1], 1.0, 0.1).astype(np.float32))
    np.testing.assert_array_equal(head.apply(metallic, parts, np.arange(1, 9), features, threshold=1.0), metallic)


def test_json_round_trip_and_version_check():
    head = fit_head(*_separable())
    back = PartMetalHead.from_json(head.to_json())
    features = _separable(seed=2)[0]
    np.testing.assert_array_equal(back.probability(features), head.probability(features))
    assert back.threshold == head.threshold
    doc = json.loads(head.to_json())
    doc["features"] = doc["features"][:-1]
    with pytest.raises(ValueError, match="other part features"):
        PartMetalHead.from_json(json.dumps(doc))
    doc["features"] = list(FEATURES)  # a head of before the categories is refused too
    with pytest.raises(ValueError, match="other part features"):
        PartMetalHead.from_json(json.dumps(doc))


def test_the_category_tells_metal_where_the_statistics_do_not():
    """Parts whose statistics are noise alike, metal where they are appliances: the head learns the category."""
    rng = np.random.default_rng(0)
    n = 400
    categories = rng.choice(["appliance", "soft"], n)
    features = rng.normal(size=(n, len(FEATURES))).astype(np.float32)
    ids = np.arange(1, n + 1)
    head = fit_head(metal_inputs(features, ids, tuple(categories)), categories == "appliance", rng.integers(64, 5000, n))
    probe = metal_inputs(rng.normal(size=(2, len(FEATURES))), np.array([1, 2]), ("appliance", "soft"))
    p = head.probability(probe)
    assert p[0] > 0.9 and p[1] < 0.1


def test_metal_basecolor_closed_form():
    """Each part's pixels called metal take their mean chromaticity at the metals' luminance (clipped to 1); the part's
    other pixels, the parts not called and pixels without a part keep their basecolor."""
    rng = np.random.default_rng(3)
    base = rng.uniform(0.02, 0.3, (8, 8, 3)).astype(np.float32)
    parts = np.zeros((8, 8), np.int64)
    parts[:4, :4], parts[:4, 4:], parts[4:, :] = 1, 2, 3
    metallic = np.zeros((8, 8), np.float32)
    metallic[:4, :4] = 1.0          # part 1 metal
    metallic[4:6, :] = 0.7          # half of part 3 above 0.5
    metallic[6:, :] = 0.49
    base[:4, 4:] = (0.9, 0.1, 0.02)  # part 2, saturated, stays dielectric
    out = metal_basecolor(base, metallic, parts)
    mean1 = base[:4, :4].reshape(-1, 3).mean(axis=0)
    np.testing.assert_allclose(out[:4, :4], np.broadcast_to(mean1 * METAL_GAIN, (4, 4, 3)), rtol=1e-5)
    mean3 = base[4:6].reshape(-1, 3).mean(axis=0)
    np.testing.assert_allclose(out[4:6], np.broadcast_to(mean3 * METAL_GAIN, (2, 8, 3)), rtol=1e-5)
    np.testing.assert_array_equal(out[6:], base[6:])
    np.testing.assert_array_equal(out[:4, 4:], base[:4, 4:])
    # A bright metal's luminance stops at 1, its chromaticity kept but for the clipped channel; nothing without a
    # part changes.
    colour = np.array([0.95, 0.6, 0.3], np.float32)
    bright = metal_basecolor(np.full((2, 2, 3), colour, np.float32), np.ones((2, 2)), np.ones((2, 2), int))
    np.testing.assert_allclose(bright[0, 0], np.minimum(colour / (colour @ LUMINANCE), 1.0), rtol=1e-5)
    free = metal_basecolor(base, np.ones((8, 8)), np.zeros((8, 8), int))
    np.testing.assert_array_equal(free, base)
    assert out.dtype == np.float32 and not np.shares_memory(out, base)


def test_predictor_applies_the_stored_head_on_views_whose_parts_have_categories(tmp_path):
    path = tmp_path / "w.safetensors"
    model = build_model("unet-rgb")
    # A head whose threshold every probability clears: every part of at least MIN_PIXELS pixels is called metal.
    head = PartMetalHead(np.zeros(len(INPUTS)), np.ones(len(INPUTS)), np.zeros((1, len(INPUTS), 2)), np.zeros((1, 2)),
                         np.zeros((1, 2)), np.zeros(1), threshold=0.25)
    save_model(model, path, "unet-rgb", metadata={"part_metal": head.to_json()})
    rgb, depth, normals, mask = random_view(32, 32)[:4]
    parts = np.zeros((32, 32), np.int64)
    parts[8:24, 8:24] = 4
    categories = ("wall", "floor", "soft", "appliance")
    with_parts = UNetPredictor("unet-rgb", path).predict(ViewInput(rgb, depth, normals, mask, parts=parts,
                                                                   categories=categories))
    without = UNetPredictor("unet-rgb", path).predict(ViewInput(rgb, depth, normals, mask, parts=parts))
    uncalibrated = UNetPredictor("unet-rgb", path, calibrated=False).predict(ViewInput(rgb, depth, normals, mask, parts=parts,
                                                                                       categories=categories))
    np.testing.assert_array_equal(with_parts["metallic"][parts == 4], 1.0)
    # The part called metal gets one basecolor, brighter than the network's mean there; the rest keeps the network's.
    called = with_parts["basecolor"][parts == 4]
    np.testing.assert_allclose(called, np.broadcast_to(called[0], called.shape))
    assert called[0] @ LUMINANCE > without["basecolor"][parts == 4].mean(axis=0) @ LUMINANCE
    np.testing.assert_array_equal(with_parts["basecolor"][parts == 0], without["basecolor"][parts == 0])
    np.testing.assert_array_equal(with_parts["metallic"][parts == 0], without["metallic"][parts == 0])
    assert not np.any(without["metallic"][parts == 4] == 1.0)
    np.testing.assert_array_equal(uncalibrated["metallic"], without["metallic"])
    raw = UNetPredictor("unet-rgb", path, calibrated=False)
    view = ViewInput(rgb, depth, normals, mask, parts=parts, categories=categories)
    np.testing.assert_array_equal(raw.predict(view)["basecolor"], raw.predict(ViewInput(rgb, depth, normals, mask))["basecolor"])
    with pytest.raises(ValueError, match="parts must be"):
        ViewInput(rgb, depth, normals, mask, parts=parts[:16])


def test_the_per_view_metric_keeps_a_head_only_where_it_helps():
    """Two views, each of a metal part and a dielectric part; a head that ranks them right is kept
    at the threshold that separates them, one that ranks them the wrong way round is not."""
    parts = np.repeat([1, 2], 8 * 16).reshape(16, 16)
    gt = np.where(parts == 1, 1.0, 0.0).astype(np.float32)
    mask = np.ones((16, 16), bool)
    metal = [(np.zeros((16, 16), np.float32), gt, mask)] * 2
    inputs = np.zeros((2, len(INPUTS)), np.float32)
    inputs[:, 0] = [1.0, -1.0]
    views = [(parts, np.array([1, 2]), inputs)] * 2
    w1 = np.zeros((1, len(INPUTS), 1))
    w1[0, 0, 0] = 10.0  # probability of part 1 about 1, of part 2 about 0.3
    right = PartMetalHead(np.zeros(len(INPUTS)), np.ones(len(INPUTS)), w1, np.zeros((1, 1)), np.ones((1, 1)), -np.ones(1))
    kept, score = choose_threshold(right, metal, views)
    assert kept is not None and score["kept"] and score["after"] > score["before"] + 20
    wrong = PartMetalHead(right.mean, right.std, -w1, right.b1, right.w2, right.b2)
    dropped, score = choose_threshold(wrong, metal, views)
    assert dropped is None and not score["kept"]


def test_the_threshold_that_finds_more_metal_wins_within_the_psnr_slack():
    """Three 16x16 views of two parts: a metal part of 128 pixels at probability 0.68, one of 40 pixels at 0.55 and
    a dielectric part of 48 pixels at 0.55, each beside a part at 0.46. At 0.6 only the first is called (F1 256 /
    296), at 0.5 all three (F1 336 / 384, higher); the mean per-view PSNR prefers 0.6 by 0.26 dB (the false part
    costs its view more than the small metal part gains), so within the 1-dB slack 0.5 is chosen and without it 0.6."""
    from unittest import mock

    import mi_pipeline.svbrdf.calibration as calibration

    mask = np.ones((16, 16), bool)
    rows = []
    for pixels, x, is_metal in ((128, 1.0, True), (40, 0.35, True), (48, 0.35, False)):
        parts = np.full(256, 2)
        parts[:pixels] = 1
        parts = parts.reshape(16, 16)
        inputs = np.zeros((2, len(INPUTS)), np.float32)
        inputs[:, 0] = [x, -3.0]  # first input -> probability sigmoid(silu(x)): 0.68, 0.55; 0.46 for -3
        gt = np.where((parts == 1) & is_metal, 1.0, 0.0).astype(np.float32)
        rows.append(((np.zeros((16, 16), np.float32), gt, mask), (parts, np.array([1, 2]), inputs)))
    metal, views = [r[0] for r in rows], [r[1] for r in rows]
    w1 = np.zeros((1, len(INPUTS), 1))
    w1[0, 0, 0] = 1.0
    head = PartMetalHead(np.zeros(len(INPUTS)), np.ones(len(INPUTS)), w1, np.zeros((1, 1)), np.ones((1, 1)), np.zeros(1))
    chosen, score = choose_threshold(head, metal, views)
    assert chosen.threshold == 0.5 and score["F1"] == pytest.approx(336 / 384) and score["kept"]
    with mock.patch.object(calibration, "HEAD_PSNR_SLACK", 0.0):
        chosen, score = choose_threshold(head, metal, views)
    assert chosen.threshold == 0.6 and score["F1"] == pytest.approx(256 / 296)


def test_bench_partmetal_refuses_weights_without_a_head(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    path = tmp_path / "w.safetensors"
    save_model(build_model("unet-rgb"), path, "unet-rgb")
    repo = Path(__file__).parents[1]
    r = subprocess.run([sys.executable, str(repo / "bench" / "partmetal.py"), str(tmp_path), "--weights", str(path)],
                       capture_output=True, text=True, cwd=repo, env={"PYTHONPATH": str(repo), "PATH": "/usr/bin:/bin"})
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1 and len(lines) == 1 and "carry no part metal head" in lines[0]


def test_percentiles_agree_with_numpy():
    from mi_pipeline.svbrdf.partmetal import _percentiles

    rows = np.random.default_rng(0).normal(size=(3, 101))
    for n in (1, 2, 7, 101):
        np.testing.assert_allclose(_percentiles(rows[:, :n], (10, 50, 90, 95)),
                                   np.percentile(rows[:, :n], [10, 50, 90, 95], axis=1).T, rtol=1e-12)
