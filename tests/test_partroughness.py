"""Tests of mi_pipeline.svbrdf.partroughness: the head's inputs, fit, storage, choice and use by the predictor."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mi_pipeline.io.scene_files import read_part_categories
from mi_pipeline.materials.vocab import PART_CATEGORIES
from mi_pipeline.scene.parts import part_mean, part_pixels
from mi_pipeline.svbrdf.calibration import choose_roughness_head
from mi_pipeline.svbrdf.modelio import build_model, save_model
from mi_pipeline.svbrdf.partmetal import FEATURES, part_features
from mi_pipeline.svbrdf.partroughness import (INPUTS, STATISTICS, PartRoughnessHead, fit_roughness_head,
                                              roughness_inputs)
from mi_pipeline.svbrdf.predictors import UNetPredictor, ViewInput
from tests.test_svbrdf import random_view

CATEGORIES = ("wall", "soft")  # part 1 a wall, part 2 a sofa


def _halves(h: int = 16, w: int = 16) -> np.ndarray:
    """Part 1 on the left half, part 2 on the right half, row 0 uncovered."""
    parts = np.ones((h, w), np.int64)
    parts[:, w // 2:] = 2
    parts[0] = 0
    return parts


def _constant_head(value: float) -> PartRoughnessHead:
    """A head whose output is ``value`` whatever its inputs (zero weights, the bias its logit)."""
    n = len(INPUTS)
    return PartRoughnessHead(np.zeros(n), np.ones(n), np.zeros((1, n, 2)), np.zeros((1, 2)), np.zeros((1, 2)),
                             np.full(1, np.log(value / (1 - value))))


def test_roughness_inputs_closed_form():
    parts = _halves()
    roughness = np.where(parts == 1, 0.2, 0.8).astype(np.float32)
    roughness[parts == 2] = np.linspace(0.6, 1.0, int((parts == 2).sum()))
    rgb = np.random.default_rng(0).uniform(0.2, 0.8, (16, 16, 3)).astype(np.float32)
    normals = np.zeros((16, 16, 3), np.float32)
    normals[..., 2] = 1.0
    ids, features, _ = part_features(rgb, normals, parts, np.zeros((5, 16, 16), np.float32))
    x = roughness_inputs(roughness, parts, ids, features, CATEGORIES)
    assert x.shape == (2, len(INPUTS)) and ids.tolist() == [1, 2]
    f = dict(zip(INPUTS, x.T))
    np.testing.assert_allclose(f["roughness mean"], [0.2, 0.8], atol=1e-6)
    np.testing.assert_allclose(f["roughness p10"], [0.2, 0.64], atol=1e-6)
    np.testing.assert_allclose(f["roughness p90"], [0.2, 0.96], atol=1e-6)
    # The image statistics are the part metal head's, and the category is one-hot.
    for name in STATISTICS[3:]:
        np.testing.assert_array_equal(f[name], features[:, FEATURES.index(name)])
    onehot = x[:, len(STATISTICS):]
    assert onehot.sum(axis=1).tolist() == [1.0, 1.0]
    assert [PART_CATEGORIES[i] for i in onehot.argmax(axis=1)] == list(CATEGORIES)
    np.testing.assert_allclose(part_mean(roughness, parts, parts > 0, 3)[ids], [0.2, 0.8], atol=1e-6)


def test_apply_sets_each_part_to_its_value_and_leaves_the_rest():
    parts = _halves()
    parts[1, :3] = 3  # too small a part to have features: it keeps the map's values
    roughness = np.random.default_rng(0).random((16, 16)).astype(np.float32)
    ids = np.array([1, 2])
    out = _constant_head(0.9).apply(roughness, parts, ids, np.zeros((2, len(INPUTS))))
    np.testing.assert_allclose(out[np.isin(parts, ids)], 0.9, atol=1e-6)
    np.testing.assert_array_equal(out[~np.isin(parts, ids)], roughness[~np.isin(parts, ids)])


def test_fit_learns_a_roughness_per_category_and_is_deterministic():
    """Walls at 0.75 and sofas at 0.9, whatever their other statistics: the head learns the
    category's value, and the one in ten walls given a glossy 0.2 does not pull it (a smooth L1)."""
    rng = np.random.default_rng(0)
    n = 600
    cats = rng.integers(0, 2, n)
    inputs = rng.normal(size=(n, len(INPUTS))).astype(np.float32)
    inputs[:, len(STATISTICS):] = 0.0
    inputs[np.arange(n), len(STATISTICS) + np.array([PART_CATEGORIES.index(CATEGORIES[c]) for c in cats])] = 1.0
    targets = np.where(cats == 0, 0.75, 0.9) + rng.normal(0, 0.01, n)
    targets[(cats == 0) & (rng.random(n) < 0.1)] = 0.2
    counts = rng.integers(64, 5000, n)
    head = fit_roughness_head(inputs, targets, counts)
    out = head.output(inputs)
    assert abs(np.median(out[cats == 0]) - 0.75) < 0.03 and abs(np.median(out[cats == 1]) - 0.9) < 0.03
    np.testing.assert_array_equal(fit_roughness_head(inputs, targets, counts).output(inputs), out)


def test_json_round_trip_and_refusal_of_other_inputs():
    head = _constant_head(0.3)
    back = PartRoughnessHead.from_json(head.to_json())
    x = np.random.default_rng(0).normal(size=(4, len(INPUTS)))
    np.testing.assert_array_equal(back.output(x), head.output(x))
    np.testing.assert_allclose(back.output(x), 0.3, atol=1e-6)
    doc = json.loads(head.to_json())
    doc["inputs"] = doc["inputs"][:-1]
    with pytest.raises(ValueError, match="other part inputs"):
        PartRoughnessHead.from_json(json.dumps(doc))


def test_the_per_view_metric_keeps_a_head_only_where_it_helps():
    parts = _halves()
    mask = parts > 0
    gt = np.full((16, 16), 0.8, np.float32)
    rough = [(np.full((16, 16), 0.5, np.float32), gt, mask)] * 2
    ids = np.array([1, 2])
    views = [(parts, ids, np.zeros((2, len(FEATURES)), np.float32), CATEGORIES)] * 2
    kept, score = choose_roughness_head(_constant_head(0.8), rough, views)
    assert kept is not None and score["kept"] and score["after"] > score["before"] + 20
    dropped, score = choose_roughness_head(_constant_head(0.1), rough, views)
    assert dropped is None and not score["kept"]


def test_predictor_applies_the_stored_head_only_on_views_with_part_categories(tmp_path):
    path = tmp_path / "w.safetensors"
    save_model(build_model("unet-rgb"), path, "unet-rgb", metadata={"part_roughness": _constant_head(0.9).to_json()})
    rgb, depth, normals, mask = random_view(32, 32)[:4]
    parts = np.zeros((32, 32), np.int64)
    parts[8:24, 8:24] = 2
    predictor = UNetPredictor("unet-rgb", path)
    with_categories = predictor.predict(ViewInput(rgb, depth, normals, mask, parts=parts, categories=CATEGORIES))
    without = predictor.predict(ViewInput(rgb, depth, normals, mask, parts=parts))
    np.testing.assert_allclose(with_categories["roughness"][parts == 2], 0.9, atol=1e-6)
    np.testing.assert_array_equal(with_categories["roughness"][parts == 0], without["roughness"][parts == 0])
    assert not np.allclose(without["roughness"][parts == 2], 0.9)
    raw = UNetPredictor("unet-rgb", path, calibrated=False).predict(ViewInput(rgb, depth, normals, mask, parts=parts,
                                                                              categories=CATEGORIES))
    np.testing.assert_array_equal(raw["roughness"], without["roughness"])


def test_view_input_checks_its_categories():
    rgb, depth, normals, mask = random_view(8, 8)[:4]
    parts = np.full((8, 8), 2, np.int64)
    with pytest.raises(ValueError, match="every part id"):
        ViewInput(rgb, depth, normals, mask, parts=parts, categories=("wall",))
    with pytest.raises(ValueError, match="every part id"):
        ViewInput(rgb, depth, normals, mask, categories=("wall",))
    with pytest.raises(ValueError, match="unknown part categories lamp"):
        ViewInput(rgb, depth, normals, mask, parts=parts, categories=("wall", "lamp"))


def test_part_categories_are_read_in_id_order(tmp_path):
    parts = [{"id": 2, "name": "sofa", "category": "soft"}, {"id": 1, "name": "walls", "category": "wall"}]
    (tmp_path / "parts.json").write_text(json.dumps({"parts": parts}))
    assert read_part_categories(tmp_path) == ("wall", "soft")


def test_dataset_views_carry_their_scene_categories(tmp_path):
    from mi_pipeline.dataset.torch_dataset import SVBRDFDataset
    from tests.test_svbrdf import write_dataset

    ds = SVBRDFDataset(write_dataset(tmp_path / "data"), split="val")
    view = ds.view(0)
    assert view.categories == ("floor",) and set(np.unique(view.parts)) == {1}


def test_part_pixels_are_each_parts_pixels_in_row_major_order():
    parts = np.random.default_rng(0).integers(0, 5, (12, 9))
    ids = np.array([1, 3, 4, 7])  # 7 is absent
    pixels = part_pixels(parts, ids)
    for pid, sel in zip(ids, pixels):
        np.testing.assert_array_equal(sel, np.flatnonzero(parts.ravel() == pid))
    assert len(pixels[-1]) == 0


def test_a_fit_is_the_mean_of_its_members_each_fitted_alone():
    from mi_pipeline.svbrdf.parthead import MEMBERS, PartMLP, fit_mlp

    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 4))
    y = 1.0 / (1.0 + np.exp(-x[:, 0]))
    counts = rng.integers(64, 500, 200)
    both = fit_mlp(x, y, counts, "charbonnier", hidden=4, seed=3, members=2)
    alone = [fit_mlp(x, y, counts, "charbonnier", hidden=4, seed=s, members=1) for s in (3, 4)]
    assert both.w1.shape == (2, 4, 4) and MEMBERS > 1
    np.testing.assert_allclose(both.output(x), (alone[0].output(x) + alone[1].output(x)) / 2, atol=1e-6)
    # Different starting weights give different members.
    assert not np.allclose(alone[0].w1, alone[1].w1)
    # A document of one perceptron (w1 of shape (F, N), as weights files before the means of several carry) is a mean
    # of one: the same outputs.
    doc = {k: (v[0] if k in ("w1", "b1", "w2") else v) for k, v in alone[0].params().items()}
    doc["b2"] = doc["b2"][0]
    np.testing.assert_array_equal(PartMLP(*PartMLP.params_from(doc)).output(x), alone[0].output(x))
