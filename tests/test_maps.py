"""Maps from anywhere: the exchange folder's reader, ``--export-inputs`` and the oracle round trip."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from mi_pipeline import cli
from mi_pipeline.io.exchange import read_view_maps
from mi_pipeline.io.images import linear_to_srgb, read_exr, read_png, srgb_to_linear, write_exr, write_png

H, W = 12, 16


def write_view(d: Path, basecolor: np.ndarray, roughness: np.ndarray, metallic: np.ndarray, ext: str = "png") -> None:
    d.mkdir(parents=True, exist_ok=True)
    if ext == "png":
        write_png(d / "basecolor.png", linear_to_srgb(basecolor))
        write_png(d / "roughness.png", roughness, bits=16)
        write_png(d / "metallic.png", metallic)
    else:
        for name, a in (("basecolor", basecolor), ("roughness", roughness), ("metallic", metallic)):
            write_exr(d / f"{name}.exr", a)


@pytest.fixture
def maps() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    return {"basecolor": rng.random((H, W, 3), dtype=np.float32), "roughness": rng.random((H, W), dtype=np.float32),
            "metallic": rng.random((H, W), dtype=np.float32)}


class TestReadViewMaps:
    def test_png_8_and_16_bit(self, tmp_path, maps):
        write_view(tmp_path / "00", **maps)
        out, problems = read_view_maps(tmp_path, "00", H, W)
        assert problems == []
        assert out["basecolor"].shape == (H, W, 3) and out["roughness"].shape == (H, W)
        # basecolor PNG is sRGB: decoded to linear, 8-bit error; the 16-bit roughness keeps 16 bits.
        np.testing.assert_allclose(linear_to_srgb(out["basecolor"]), linear_to_srgb(maps["basecolor"]), atol=0.5 / 255 + 1e-6)
        np.testing.assert_allclose(out["roughness"], maps["roughness"], atol=0.5 / 65535 + 1e-7)
        np.testing.assert_allclose(out["metallic"], maps["metallic"], atol=0.5 / 255 + 1e-6)

    def test_exr_is_linear_and_exact(self, tmp_path, maps):
        write_view(tmp_path / "00", **maps, ext="exr")
        out, problems = read_view_maps(tmp_path, "00", H, W)
        assert problems == []
        for k in maps:
            np.testing.assert_array_equal(out[k], maps[k])

    def test_same_aspect_is_resized(self, tmp_path, maps):
        const = {k: np.full_like(v, 0.25) for k, v in maps.items()}
        write_view(tmp_path / "00", **const, ext="exr")
        out, problems = read_view_maps(tmp_path, "00", 2 * H, 2 * W)
        assert problems == [] and out["metallic"].shape == (2 * H, 2 * W)
        np.testing.assert_allclose(out["basecolor"], 0.25, atol=1e-6)

    def test_grey_rgb_roughness_is_accepted(self, tmp_path, maps):
        write_view(tmp_path / "00", **maps)
        write_png(tmp_path / "00" / "roughness.png", np.repeat(maps["roughness"][..., None], 3, axis=-1))
        out, problems = read_view_maps(tmp_path, "00", H, W)
        assert problems == [] and out["roughness"].shape == (H, W)

    def test_every_problem_is_named(self, tmp_path, maps):
        write_view(tmp_path / "00", **maps, ext="exr")
        write_exr(tmp_path / "00" / "roughness.exr", maps["roughness"] * 3.0)
        write_png(tmp_path / "00" / "metallic.png", maps["metallic"])
        write_exr(tmp_path / "00" / "basecolor.exr", maps["basecolor"][:, :4])
        _, problems = read_view_maps(tmp_path, "00", H, W)
        assert problems[0] == "view 00: basecolor.exr is 4x12, the view is 16x12 (another aspect ratio)"
        assert problems[1].startswith("view 00: roughness.exr has values in [") and "outside [0, 1]" in problems[1]
        assert problems[2] == "view 00: both metallic.png and metallic.exr (keep one)"
        assert read_view_maps(tmp_path, "01", H, W)[1] == [f"view 01: no folder {tmp_path / '01'}"]
        (tmp_path / "02").mkdir()
        write_png(tmp_path / "02" / "roughness.png", maps["basecolor"])
        write_exr(tmp_path / "02" / "metallic.exr", np.full((H, W), np.nan, np.float32))
        assert read_view_maps(tmp_path, "02", H, W)[1] == [
            "view 02: no basecolor.png or basecolor.exr", "view 02: roughness.png is a colour image, roughness must be grey",
            "view 02: metallic.exr holds NaN or infinite values"]


def main(*args: str | Path) -> int:
    return cli.main([str(a) for a in args])


RUN_ARGS = ["--views.res", "48", "40", "--spp", "2", "--bake.size", "128", "--relight.frames", "2", "--relight.env-frames",
            "1", "--relight.res", "32", "32", "--relight.spp", "2", "--evaluate.flicker-frames", "3",
            "--evaluate.flicker-res", "32", "32", "--evaluate.atlas-views", "2"]


@pytest.fixture(scope="module")
def oracle_run(tmp_path_factory, mi) -> Path:
    run = tmp_path_factory.mktemp("maps") / "oracle"
    assert main("run", "bathroom", "--out", run, "--prompt", "oak floor, golden vase", "--predictor", "oracle", *RUN_ARGS) == 0
    return run


def test_export_inputs_then_oracle_maps_reproduce_the_oracle_scores(oracle_run, tmp_path, capsys):
    exchange = tmp_path / "exchange"
    assert main("predict", oracle_run, "--export-inputs", exchange) == 0
    views = json.loads((oracle_run / "cameras.json").read_text())["cameras"]
    assert json.loads((exchange / "cameras.json").read_text())["cameras"] == views
    for c in views:
        d = exchange / c["name"]
        assert sorted(p.name for p in d.iterdir()) == ["depth.exr", "mask.png", "normal.exr", "rgb.png"]
        np.testing.assert_array_equal(read_png(d / "rgb.png"), read_png(oracle_run / "views" / c["name"] / "rgb.png"))
        assert read_exr(d / "depth.exr").shape == (40, 48) and read_exr(d / "normal.exr").shape == (40, 48, 3)
        # The outside tool here is the oracle itself: its predicted maps, as it wrote them.
        for k in ("basecolor", "roughness", "metallic"):
            shutil.copyfile(oracle_run / "views" / c["name"] / f"{k}.png", d / f"{k}.png")
    run = tmp_path / "run"
    shutil.copytree(oracle_run, run)
    assert main("run", "bathroom", "--out", run, "--prompt", "oak floor, golden vase", "--predictor", "maps",
                "--maps", exchange, *RUN_ARGS) == 0
    a, b = (json.loads((r / "metrics.json").read_text()) for r in (oracle_run, run))
    assert b["scored"]["predictor"] == "maps" and json.loads((run / "run.json").read_text())["stages"]["predict"]["config"]["maps"]
    for key in ("per_view", "mean", "atlas", "flicker", "relit"):
        assert a[key] == b[key], key
    for c in views:
        for k in ("basecolor", "roughness", "metallic"):
            assert (run / "views" / c["name"] / f"{k}.png").read_bytes() != b"" and np.array_equal(
                read_png(run / "views" / c["name"] / f"{k}.png"), read_png(oracle_run / "views" / c["name"] / f"{k}.png"))


def test_bad_maps_folder_is_one_line_and_leaves_the_run(oracle_run, tmp_path, capsys):
    exchange = tmp_path / "exchange"
    assert main("predict", oracle_run, "--export-inputs", exchange) == 0
    for c in json.loads((oracle_run / "cameras.json").read_text())["cameras"][1:]:
        for k in ("basecolor", "roughness", "metallic"):
            shutil.copyfile(oracle_run / "views" / c["name"] / f"{k}.png", exchange / c["name"] / f"{k}.png")
    write_png(exchange / "01" / "metallic.png", np.zeros((10, 30), np.float32))
    shutil.rmtree(exchange / "02")
    before = (oracle_run / "run.json").read_text()
    capsys.readouterr()
    assert main("predict", oracle_run, "--predictor", "maps", "--maps", exchange) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "problem(s)" in err, err
    for needle in ("view 00: no basecolor.png or basecolor.exr", "view 01: metallic.png is 30x10, the view is 48x40",
                   f"view 02: no folder {exchange / '02'}"):
        assert needle in err, needle
    assert (oracle_run / "run.json").read_text() == before and not (oracle_run / ".tmp-predict").exists()
    for args, needle in ((["--predictor", "maps"], "--predictor maps needs --maps DIR"),
                         (["--predictor", "oracle", "--maps", exchange], "--maps is read by --predictor maps only"),
                         (["--predictor", "maps", "--maps", tmp_path / "none"], "no such folder")):
        assert main("predict", oracle_run, *args) == 2
        err = capsys.readouterr().err.strip()
        assert needle in err and len(err.splitlines()) == 1, err


def test_srgb_png_round_trip_is_exact_for_every_8_bit_value():
    """Why the round trip can be exact: decode then encode gives every 8-bit sRGB code back."""
    from mi_pipeline.io.images import to_uint8

    codes = np.arange(256, dtype=np.float32) / 255.0
    np.testing.assert_array_equal(to_uint8(linear_to_srgb(srgb_to_linear(codes))), np.arange(256))
