"""Refinement: recovery of known materials under a known light, and the stage's contract."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mi_pipeline import cli
from mi_pipeline.render.groundtruth import MaterialAtlas

S = 64


@pytest.fixture(scope="module")
def two_parts(mi):
    """A floor slab (part 1) and a cube (part 2) with UVs, their texel parts, a light and three views."""
    from mi_pipeline.atlas.rasterize import rasterize
    from mi_pipeline.camera import look_at
    from mi_pipeline.render import lighting
    from mi_pipeline.scene import primitives as P
    from mi_pipeline.scene.mesh import merge_parts
    from mi_pipeline.scene.unwrap import unwrap

    floor = P.box((0.0, -0.05, 0.0), (3.0, 0.1, 3.0))
    cube = P.box((0.0, 0.4, 0.0), (0.8, 0.8, 0.8), rotate_y_deg=30.0)
    scene, _ = unwrap(merge_parts([("floor", "floor", *floor), ("cube", "furniture", *cube)], name="two_parts"))
    part = rasterize(scene, S).part
    # Behind the cube as seen from the cameras, so that the floor shows its highlight in every view.
    light = lighting.point_light(np.array([0.0, 2.0, -1.5]), 6.0)
    cams = [look_at(np.array([2.2 * np.sin(a), 1.6, 2.2 * np.cos(a)]), np.array([0.0, 0.3, 0.0]), fov_x_deg=55.0,
                    width=48, height=48, name=f"{i:02d}") for i, a in enumerate((0.0, 0.9, -0.9))]
    return scene, part, light, cams


def per_part(part: np.ndarray, values: dict[int, float]) -> np.ndarray:
    out = np.zeros(part.shape, np.float32)
    for p, v in values.items():
        out[part == p] = v
    return out


def test_recovers_roughness_and_metallic_of_each_part(two_parts):
    from mi_pipeline.refine.optimize import FitView, fit_atlas
    from mi_pipeline.render import mitsuba_scene, pathtrace

    scene, part, light, cams = two_parts
    grey = np.full((S, S, 3), 0.6, np.float32)
    truth = MaterialAtlas(grey, per_part(part, {1: 0.2, 2: 0.6}), per_part(part, {1: 0.0, 2: 1.0}))
    start = MaterialAtlas(grey, per_part(part, {1: 0.45, 2: 0.45}), per_part(part, {1: 0.5, 2: 0.5}))
    bsdf = mitsuba_scene.principled_bsdf(truth.basecolor, truth.roughness, truth.metallic)
    mis = mitsuba_scene.scene(scene, bsdf, light, {"type": "path", "max_depth": 5})
    targets = [pathtrace.trace(mis, c, 256, seed=i, denoise=False, max_depth=5).raw for i, c in enumerate(cams)]
    views = [FitView(c, t, t.sum(-1) > 0) for c, t in zip(cams, targets)]
    seen = part > 0
    fit = fit_atlas(scene, start, seen, part, views, light, iters=60, spp=4, lr=0.05, prior=0.0, metallic_step=4.0)
    for name in ("roughness", "metallic"):
        before = np.abs(getattr(start, name) - getattr(truth, name))[seen].mean()
        after = np.abs(getattr(fit.atlas, name) - getattr(truth, name))[seen].mean()
        assert after < before / 5, (name, before, after)
    assert fit.loss[-1] < 0.5 * fit.loss[0]


def test_unseen_texels_are_unchanged(two_parts):
    from mi_pipeline.refine.optimize import FitView, fit_atlas

    scene, part, light, cams = two_parts
    rng = np.random.default_rng(0)
    start = MaterialAtlas(rng.random((S, S, 3), dtype=np.float32), rng.random((S, S), dtype=np.float32),
                          rng.random((S, S), dtype=np.float32))
    seen = part == 2
    views = [FitView(c, np.full((48, 48, 3), 0.3, np.float32), np.ones((48, 48), bool)) for c in cams[:1]]
    fit = fit_atlas(scene, start, seen, part, views, light, iters=2)
    for name in ("basecolor", "roughness", "metallic"):
        a, b = getattr(fit.atlas, name), getattr(start, name)
        np.testing.assert_array_equal(a[~seen], b[~seen])
        assert not np.array_equal(a[seen], b[seen]), name


@pytest.fixture(scope="module")
def baked_run(mi, tmp_path_factory):
    run = tmp_path_factory.mktemp("refine") / "run"
    assert cli.main(["views", "bathroom", "--out", str(run), "--res", "40", "40"]) == 0
    assert cli.main(["generate", str(run), "--spp", "2"]) == 0
    assert cli.main(["predict", str(run), "--predictor", "baseline"]) == 0
    assert cli.main(["bake", str(run), "--size", "128"]) == 0
    return run


def test_stage_writes_refined_maps_and_later_stages_use_them(baked_run):
    from mi_pipeline.io.images import read_png
    from mi_pipeline.io.rundir import RunDir

    assert cli.main(["refine", str(baked_run), "--iters", "2", "--size", "24", "--spp", "1"]) == 0
    seen = read_png(baked_run / "atlas" / "coverage.png") > 0.5
    for name in ("basecolor", "roughness", "metallic"):
        old = read_png(baked_run / "atlas" / f"{name}.png", as_float=False)
        new = read_png(baked_run / "refine" / f"{name}.png", as_float=False)
        np.testing.assert_array_equal(new[~seen], old[~seen])
    info = json.loads((baked_run / "refine" / "refine.json").read_text())
    assert info["iters"] == 2 and len(info["loss"]) == 2 and info["lighting"] == "known"
    assert cli.main(["export", str(baked_run)]) == 0
    assert "refine" in RunDir(baked_run).stage_info("export")["inputs"]
    # Re-baking makes the refinement stale: export refuses until refine runs again.
    assert cli.main(["bake", str(baked_run), "--size", "64"]) == 0
    assert cli.main(["export", str(baked_run)]) == 2


def test_images_generation_cannot_be_refined(baked_run, tmp_path, capsys):
    import shutil

    from mi_pipeline.io.images import write_png

    run = tmp_path / "run"
    shutil.copytree(baked_run, run)
    write_png(tmp_path / "v0.png", np.full((40, 40, 3), 0.5, np.float32))
    assert cli.main(["generate", str(run), "--generator", "images", "--images", str(tmp_path / "v0.png")]) == 0
    for stage, args in (("predict", ["--predictor", "baseline"]), ("bake", ["--size", "64"])):
        assert cli.main([stage, str(run), *args]) == 0
    capsys.readouterr()
    assert cli.main(["refine", str(run), "--iters", "1"]) == 2
    assert "lighting of this 'images' generation is unknown" in capsys.readouterr().err
