"""bench/partrough.py: part means in closed form, and its run summary against the evaluate stage's."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from mi_pipeline.configs import EvaluateConfig, GenerateConfig, PredictConfig, ViewsConfig
from mi_pipeline.evaluate.stage import run_evaluate
from mi_pipeline.generate.stage import run_generate
from mi_pipeline.io.rundir import RunDir
from mi_pipeline.render.views_stage import run_views
from mi_pipeline.svbrdf.stage import run_predict

_SPEC = importlib.util.spec_from_file_location("partrough", Path(__file__).parents[1] / "bench" / "partrough.py")
partrough = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(partrough)


def test_part_means_closed_form():
    values = np.array([[0.2, 0.4, 0.9], [0.6, 0.1, 0.5]], np.float32)
    parts = np.array([[1, 1, 2], [1, 3, 2]])
    mask = np.array([[True, True, True], [True, False, True]])
    out = partrough.part_means(values, parts, mask)
    # Part 1: (0.2 + 0.4 + 0.6) / 3; part 2: (0.9 + 0.5) / 2; the uncovered pixel keeps its value.
    np.testing.assert_allclose(out, [[0.4, 0.4, 0.7], [0.4, 0.1, 0.7]], atol=1e-6)


@pytest.fixture(scope="module")
def baseline_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("partrough") / "run"
    run_views("livingroom", out, ViewsConfig(res=(64, 64)), progress=False)
    run_generate(out, GenerateConfig(prompt="oak floor, white plaster walls, velvet sofa", spp=4), progress=False)
    run_predict(out, PredictConfig(predictor="baseline"), progress=False)
    run_evaluate(out, EvaluateConfig(flicker_frames=0))
    return out


def test_run_summary_agrees_with_evaluate_and_bounds(baseline_run):
    summary = partrough.run_summary(RunDir(baseline_run))
    metrics = json.loads((baseline_run / "metrics.json").read_text())
    # The prediction's PSNR is the evaluate stage's per-view roughness mean, computed apart.
    assert summary["predicted"] == pytest.approx(metrics["mean"]["roughness"]["psnr"], abs=1e-9)
    # The GT's part means are the best one value per part: no per-part constant (the prediction's
    # part means among them) does better in any view.
    assert summary["GT part means"] >= summary["predicted part means"]
    # The baseline predicts one roughness per view: its part means are itself, and the right level
    # makes it the best single value of each view, no worse than any other.
    assert summary["predicted part means"] == pytest.approx(summary["predicted"], abs=1e-6)
    assert summary["predicted + view bias"] >= summary["predicted"]
    assert 0.0 <= summary["GT glossy share"] + summary["GT matte share"] <= 1.0
