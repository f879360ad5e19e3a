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


def test_half_size_view(two_parts):
    from mi_pipeline.refine.optimize import FitView, half_size

    cam = two_parts[3][0]
    target = np.arange(48 * 48 * 3, dtype=np.float32).reshape(48, 48, 3)
    mask = np.ones((48, 48), bool)
    mask[0, 0] = False
    half = half_size(FitView(cam, target, mask))
    assert half.target.shape == (24, 24, 3) and half.camera.width == 24 and half.camera.height == 24
    np.testing.assert_allclose(half.target[3, 5], target[6:8, 10:12].mean(axis=(0, 1)))
    assert not half.mask[0, 0] and half.mask[1:].all() and half.mask[0, 1:].all()
    # The same world point lands on the same place of the image, in half the pixels.
    p = np.array([0.1, 0.3, -0.2])
    np.testing.assert_allclose(half.camera.project(p)[0], np.asarray(cam.project(p)[0]) / 2, atol=1e-6)
    odd = FitView(cam.with_size(47, 48), target[:, :47], mask[:, :47])
    assert half_size(odd) is odd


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
    # Half the iterations at half size (--refine.coarse 0.5): the recovery holds.
    fit = fit_atlas(scene, start, seen, part, views, light, iters=60, spp=4, lr=0.05, prior=0.0, metallic_step=4.0,
                    coarse=0.5)
    for name in ("roughness", "metallic"):
        before = np.abs(getattr(start, name) - getattr(truth, name))[seen].mean()
        after = np.abs(getattr(fit.atlas, name) - getattr(truth, name))[seen].mean()
        assert after < before / 5, (name, before, after)
    assert fit.loss[-1] < 0.5 * fit.loss[0]


def test_a_seen_part_is_corrected_on_all_its_texels_and_unseen_parts_are_unchanged(two_parts):
    from mi_pipeline.refine.optimize import R_MIN, FitView, corrected_texels, fit_atlas

    scene, part, light, cams = two_parts
    rng = np.random.default_rng(0)
    start = MaterialAtlas(rng.random((S, S, 3), dtype=np.float32), rng.random((S, S), dtype=np.float32),
                          rng.random((S, S), dtype=np.float32))
    # Half of the cube's texels seen, none of the floor's.
    seen = (part == 2) & (np.cumsum(part == 2).reshape(S, S) <= (part == 2).sum() // 2)
    hidden = (part == 2) & ~seen
    assert seen.any() and hidden.any()
    np.testing.assert_array_equal(corrected_texels(seen, part), part == 2)
    views = [FitView(c, np.full((48, 48, 3), 0.3, np.float32), np.ones((48, 48), bool)) for c in cams[:1]]
    fit = fit_atlas(scene, start, seen, part, views, light, iters=2)
    np.testing.assert_array_equal(fit.changed, part == 2)
    for name in ("basecolor", "roughness", "metallic"):
        a, b = getattr(fit.atlas, name), getattr(start, name)
        np.testing.assert_array_equal(a[part != 2], b[part != 2])
        assert not np.array_equal(a[hidden], b[hidden]), name
    # The cube's correction is one level for the whole part: its hidden texels moved as its seen ones did.
    shift = fit.atlas.roughness - start.roughness
    inside = (fit.atlas.roughness > R_MIN + 1e-4) & (fit.atlas.roughness < 1.0 - 1e-4)  # not clamped
    assert np.ptp(shift[(part == 2) & inside]) < 1e-5


def test_loss_gradient_of_one_texel_matches_central_differences(mi):
    """d loss / d roughness of one texel by Mitsuba's prb against (L(r + h) - L(r - h)) / 2h, same samples."""
    import drjit as dr

    from mi_pipeline.camera import look_at
    from mi_pipeline.refine.optimize import fit_bsdf, image_loss
    from mi_pipeline.render import lighting, mitsuba_scene
    from mi_pipeline.scene import primitives as P
    from mi_pipeline.scene.mesh import merge_parts
    from mi_pipeline.scene.unwrap import unwrap

    scene, _ = unwrap(merge_parts([("floor", "floor", *P.box((0.0, -0.05, 0.0), (2.0, 0.1, 2.0)))], name="slab"))
    n = 4
    start = MaterialAtlas(np.full((n, n, 3), 0.5, np.float32), np.full((n, n), 0.4, np.float32), np.zeros((n, n), np.float32))
    mis = mitsuba_scene.scene(scene, fit_bsdf(start), lighting.point_light(np.array([0.3, 1.2, 0.2]), 3.0),
                              {"type": "prb", "max_depth": 2})
    params = mi.traverse(mis)
    key = next(k for k in params.keys() if k.endswith("roughness.data"))
    cam = look_at(np.array([0.0, 1.5, 1.2]), np.array([0.0, 0.0, 0.0]), fov_x_deg=60.0, width=12, height=12, name="00")
    sensor = mitsuba_scene.sensor(cam, 256)
    target, mask = mi.TensorXf(np.full((12, 12, 3), 0.1, np.float32)), mi.TensorXf(np.ones((12, 12, 3), np.float32))
    base = np.asarray(params[key]).copy()
    # The texel the camera sees most of: chosen by the gradient itself, then checked.
    r = mi.TensorXf(base)
    dr.enable_grad(r)
    params[key] = r
    params.update()
    dr.backward(image_loss(mi.render(mis, params, sensor=sensor, seed=3), target, mask))
    grad = np.asarray(dr.grad(r)).reshape(n, n)
    k = np.unravel_index(np.abs(grad).argmax(), grad.shape)

    def loss_at(value: float) -> float:
        moved = base.copy().reshape(n, n)
        moved[k] = value
        params[key] = mi.TensorXf(moved.reshape(base.shape))
        params.update()
        return float(image_loss(mi.render(mis, params, sensor=sensor, seed=3), target, mask).array[0])

    h = 0.05
    fd = (loss_at(0.4 + h) - loss_at(0.4 - h)) / (2 * h)
    assert abs(grad[k]) > 1e-4 and grad[k] == pytest.approx(fd, rel=0.15), (grad[k], fd)


def test_estimated_lighting_recovers_basecolor_up_to_scale(mi, two_parts):
    """Views rendered under an environment map; fitted with an estimated map from a wrong-coloured start:
    each channel's basecolor, divided by its mean, gets closer to the truth's, and no map gets worse."""
    from mi_pipeline.refine.lighting import estimate_emitters
    from mi_pipeline.refine.optimize import FitView, fit_atlas
    from mi_pipeline.render import lighting, mitsuba_scene, pathtrace

    scene, part, _, cams = two_parts
    colors = {1: (0.7, 0.5, 0.3), 2: (0.2, 0.4, 0.6)}
    truth_b = np.zeros((S, S, 3), np.float32)
    for p, c in colors.items():
        truth_b[part == p] = c
    truth = MaterialAtlas(truth_b, per_part(part, {1: 0.3, 2: 0.7}), np.zeros((S, S), np.float32))
    start = MaterialAtlas(np.full((S, S, 3), 0.45, np.float32), truth.roughness, truth.metallic)
    env = {"sky": {"type": "envmap", "bitmap": mi.Bitmap(lighting.sky(32)), "scale": 1.0}}
    mis = mitsuba_scene.scene(scene, mitsuba_scene.principled_bsdf(truth.basecolor, truth.roughness, truth.metallic), env,
                              {"type": "path", "max_depth": 4})
    views = [FitView(c, t, t.sum(-1) > 0) for c, t in
             ((c, pathtrace.trace(mis, c, 64, seed=i, denoise=False, max_depth=4).raw) for i, c in enumerate(cams))]
    seen = part > 0
    fit = fit_atlas(scene, start, seen, part, views, estimate_emitters({}, (8, 4)), iters=24, spp=4, max_depth=4,
                    estimate=True, light_lr=0.2, lr=0.05)

    def up_to_scale(b: np.ndarray) -> np.ndarray:
        return b[seen] / b[seen].mean(0)

    before = np.abs(up_to_scale(start.basecolor) - up_to_scale(truth.basecolor)).mean()
    after = np.abs(up_to_scale(fit.atlas.basecolor) - up_to_scale(truth.basecolor)).mean()
    assert after < 0.5 * before, (before, after)
    np.testing.assert_allclose(fit.atlas.basecolor[seen].mean(0), start.basecolor[seen].mean(0), rtol=0.05)
    for name in ("roughness", "metallic"):
        err = lambda a: np.abs(getattr(a, name) - getattr(truth, name))[seen].mean()  # noqa: E731
        assert err(fit.atlas) <= err(start) + 0.05, name
    assert fit.envmap.shape == (4, 8, 3) and (fit.envmap > 0).all()


@pytest.fixture(scope="module")
def baked_run(mi, tmp_path_factory):
    run = tmp_path_factory.mktemp("refine") / "run"
    assert cli.main(["views", "bathroom", "--out", str(run), "--res", "40", "40"]) == 0
    assert cli.main(["generate", str(run), "--spp", "2"]) == 0
    assert cli.main(["predict", str(run), "--predictor", "baseline"]) == 0
    assert cli.main(["bake", str(run), "--size", "128"]) == 0
    return run


def unseen_parts(run) -> np.ndarray:
    """(S, S) bool texels of the parts no view of ``run`` saw (refine leaves their bytes alone)."""
    from mi_pipeline.atlas.rasterize import rasterize
    from mi_pipeline.io.images import read_png
    from mi_pipeline.io.rundir import RunDir
    from mi_pipeline.io.scene_files import read_scene
    from mi_pipeline.refine.optimize import corrected_texels

    seen = read_png(run / "atlas" / "coverage.png") > 0.5
    part = rasterize(read_scene(RunDir(run).scene_dir), seen.shape[0]).part
    return (part > 0) & ~corrected_texels(seen, part)


def test_stage_writes_refined_maps_and_later_stages_use_them(baked_run):
    from mi_pipeline.io.images import read_png
    from mi_pipeline.io.rundir import RunDir

    assert cli.main(["refine", str(baked_run), "--iters", "2", "--size", "24", "--spp", "1"]) == 0
    kept = unseen_parts(baked_run)
    for name in ("basecolor", "roughness", "metallic"):
        old = read_png(baked_run / "atlas" / f"{name}.png", as_float=False)
        new = read_png(baked_run / "refine" / f"{name}.png", as_float=False)
        np.testing.assert_array_equal(new[kept], old[kept])
    info = json.loads((baked_run / "refine" / "refine.json").read_text())
    assert info["iters"] == 2 and len(info["loss"]) == 2 and info["lighting"]["mode"] == "known"
    assert cli.main(["export", str(baked_run)]) == 0
    assert "refine" in RunDir(baked_run).stage_info("export")["inputs"]
    # Re-baking makes the refinement stale: export refuses until refine runs again.
    assert cli.main(["bake", str(baked_run), "--size", "64"]) == 0
    assert cli.main(["export", str(baked_run)]) == 2


def test_images_generation_is_refined_under_an_estimated_lighting(baked_run, tmp_path, capsys):
    """A run with no recorded lighting: --lighting known is refused; the default estimates it from the sRGB views."""
    import shutil

    from mi_pipeline.io.images import read_exr, read_png, write_png

    run = tmp_path / "run"
    shutil.copytree(baked_run, run)
    write_png(tmp_path / "v0.png", np.full((40, 40, 3), 0.5, np.float32))
    assert cli.main(["generate", str(run), "--generator", "images", "--images", str(tmp_path / "v0.png")]) == 0
    for stage, args in (("predict", ["--predictor", "baseline"]), ("bake", ["--size", "64"])):
        assert cli.main([stage, str(run), *args]) == 0
    capsys.readouterr()
    assert cli.main(["refine", str(run), "--iters", "1", "--lighting", "known"]) == 2
    assert "lighting of this 'images' generation is unknown" in capsys.readouterr().err
    assert cli.main(["refine", str(run), "--iters", "2", "--size", "24", "--spp", "1", "--env-res", "8", "4"]) == 0
    summary = json.loads((run / "refine" / "refine.json").read_text())
    info = summary["lighting"]
    assert info["mode"] == "estimate" and info["env_res"] == [8, 4] and len(info["exposure"]) == summary["views"]
    assert info["exposure"][0] == 1.0  # the first view's exposure is the scale the lights carry
    assert read_exr(run / "refine" / "envmap.exr").shape == (4, 8, 3)
    kept = unseen_parts(run)
    old, new = (read_png(run / d / "roughness.png", as_float=False) for d in ("atlas", "refine"))
    np.testing.assert_array_equal(new[kept], old[kept])


def test_a_dielectrics_gain_scales_its_diffuse_light_and_keeps_its_reflection():
    """Targets g * D + S (diffuse light D scaled by the albedo's gain g, specular reflection S kept): given S as the
    fixed light, the search recovers g per part and channel and fits the target exactly; scaling all of D + S
    cannot."""
    from mi_pipeline.refine.search import part_scores

    rng = np.random.default_rng(3)
    parts = [rng.integers(1, 3, (16, 16)) for _ in range(2)]
    diffuse = [rng.uniform(0.1, 1.0, (16, 16, 3)) for _ in parts]
    reflection = [rng.uniform(0.0, 2.0, (16, 16, 3)) for _ in parts]
    g = np.array([[1.0, 1.0, 1.0], [0.5, 0.8, 1.3], [1.6, 0.7, 0.9]])
    targets = [g[p] * d + s for p, d, s in zip(parts, diffuse, reflection)]
    masks = [np.ones((16, 16), bool) for _ in parts]
    renders = [(d + s, d + s) for d, s in zip(diffuse, reflection)]
    loss, fitted, gain, _ = part_scores(targets, masks, parts, renders, 3, fixed=[(s, s) for s in reflection])
    np.testing.assert_allclose(gain[1:], g[1:], rtol=1e-9)
    assert np.all(fitted[1:] < 1e-12) and np.all(loss[1:] > 1e-2)
    _, fitted_all, _, _ = part_scores(targets, masks, parts, renders, 3)
    assert np.all(fitted_all[1:] > 1e-3)


def test_search_groups_try_the_largest_seen_parts_alone():
    """The two largest seen parts are tried alone, the rest together (unseen parts ride along there); an
    unseen part is never alone, and no group is made of unseen parts only (its renders would score nothing)."""
    from mi_pipeline.refine.optimize import search_groups

    share = np.array([5.0, 0.0, 10.0, 3.0, 0.0, 7.0])
    groups = search_groups(share)
    assert [np.flatnonzero(g).tolist() for g in groups] == [[2], [5], [1, 3, 4]]
    assert [np.flatnonzero(g).tolist() for g in search_groups(np.array([9.0, 0.0, 4.0, 0.0]))] == [[2]]
    assert [np.flatnonzero(g).tolist() for g in search_groups(np.array([9.0, 2.0, 4.0]), alone=1)] == [[2], [1]]
    assert search_groups(np.array([9.0, 0.0, 0.0])) == []


def test_product_variance_is_the_variance_of_the_decorrelated_squared_error():
    """Residuals e + n of two independent renders (Gaussian noise): the mean of the estimate is the
    variance of their product, 2 e^2 s^2 + s^4, over a range of errors e and noise levels s."""
    from mi_pipeline.refine.search import product_variance

    rng = np.random.default_rng(5)
    for e, s in ((0.0, 0.1), (0.05, 0.02), (0.3, 0.05), (0.1, 0.2)):
        ea, eb = e + s * rng.standard_normal(400_000), e + s * rng.standard_normal(400_000)
        exact = 2 * e**2 * s**2 + s**4
        assert np.var(ea * eb) == pytest.approx(exact, rel=0.02)
        assert product_variance(ea, eb).mean() == pytest.approx(exact, rel=0.02)


def test_search_keeps_a_part_when_the_candidates_differ_by_noise_only():
    """Two candidates of the same expected radiance, each scored from two noisy renders: the 3 % margin alone
    takes the second over the first in a large share of trials, with the noise test almost never; a candidate
    that is truly better is still taken in most trials."""
    from mi_pipeline.refine.search import clearly_lower, part_scores

    rng = np.random.default_rng(7)
    parts, mask = [np.full((8, 8), 1)], [np.ones((8, 8), bool)]
    target = [rng.uniform(0.2, 0.8, (8, 8, 3))]

    def scored(mean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        renders = [tuple(mean + 0.08 * rng.standard_normal(mean.shape) for _ in range(2))]
        _, fitted, _, var = part_scores(target, mask, parts, renders, 2)
        return fitted, var

    # A pattern that no basecolor gain can fit away: the candidates err by 30 % (the same two) and by 10 %.
    pattern = np.where(np.indices((8, 8)).sum(0) % 2 == 0, 1.0, -1.0)[..., None]
    same, better = target[0] * (1 + 0.3 * pattern), target[0] * (1 + 0.1 * pattern)
    taken = {"margin": 0, "noise": 0, "better": 0}
    trials = 200
    for _ in range(trials):
        (a, va), (b, vb), (c, vc) = scored(same), scored(same), scored(better)
        taken["margin"] += bool(clearly_lower(b, vb, a, va, 0.97, 0.0)[1])
        taken["noise"] += bool(clearly_lower(b, vb, a, va, 0.97, 3.0)[1])
        taken["better"] += bool(clearly_lower(c, vc, a, va, 0.97, 3.0)[1])
    assert taken["margin"] > 0.2 * trials and taken["noise"] < 0.02 * trials, taken
    assert taken["better"] > 0.8 * trials, taken
