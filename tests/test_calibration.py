"""Tests of mi_pipeline.svbrdf.calibration: isotonic curves, their storage and use by the predictor."""

from __future__ import annotations

import numpy as np
import pytest
from safetensors import safe_open

from mi_pipeline.cli import main
from mi_pipeline.svbrdf.calibration import (CalibrateConfig, Curve, apply_curves, calibrate, choose_curve,
                                            curves_from_json, curves_to_json, dead_zone, fit_curve,
                                            pool_adjacent_violators)
from mi_pipeline.svbrdf.modelio import build_model, save_model
from mi_pipeline.svbrdf.predictors import UNetPredictor, ViewInput
from tests.test_svbrdf import random_view, write_dataset


def test_pool_adjacent_violators_closed_form():
    np.testing.assert_allclose(pool_adjacent_violators(np.array([0.1, 0.2, 0.7]), np.ones(3)), [0.1, 0.2, 0.7])
    np.testing.assert_allclose(pool_adjacent_violators(np.array([3.0, 1.0, 2.0]), np.ones(3)), [2.0, 2.0, 2.0])
    # A weighted pool is the weighted mean: (3 * 1 + 1 * 0) / 4.
    np.testing.assert_allclose(pool_adjacent_violators(np.array([1.0, 0.0, 2.0]), np.array([3.0, 1.0, 1.0])),
                               [0.75, 0.75, 2.0])


def test_fit_recovers_a_known_miscalibration():
    rng = np.random.default_rng(0)
    score = rng.random(400_000)
    metal = (rng.random(score.size) < score**2).astype(float)  # P(metal | score) = score^2
    curve = fit_curve(score, metal)
    grid = np.linspace(0.05, 0.95, 19)
    np.testing.assert_allclose(curve(grid), grid**2, atol=0.03)
    assert np.all(np.diff(curve.y) >= 0)
    # Least squares among monotone maps: better than the identity and than any constant.
    mse = float(np.mean((curve(score) - metal) ** 2))
    assert mse < float(np.mean((score - metal) ** 2)) and mse < float(np.var(metal))


def test_constant_prediction_maps_to_the_mean():
    curve = fit_curve(np.full(100, 0.3), np.r_[np.zeros(75), np.ones(25)])
    assert curve.x == pytest.approx((0.3,)) and curve(np.array([0.0, 0.3, 1.0])).tolist() == pytest.approx([0.25] * 3)


def test_curve_checks_and_json_round_trip():
    with pytest.raises(ValueError, match="non-decreasing"):
        Curve((0.0, 1.0), (0.6, 0.4))
    with pytest.raises(ValueError, match="as many"):
        Curve((0.0, 1.0), (0.5,))
    curves = {"metallic": Curve((0.0, 0.5, 1.0), (0.0, 0.1, 0.9))}
    assert curves_from_json(curves_to_json(curves)) == curves and curves_from_json(None) == {}
    with pytest.raises(ValueError, match="unknown map"):
        curves_from_json('{"basecolor": {"x": [0], "y": [0]}}')
    maps = {"metallic": np.array([0.25, 0.75], np.float32), "roughness": np.array([0.4], np.float32)}
    out = apply_curves(maps, curves)
    np.testing.assert_allclose(out["metallic"], [0.05, 0.5])
    np.testing.assert_array_equal(out["roughness"], maps["roughness"])


def test_predictor_applies_the_stored_curve(tmp_path):
    path = tmp_path / "w.safetensors"
    flat = {"metallic": Curve((0.0, 1.0), (0.25, 0.25))}
    save_model(build_model("unet-rgb"), path, "unet-rgb", metadata={"calibration": curves_to_json(flat)})
    view = ViewInput(*random_view(32, 32))
    calibrated, raw = UNetPredictor("unet-rgb", path).predict(view), UNetPredictor("unet-rgb", path, calibrated=False).predict(view)
    np.testing.assert_allclose(calibrated["metallic"], 0.25)
    assert not np.allclose(raw["metallic"], 0.25)
    np.testing.assert_array_equal(calibrated["roughness"], raw["roughness"])


def test_dead_zone_is_zero_below_tau_and_the_identity_above():
    curve = dead_zone(0.2)
    np.testing.assert_array_equal(curve(np.array([0.0, 0.1, 0.19])), 0.0)
    np.testing.assert_allclose(curve(np.array([0.3, 0.7, 1.0])), [0.3, 0.7, 1.0], atol=1e-7)
    with pytest.raises(ValueError, match="tau"):
        dead_zone(1.0)


def test_the_per_view_metric_chooses_a_dead_zone_over_the_isotonic_curve():
    """Eight metal-free views the network gives 0.01-0.05, and two where it misses half of the
    metal at those scores: the isotonic curve maps them to the frequency of metal there (0.1),
    which costs every metal-free view most of its PSNR; the dead zone calls them 0 and wins."""
    rng = np.random.default_rng(0)
    mask = np.ones((16, 16), bool)
    views = []
    for k in range(10):
        pred = rng.uniform(0.01, 0.05, (16, 16))
        gt = np.zeros((16, 16))
        if k >= 8:
            gt[:8] = 1.0
        views.append((pred.astype(np.float32), gt.astype(np.float32), mask))
    curve, score = choose_curve("metallic", views)
    assert score["curve"].startswith("dead zone") and score["kept"] and score["after"] > score["before"] + 5
    np.testing.assert_array_equal(curve(views[0][0]), 0.0)
    # Roughness never gets a dead zone (a glossy surface's low roughness is no decision).
    assert choose_curve("roughness", views)[1]["curve"] == "isotonic"


def test_calibrate_fits_on_a_split_and_writes_the_weights(tmp_path):
    data = write_dataset(tmp_path / "data")  # GT roughness 0.5 and metallic 0 everywhere
    src, out = tmp_path / "w.safetensors", tmp_path / "calibrated.safetensors"
    save_model(build_model("unet-rgb"), src, "unet-rgb", half=True)
    scores = calibrate(CalibrateConfig(data=str(data), weights=str(src), out=str(out)))
    # A constant ground truth makes each curve that constant, which no raw network output matches.
    assert scores["roughness"]["after"] > scores["roughness"]["before"] + 20 and scores["roughness"]["kept"]
    assert scores["roughness"]["curve"] == scores["metallic"]["curve"] == "isotonic"
    with safe_open(str(out), framework="pt") as f:
        meta, dtype = f.metadata(), f.get_tensor(next(iter(f.keys()))).dtype
    curves = curves_from_json(meta["calibration"])
    assert set(curves) == {"roughness", "metallic"} and str(dtype) == "torch.float16"
    # Without metal in the data no threshold of the part metal head helps, so none is stored.
    assert not scores["part metal"]["kept"] and "part_metal" not in meta
    np.testing.assert_allclose(curves["roughness"].y, 128 / 255, atol=1e-6)
    np.testing.assert_allclose(curves["metallic"].y, 0.0)
    pred = UNetPredictor("unet-rgb", out).predict(ViewInput(*random_view(32, 32)))
    np.testing.assert_allclose(pred["roughness"], 128 / 255, atol=1e-6)
    # Re-calibrating the metallic alone keeps the roughness curve the weights carry.
    again = tmp_path / "again.safetensors"
    calibrate(CalibrateConfig(data=str(data), weights=str(out), out=str(again), maps=("metallic",)))
    with safe_open(str(again), framework="pt") as f:
        meta = f.metadata()
    assert curves_from_json(meta["calibration"])["roughness"] == curves["roughness"]
    assert meta["calibration_fit"].startswith("metallic: ") and "roughness: " in meta["calibration_fit"]


def test_calibrate_command_rejects_an_empty_split(tmp_path, capsys):
    data = write_dataset(tmp_path / "data")
    src = tmp_path / "w.safetensors"
    save_model(build_model("unet-rgb"), src, "unet-rgb")
    assert main(["calibrate", "--data", str(data), "--weights", str(src), "--split", "test"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'test' split" in err[0] and "empty" in err[0]


def test_calibrate_fits_a_head_alone_and_keeps_what_the_weights_carry(tmp_path):
    """``--maps`` alone with ``--heads roughness``: the curves and the metal head stay as the weights
    carry them, the roughness head is fitted (GT 0.5 everywhere: the head learns it, the raw
    network does not give it) and every part pixel of a held-out view with categories gets its value."""
    from mi_pipeline.svbrdf.partmetal import fit_head
    from tests.test_partmetal import _separable

    data = write_dataset(tmp_path / "data")
    src, out = tmp_path / "w.safetensors", tmp_path / "head.safetensors"
    flat = curves_to_json({"metallic": Curve((0.0, 1.0), (0.0, 0.0))})
    metal = fit_head(*_separable()).to_json()
    save_model(build_model("unet-rgb"), src, "unet-rgb", metadata={"calibration": flat, "calibration_fit": "earlier",
                                                                    "part_metal": metal, "part_metal_fit": "earlier"})
    scores = calibrate(CalibrateConfig(data=str(data), weights=str(src), out=str(out), maps=(), heads=("roughness",)))
    assert set(scores) == {"part roughness"} and scores["part roughness"]["kept"]
    with safe_open(str(out), framework="pt") as f:
        meta = f.metadata()
    assert meta["calibration"] == flat and meta["calibration_fit"] == "earlier" and meta["part_metal"] == metal
    assert "part_roughness" in meta and meta["part_roughness_fit"].endswith("(train split)")
    from mi_pipeline.dataset.torch_dataset import SVBRDFDataset

    # A view of the split the head was not fitted on, drawn as the fitting views were.
    pred = UNetPredictor("unet-rgb", out).predict(SVBRDFDataset(data, split="val").view(0))
    np.testing.assert_allclose(pred["roughness"], 0.5, atol=0.02)
    # A roughness curve re-fitted under a roughness head fitted on the old curve's maps is refused.
    with pytest.raises(ValueError, match="part roughness head reads the roughness curve"):
        calibrate(CalibrateConfig(data=str(data), weights=str(out), out=str(tmp_path / "x.safetensors"),
                                  maps=("roughness",), heads=("metal",)))


def test_calibrate_fits_the_heads_on_further_datasets_too(tmp_path):
    """``head_data``: the heads are fitted on HEAD_SPLIT of DATA and on every view of each further
    dataset: the stored roughness head's input standardisation is the mean over the rows of both,
    computed here by head_rows on each, and its fit names both."""
    from mi_pipeline.dataset.torch_dataset import SVBRDFDataset
    from mi_pipeline.svbrdf.calibration import head_rows
    from mi_pipeline.svbrdf.partroughness import PartRoughnessHead

    data, extra = write_dataset(tmp_path / "data"), write_dataset(tmp_path / "extra", n=8)
    src, out = tmp_path / "w.safetensors", tmp_path / "head.safetensors"
    save_model(build_model("unet-rgb"), src, "unet-rgb")
    calibrate(CalibrateConfig(data=str(data), weights=str(src), out=str(out), maps=(), heads=("roughness",),
                              head_data=(str(extra),)))
    with safe_open(str(out), framework="pt") as f:
        meta = f.metadata()
    assert meta["part_roughness_fit"] == f"{data} (train split), {extra} (all splits)"
    predictor = UNetPredictor("unet-rgb", src, calibrated=False)
    rows = [head_rows(predictor, SVBRDFDataset(d, split=s), 1, None)["roughness_inputs"]
            for d, s in ((data, "train"), (extra, None))]
    assert len(rows[1]) == 8  # one part in every view of both of the extra dataset's splits
    np.testing.assert_allclose(PartRoughnessHead.from_json(meta["part_roughness"]).mean,
                               np.concatenate(rows).mean(axis=0), rtol=1e-5, atol=1e-6)
    # DATA itself as further data would fit the heads on the split that chooses them: refused.
    with pytest.raises(ValueError, match="names DATA itself"):
        CalibrateConfig(data=str(data), weights=str(src), head_data=(str(data) + "/",))
