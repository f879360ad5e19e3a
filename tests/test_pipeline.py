"""End to end on a tiny configuration: every stage, the report in a real browser, bad input."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from mi_pipeline.configs import (BakeConfig, EvaluateConfig, GenerateConfig, PredictConfig, RelightConfig, RunConfig,
                                 ViewsConfig)
from mi_pipeline.pipeline import run_all

TINY = RunConfig(generate=GenerateConfig(prompt="oak floor, white plaster walls, golden vase", spp=4),
                 predict=PredictConfig(predictor="oracle"), views=ViewsConfig(res=(64, 64)), bake=BakeConfig(size=256),
                 relight=RelightConfig(frames=2, env_frames=1, res=(48, 48), spp=4),
                 evaluate=EvaluateConfig(flicker_frames=4, flicker_res=(48, 48)))


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("e2e") / "run"
    run_all("bathroom", out, TINY, progress=False)
    return out


def test_all_outputs_exist(tiny_run):
    for rel in ("run.json", "cameras.json", "scene/mesh.ply", "views/00/rgb.png", "views/04/known.png",
                "views/02/basecolor.png", "views/02/gt_basecolor.exr", "atlas/basecolor.png", "atlas/weight.exr",
                "export/scene.glb", "export/scene.obj", "export/scene.xml", "relit/turntable_light.mp4",
                "metrics.json", "flicker.png", "report.html"):
        assert (tiny_run / rel).is_file(), rel
    stages = json.loads((tiny_run / "run.json").read_text())["stages"]
    assert {"views", "generate", "predict", "bake", "export", "relight", "evaluate"} <= set(stages)
    assert all(s["seconds"] >= 0 for s in stages.values())
    # CPU time of the process, all threads: the path tracing of generate takes some; a stage
    # cannot use more than every core for its whole wall time.
    assert stages["generate"]["cpu_seconds"] > 0
    assert all(0 <= s["cpu_seconds"] <= s["seconds"] * os.cpu_count() + 0.5 for s in stages.values())


def test_oracle_accuracy_and_relit_error(tiny_run):
    m = json.loads((tiny_run / "metrics.json").read_text())
    # The oracle predicts the GT itself (8-bit PNG round trip): near-perfect per-view maps.
    assert m["mean"]["basecolor"]["psnr"] > 40 and m["mean"]["roughness"]["psnr"] > 40
    # Relit renders of the oracle-baked atlas and of the GT atlas use the same samples; what
    # differs is the 256² atlas resampling and the texels no 64² view saw.
    assert m["relit"]["psnr"] > 20
    # The oracle-baked atlas looked up from novel views matches the GT atlas where views saw it.
    assert m["atlas"]["basecolor"]["psnr"] > 25 and m["atlas"]["metallic"]["psnr"] > 25
    # Flicker along the fly-through, for the baked atlas and for the GT atlas (the floor):
    # the oracle-baked atlas is the GT atlas resampled, so it scores no more than twice the floor.
    assert set(m["flicker"]) == {"atlas", "gt"}
    for k in ("basecolor", "roughness", "metallic"):
        assert 0 < m["flicker"]["atlas"][k]["mean"] < 2 * m["flicker"]["gt"][k]["mean"] < 0.4
    assert "Consistency: flicker" in (tiny_run / "report.html").read_text()


def test_first_view_known_mask_is_empty_and_later_views_reuse_pixels(tiny_run):
    from mi_pipeline.io.images import read_png

    assert read_png(tiny_run / "views/00/known.png").max() == 0
    assert read_png(tiny_run / "views/01/known.png").mean() > 0.2


def test_stage_rerun_is_skipped(tiny_run):
    before = json.loads((tiny_run / "run.json").read_text())["stages"]["bake"]["finished"]
    from mi_pipeline.atlas.stage import run_bake

    run_bake(tiny_run, TINY.bake)
    assert json.loads((tiny_run / "run.json").read_text())["stages"]["bake"]["finished"] == before


def test_report_images_are_files_beside_the_page(tiny_run):
    page = (tiny_run / "report.html").read_text()
    assert "base64" not in page and 'src="report/model-viewer.min.js"' in page
    # The tiny run's views are the shipped bathroom's paper schedule; the bake says what they saw.
    unseen = json.loads((tiny_run / "run.json").read_text())["stages"]["bake"]["stats"]["unseen_fraction"]
    assert "5 views, the paper schedule" in page
    assert f"{100 * (1 - unseen):.0f}% of the surface seen by a view" in page
    for ref in re.findall(r'(?:src|href)="([^"#?]+)"', page):
        assert (tiny_run / ref).is_file(), ref
    # Heat maps of |pred - GT| beside each view: the oracle's are black up to 8-bit rounding.
    from mi_pipeline.io.images import read_png

    err = read_png(tiny_run / "report/full/02_err_roughness.jpg")
    assert err.shape == (64, 64, 3) and err.mean() < 0.05
    assert (tiny_run / "export/gt.glb").is_file()


def test_heat_map_colours_and_error():
    from mi_pipeline.evaluate.report import HEAT_MAX, HEAT_RAMP, abs_error, heat_colours

    c = heat_colours(np.array([[0.0, HEAT_MAX / 4, HEAT_MAX, 2 * HEAT_MAX]]))
    np.testing.assert_allclose(c[0], [HEAT_RAMP[0], HEAT_RAMP[1], HEAT_RAMP[-1], HEAT_RAMP[-1]], atol=1e-6)
    pred, gt = np.full((2, 2, 3), 0.5, np.float32), np.zeros((2, 2, 3), np.float32)
    pred[0, 0] = (0.2, 0.5, 0.8)
    mask = np.array([[True, True], [True, False]])
    np.testing.assert_allclose(abs_error(pred, gt, mask), [[0.5, 0.5], [0.5, 0.0]], atol=1e-6)


def test_the_3d_view_opens_at_the_first_view():
    """model-viewer's orbit about the point the first view looks at, at its depth: a camera 3 m in front of the
    target (+Z) is at azimuth 0 and polar 90 degrees; one to the target's +X at azimuth 90; the centre pixel decides."""
    import re

    from mi_pipeline.camera import look_at
    from mi_pipeline.evaluate.report import viewer_camera

    def orbit(origin, target, depth):
        cam = look_at(np.array(origin), np.array(target), fov_x_deg=60.0, width=64, height=32)
        attrs = dict(re.findall(r'([a-z-]+)="([^"]*)"', viewer_camera(cam, depth)))
        return [float(v[:-3] if v.endswith("deg") else v[:-1]) for v in attrs["camera-orbit"].split()], attrs

    depth = np.zeros((32, 64), np.float32)
    depth[16, 32] = 3.0
    (theta, phi, radius), attrs = orbit((0.0, 1.6, 3.0), (0.0, 1.6, 0.0), depth)
    assert (theta, phi, radius) == pytest.approx((0.0, 90.0, 3.0), abs=1e-3)
    assert attrs["camera-target"] == "0.0000m 1.6000m 0.0000m" and attrs["min-camera-orbit"] == "auto auto 0m"
    assert float(attrs["field-of-view"][:-3]) == pytest.approx(2 * np.degrees(np.arctan(np.tan(np.radians(30)) / 2)), abs=0.01)
    (theta, phi, radius), _ = orbit((2.0, 3.6, 0.0), (0.0, 1.6, 0.0), np.full((32, 64), 2.0 * np.sqrt(2), np.float32))
    assert (theta, phi, radius) == pytest.approx((90.0, 45.0, 2.0 * np.sqrt(2)), abs=1e-3)
    # Nothing at the centre (a view through a doorway): the view's median depth.
    depth = np.where(np.arange(64)[None, :] < 40, 2.0, 5.0).astype(np.float32).repeat(32, 0)
    depth[16, 32] = 0.0
    assert orbit((0.0, 1.6, 3.0), (0.0, 1.6, 0.0), depth)[0][2] == pytest.approx(2.0, abs=1e-4)


@pytest.mark.skipif(shutil.which("chromium") is None, reason="Debian's chromium is not installed")
def test_report_in_headless_chromium(tiny_run, tmp_path):
    """Images decode, no console error, the WebGL canvas shows the model, and the switches change what it shows."""
    from chromium_cdp import Chromium

    browser = Chromium(tmp_path / "profile")
    try:
        browser.goto((tiny_run / "report.html").as_uri())
        browser.wait_for("document.body && document.body.dataset.viewer === 'ready' && document.body.dataset.images")
        assert browser.eval("document.body.dataset.brokenImages") == "0"
        assert int(browser.eval("document.body.dataset.images")) >= 5 * 14
        shots = {"pbr": browser.screenshot("#mv")}
        for switch, value in (("map", "roughness"), ("map", "metallic"), ("map", "basecolor"), ("atlas", "gt")):
            browser.eval(f"document.querySelector('[data-{switch}={value}]').click()")
            browser.wait_for(f"document.body.dataset.viewer === 'ready' && document.body.dataset.{switch} === '{value}'")
            shots[value] = browser.screenshot("#mv")
        errors = browser.console_errors()
    finally:
        browser.close()
    assert not errors, errors
    for name, shot in shots.items():
        assert shot.shape == (480, 720, 3) and shot.std() > 0.02, (name, shot.std())
    for a, b in (("pbr", "roughness"), ("roughness", "metallic"), ("metallic", "basecolor"), ("pbr", "basecolor")):
        assert np.abs(shots[a] - shots[b]).mean() > 0.005, (a, b)
    # The GT atlas's basecolor against the oracle-baked one: the same materials, texels no 64² view saw differ.
    assert np.abs(shots["gt"] - shots["basecolor"]).max() > 0.05


def test_missing_stage_names_the_stage(tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "mi_pipeline.cli", *args], capture_output=True, text=True)

    r = cli("bake", str(tmp_path / "nothing"))
    assert r.returncode != 0 and "mi-pipeline views" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert cli("views", "bathroom", "--out", str(tmp_path / "run"), "--res", "32", "32").returncode == 0
    for stage, needed in (("bake", "predict"), ("predict", "generate"), ("relight", "bake"), ("export", "bake")):
        r = cli(stage, str(tmp_path / "run"))
        assert r.returncode != 0 and f"mi-pipeline {needed}" in r.stderr, (stage, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1


def test_unknown_predictor_and_generator(tiny_run):
    for args, needle in ((["predict", str(tiny_run), "--predictor", "nope"], "nope"),
                         (["generate", str(tiny_run), "--generator", "nope"], "unknown generator")):
        r = subprocess.run([sys.executable, "-m", "mi_pipeline.cli", *args], capture_output=True, text=True)
        assert r.returncode != 0 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    # The failed stages left the finished run as it was.
    assert (tiny_run / "views/02/basecolor.png").is_file() and not (tiny_run / ".tmp-generate").exists()


def test_images_generator_reads_user_images_back(tmp_path):
    from mi_pipeline.generate.stage import run_generate
    from mi_pipeline.io.images import read_png, write_png
    from mi_pipeline.render.views_stage import run_views

    run = tmp_path / "run"
    run_views("bathroom", run, ViewsConfig(res=(48, 40)), progress=False)
    img = np.random.default_rng(0).uniform(size=(40, 48, 3)).astype(np.float32)
    write_png(tmp_path / "v0.png", img)
    write_png(tmp_path / "small.png", img[:20])
    run_generate(run, GenerateConfig(generator="images", images=(tmp_path / "v0.png",)), progress=False)
    assert np.abs(read_png(run / "views/00/rgb.png") - img).max() <= 1 / 255 + 1e-6
    # Later views keep what view 00 saw and inpaint the rest.
    assert read_png(run / "views/01/known.png").mean() > 0.1
    for bad, needle in (([str(tmp_path / "small.png")], "is 48x20"), ([str(tmp_path / "v0.png")] * 6, "6 images"),
                        ([str(tmp_path / "none.png")], "no such image")):
        r = subprocess.run([sys.executable, "-m", "mi_pipeline.cli", "generate", str(run), "--generator", "images",
                            "--images", *bad], capture_output=True, text=True)
        assert r.returncode != 0 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
