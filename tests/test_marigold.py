"""marigold-iid with a tiny random pipeline saved by ``save_pretrained`` and loaded through the real loader."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("diffusers")
pytest.importorskip("transformers")

from mi_pipeline import cli  # noqa: E402
from mi_pipeline.svbrdf.marigold import FOLDER, MODELS_ENV, target_channels  # noqa: E402
from tiny_models import APPEARANCE, save_tiny_marigold  # noqa: E402


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("models")
    save_tiny_marigold(root / FOLDER)
    return root


def main(*args: str | Path) -> int:
    return cli.main([str(a) for a in args])


class TestTargets:
    def test_appearance_layout(self):
        assert target_channels(APPEARANCE) == {"basecolor": (0, None, "srgb"), "roughness": (1, 0, "linear"),
                                               "metallic": (1, 1, "linear")}

    def test_lighting_model_is_refused(self):
        lighting = {"target_names": ["albedo", "shading", "residual"], "albedo": {}, "shading": {}, "residual": {}}
        with pytest.raises(ValueError, match="needs the appearance model .* predicts albedo, shading, residual"):
            target_channels(lighting)


def test_mapping_onto_our_conventions(models, monkeypatch):
    """basecolor = the sRGB albedo target decoded to linear; roughness / metallic = the material channels as they are."""
    from mi_pipeline.io.images import srgb_to_linear
    from mi_pipeline.svbrdf.predictors import ViewInput, get_predictor

    pred = get_predictor("marigold-iid", weights=models / FOLDER)
    calls = []
    rng = np.random.default_rng(0)
    albedo, material = rng.random((20, 24, 3), dtype=np.float32), rng.random((20, 24, 3), dtype=np.float32)

    class Out:
        prediction = np.stack([albedo, material])

    monkeypatch.setattr(pred, "pipe", lambda image, **kw: calls.append((image.shape, kw)) or Out())
    view = ViewInput(rng.random((20, 24, 3), dtype=np.float32), np.ones((20, 24), np.float32),
                     np.zeros((20, 24, 3), np.float32), np.ones((20, 24), bool))
    maps = pred.predict(view)
    np.testing.assert_array_equal(maps["basecolor"], srgb_to_linear(albedo))
    np.testing.assert_array_equal(maps["roughness"], material[..., 0])
    np.testing.assert_array_equal(maps["metallic"], material[..., 1])
    assert calls[0][0] == (1, 3, 20, 24)
    assert {k: calls[0][1][k] for k in ("num_inference_steps", "ensemble_size", "processing_resolution")} == {
        "num_inference_steps": 2, "ensemble_size": 1, "processing_resolution": 32}


def test_run_predict_evaluate_from_models_folder(models, monkeypatch, tmp_path, mi):
    monkeypatch.setenv(MODELS_ENV, str(models))
    run = tmp_path / "run"
    assert main("run", "bathroom", "--out", run, "--prompt", "oak floor", "--predictor", "marigold-iid",
                "--marigold.ensemble-size", "3", "--marigold.steps", "1", "--views.res", "40", "32", "--spp", "2",
                "--bake.size", "64", "--relight.frames", "1", "--relight.env-frames", "1", "--relight.res", "32", "32",
                "--relight.spp", "1", "--evaluate.flicker-frames", "0", "--evaluate.atlas-views", "1") == 0
    m = json.loads((run / "metrics.json").read_text())
    assert m["scored"]["predictor"] == "marigold-iid" and m["mean"]["basecolor"]["psnr"] is not None
    config = json.loads((run / "run.json").read_text())["stages"]["predict"]["config"]
    assert config["marigold"] == {"ensemble_size": 3, "steps": 1, "processing_res": None, "seed": 0}
    # The same views through the single-stage command with --weights give the same maps (same seed).
    copy = tmp_path / "copy"
    assert main("views", "bathroom", "--out", copy, "--res", "40", "32") == 0
    assert main("generate", copy, "--prompt", "oak floor", "--spp", "2") == 0
    monkeypatch.delenv(MODELS_ENV)
    assert main("predict", copy, "--predictor", "marigold-iid", "--weights", models / FOLDER,
                "--marigold.ensemble-size", "3", "--marigold.steps", "1") == 0
    for name in ("basecolor", "roughness", "metallic"):
        assert (copy / "views/01" / f"{name}.png").read_bytes() == (run / "views/01" / f"{name}.png").read_bytes()


def test_missing_weights_is_one_line(tmp_path, monkeypatch, capsys, mi):
    monkeypatch.delenv(MODELS_ENV, raising=False)
    run = tmp_path / "run"
    assert main("views", "bathroom", "--out", run, "--res", "24", "24") == 0
    assert main("generate", run, "--spp", "1") == 0
    capsys.readouterr()
    assert main("predict", run, "--predictor", "marigold-iid") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"$MI_PIPELINE_MODELS/{FOLDER}/" in err and "--weights DIR" in err, err
    assert not (run / "views/00/basecolor.png").exists()
    (tmp_path / "empty").mkdir()
    assert main("predict", run, "--predictor", "marigold-iid", "--weights", tmp_path / "empty") == 2
    assert f"no model_index.json in {tmp_path / 'empty'}" in capsys.readouterr().err
    assert main("predict", run, "--predictor", "marigold-iid", "--marigold.processing-res", "30") == 2
    assert "multiple of 8" in capsys.readouterr().err


def test_benchmark_ranks_it(models, monkeypatch, mi):
    from mi_pipeline.evaluate.benchmark import BenchmarkConfig, benchmark, load_predictors

    monkeypatch.setenv(MODELS_ENV, str(models))
    r = benchmark(BenchmarkConfig(Path("unused"), ("bedroom",), ("marigold-iid", "oracle"), res=32, frames=2, spp=1,
                                  atlas_size=64))
    assert r["available"] == ["marigold-iid", "oracle"]
    acc = r["summary"]["marigold-iid"]["accuracy"]
    assert all(np.isfinite(acc[k]["psnr"]) for k in ("basecolor", "roughness", "metallic"))
    monkeypatch.delenv(MODELS_ENV)
    assert "marigold-iid weights not found" in load_predictors(["marigold-iid"])[1]["marigold-iid"]


def test_new_weights_in_the_models_folder_rerun_predict(models, monkeypatch, tmp_path, mi):
    import shutil

    from mi_pipeline.configs import PredictConfig
    from mi_pipeline.svbrdf.stage import run_predict

    root = tmp_path / "models"
    shutil.copytree(models, root)
    monkeypatch.setenv(MODELS_ENV, str(root))
    run = tmp_path / "run"
    assert main("views", "bathroom", "--out", run, "--res", "24", "24") == 0
    assert main("generate", run, "--spp", "1") == 0
    cfg = PredictConfig(predictor="marigold-iid")
    key = run_predict(run, cfg, progress=False).key("predict")
    assert run_predict(run, cfg, progress=False).key("predict") == key
    save_tiny_marigold(root / FOLDER, {**APPEARANCE, "albedo": {"prediction_space": "linear"}})
    assert run_predict(run, cfg, progress=False).key("predict") != key
