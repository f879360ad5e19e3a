"""The benchmark on a tiny fly-through: oracle on top, tables with the paper's rows and columns."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from mi_pipeline.evaluate import tables
from mi_pipeline.evaluate.benchmark import BenchmarkConfig, benchmark, write_outputs
from mi_pipeline.evaluate.metrics import PSNR_MAX_DB

MAPS = ("basecolor", "roughness", "metallic")


@pytest.fixture(scope="module")
def result(mi):
    """1 scene, 6 frames at 64², oracle + baseline (+ unet-hf, never runnable here)."""
    return benchmark(BenchmarkConfig(Path("unused"), ("bedroom",), ("oracle", "baseline", "unet-hf"), res=64, frames=6,
                                     spp=4, atlas_size=256))


@pytest.fixture(scope="module")
def written(result, tmp_path_factory):
    return write_outputs(result, tmp_path_factory.mktemp("bench"))


class TestBenchmark:
    def test_availability(self, result):
        assert result["available"] == ["oracle", "baseline"]
        assert "hyperfeatures" in result["unavailable"]["unet-hf"]

    def test_oracle_is_exact_and_best(self, result):
        s = result["summary"]
        for key in MAPS:
            assert s["oracle"]["accuracy"][key]["psnr"] == pytest.approx(PSNR_MAX_DB)
            assert s["oracle"]["accuracy"][key]["ssim"] == pytest.approx(1.0)
            assert s["oracle"]["accuracy"][key]["ssim"] >= s["baseline"]["accuracy"][key]["ssim"]
        assert s["baseline"]["accuracy"]["basecolor"]["psnr"] < 40.0

    def test_per_scene_fields(self, result):
        m = result["scenes"]["bedroom"]["methods"]["baseline"]
        for key in MAPS:
            assert len(m["flicker"][key]) == 5
            assert m["consistency"][key]["sum"] == pytest.approx(sum(m["flicker"][key]))
            assert 0.0 <= m["consistency"][key]["mean"] <= 1.0
        assert m["ms_per_view"] > 0.0

    def test_tables_written(self, written):
        for key in ("accuracy_md", "accuracy_csv", "consistency_md", "consistency_csv", "md", "html", "json"):
            assert written[key].is_file(), key
        acc = list(csv.reader(written["accuracy_csv"].open()))
        assert acc[0] == ["method"] + [f"{k}_{m}" for k in MAPS for m in ("psnr", "ssim", "lpips")]
        assert [r[0] for r in acc[1:]] == ["oracle", "baseline"]
        assert float(acc[1][1]) == pytest.approx(PSNR_MAX_DB)
        con = list(csv.reader(written["consistency_csv"].open()))
        assert con[0] == ["method", "basecolor_flip", "roughness_flip", "metallic_flip", "ms_per_view"]
        assert len(con) == 3
        md = written["accuracy_md"].read_text()
        assert "| oracle | **58.92** |" in md
        page = written["html"].read_text()
        # The best cell of a column is the paper's green, bold.
        assert f"background:#{tables.PALETTE[-1]}\"><b>58.92</b>" in page
        assert "unavailable: unet-hf" in page
        assert written["flicker_bedroom_basecolor"].is_file()


class TestTables:
    def test_scores_and_colours(self):
        assert tables._scores([1.0, 3.0, None, 2.0], True) == [0.0, 1.0, None, 0.5]
        assert tables._scores([1.0, 3.0], False) == [1.0, 0.0]
        assert tables._scores([2.0, 2.0], True) == [1.0, 1.0]
        assert tables.colour(0.0) == tables.PALETTE[0] and tables.colour(1.0) == tables.PALETTE[-1]

    def test_unknown_predictor(self):
        with pytest.raises(ValueError, match="unknown predictor"):
            benchmark(BenchmarkConfig(Path("unused"), predictors=("nope",)))

    def test_cli_parses(self, monkeypatch, tmp_path):
        from mi_pipeline import cli
        from mi_pipeline.evaluate import benchmark as B

        seen = {}
        monkeypatch.setattr(B, "run_benchmark", lambda cfg: seen.setdefault("cfg", cfg))
        assert cli.main(["benchmark", "--scenes", "bedroom", "kitchen", "--predictors", "baseline", "oracle",
                         "--res", "32", "--frames", "3", "--out", str(tmp_path)]) == 0
        cfg = seen["cfg"]
        assert (cfg.scenes, cfg.predictors, cfg.res, cfg.frames, cfg.out) == (("bedroom", "kitchen"), ("baseline", "oracle"),
                                                                             32, 3, tmp_path)


def test_outside_maps_rank_beside_ours(mi, tmp_path, capsys):
    """--export-inputs writes the frames an outside tool sees; maps:DIR scores what it wrote (here: the exact GT, as EXR)."""
    from mi_pipeline import cli
    from mi_pipeline.evaluate.benchmark import scene_frames
    from mi_pipeline.io.images import read_png, write_exr

    args = ["--scenes", "bedroom", "--res", "32", "--frames", "3", "--spp", "2", "--atlas-size", "64"]
    exchange = tmp_path / "exchange"
    assert cli.main(["benchmark", "--out", str(tmp_path / "unused"), "--export-inputs", str(exchange), *args]) == 0
    assert sorted(p.name for p in exchange.iterdir()) == ["bedroom-000", "bedroom-001", "bedroom-002"]
    for _, _, view, _ in scene_frames("bedroom", 32, 3, spp=2, atlas_size=64):
        # The exported frame is the one the benchmark scores (rendered again from the same seed).
        assert abs(read_png(exchange / view.name / "rgb.png") - view.rgb).max() <= 0.5 / 255 + 1e-6
        for k, v in view.gt.items():
            write_exr(exchange / view.name / f"{k}.exr", v)
    cfg = BenchmarkConfig(tmp_path / "out", ("bedroom",), ("oracle", f"maps:{exchange}"), res=32, frames=3, spp=2,
                          atlas_size=64)
    r = benchmark(cfg)
    assert r["available"] == ["oracle", f"maps:{exchange}"]
    oracle, maps = (r["scenes"]["bedroom"]["methods"][n] for n in r["available"])
    assert oracle["accuracy"] == maps["accuracy"] and oracle["flicker"] == maps["flicker"]
    (exchange / "bedroom-001" / "metallic.exr").unlink()
    with pytest.raises(ValueError, match="view bedroom-001: no metallic.png or metallic.exr"):
        benchmark(cfg)
    with pytest.raises(ValueError, match="given as maps:DIR"):
        benchmark(BenchmarkConfig(tmp_path / "out", predictors=("maps",)))
