"""Denoised path tracing (render/pathtrace.py) and the one anti-aliased ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from mi_pipeline.atlas.rasterize import rasterize
from mi_pipeline.camera import look_at
from mi_pipeline.render import groundtruth, mitsuba_scene, pathtrace
from mi_pipeline.scene import primitives as P
from mi_pipeline.scene.mesh import merge_parts
from mi_pipeline.scene.unwrap import unwrap

ALBEDO = np.array([0.2, 0.5, 0.8])
EMISSION = np.array([1.0, 0.6, 0.3])
DEPTH = 3


@pytest.fixture(scope="module")
def furnace(mi):
    """A closed cube, inward-facing, every wall diffuse (``ALBEDO``) and emitting ``EMISSION``."""
    return mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": DEPTH},
        "box": {"type": "cube", "flip_normals": True,
                "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": ALBEDO.tolist()}},
                "emitter": {"type": "area", "radiance": {"type": "rgb", "value": EMISSION.tolist()}}},
    })


def _inside_cam(width: int = 64, height: int = 64):
    return look_at((0.1, 0.2, 0.3), (0.5, -0.4, -1.0), fov_x_deg=70.0, width=width, height=height)


def test_furnace_matches_the_closed_form(furnace):
    # Every path vertex sees emission L_e and reflects a fraction rho: with paths of at most
    # DEPTH segments the radiance is L_e (1 + rho + ... + rho^(DEPTH-1)) everywhere.
    expected = EMISSION * (1.0 - ALBEDO**DEPTH) / (1.0 - ALBEDO)
    t = pathtrace.trace(furnace, _inside_cam(), spp=4, seed=1, max_depth=DEPTH)
    raw_err = np.abs(t.raw / expected - 1.0)
    den_err = np.abs(t.image / expected - 1.0)
    # Unbiased: the image mean is the closed form; the denoised pixels are close to it.
    assert np.abs(t.image.mean((0, 1)) / expected - 1.0).max() < 0.01
    assert np.median(den_err) < 0.01 and np.percentile(den_err, 95) < 0.04
    # 4.6x lower RMS error than the raw 4 spp here; what is left sits along the cube's edges,
    # where the normal guide tells OIDN to keep an edge.
    assert np.sqrt(np.mean(den_err**2)) < 0.3 * np.sqrt(np.mean(raw_err**2))
    # The guides, channel by channel: the walls' albedo and unit normals.
    assert np.allclose(t.albedo, ALBEDO, atol=1e-5)
    norm = np.linalg.norm(t.normal, axis=-1)
    # Unit inside faces; shorter where a pixel's samples straddle an edge of the cube.
    assert np.all(norm < 1.0 + 1e-4) and np.mean(np.abs(norm - 1.0) < 1e-4) > 0.9


def test_shapes_and_channel_order_round_trip(furnace):
    t = pathtrace.trace(furnace, _inside_cam(40, 24), spp=2, max_depth=DEPTH)
    for a in (t.raw, t.image, t.albedo, t.normal):
        assert a.shape == (24, 40, 3) and a.dtype == np.float32
    # A smooth image with a different ramp per channel comes back in the same layout.
    y, x = np.mgrid[0:24, 0:40].astype(np.float32)
    img = np.stack([x / 40.0, np.full_like(x, 0.5), 2.0 * y / 24.0], axis=-1)
    out = pathtrace.denoise_hdr(img)
    assert out.shape == img.shape and out.dtype == np.float32
    assert np.abs(out - img).max() < 0.05


def test_denoising_is_finite_and_non_negative():
    rng = np.random.default_rng(0)
    color = rng.exponential(0.5, (32, 32, 3)).astype(np.float32)
    color[3, 4] = np.nan
    color[5, 6] = np.inf
    color[7, 8] = -np.inf
    color[9:12, 9:12] = -3.0
    color[20:, 20:] = 0.0  # black next to bright: where the network could undershoot
    color[25, 25] = 1e6
    albedo = rng.uniform(-0.5, 1.5, (32, 32, 3)).astype(np.float32)
    normal = rng.normal(size=(32, 32, 3)).astype(np.float32)
    for a, n, quality in ((None, None, "high"), (albedo, None, "high"), (albedo, normal, "high"), (albedo, normal, "fast")):
        out = pathtrace.denoise_hdr(color, a, n, quality=quality)
        assert np.isfinite(out).all() and (out >= 0).all()


def test_no_denoise_is_todays_raw_render_bit_for_bit(mi, box_room):
    from mi_pipeline.generate.protocol import ViewConditions
    from mi_pipeline.generate.render_gen import RenderGenerator
    from mi_pipeline.render import lighting
    from mi_pipeline.render.gbuffers import render_gbuffers

    scene, _ = unwrap(box_room, use_cache=False)
    gen = RenderGenerator(scene, "oak floor", seed=2, spp=4, atlas_size=64, denoise=False)
    cam = look_at((0.0, 1.5, 2.0), (0.0, 0.5, -3.0), fov_x_deg=50.0, width=24, height=16)
    # Mitsuba's own render through the posed sensor with the path integrator of the defaults.
    today = np.asarray(mi.render(gen.mi_scene, sensor=mitsuba_scene.posed_sensor(cam, 4), seed=2 * 1000 + 1, spp=4,
                                 integrator=pathtrace.integrator("path")), np.float32)[..., :3]
    rgb = gen.first(ViewConditions(cam, render_gbuffers(gen.geometry, scene, cam), 1))
    assert np.array_equal(gen.hdr[cam.name], today)
    assert np.array_equal(rgb, lighting.tonemap(today, gen.exposure))
    # Denoising changes the displayed image only: the raw HDR is the same render.
    denoised = pathtrace.trace(gen.mi_scene, cam, 4, 2 * 1000 + 1, denoise=True)
    assert np.array_equal(denoised.raw, today) and not np.array_equal(denoised.image, today)
    # The guides' own pass covers the colour's samples: it equals aov wrapped around path.
    wrapped = np.asarray(mi.render(gen.mi_scene, sensor=mitsuba_scene.posed_sensor(cam, 4), seed=2 * 1000 + 1, spp=4,
                                   integrator=pathtrace.integrator("wrapped", pathtrace.MAX_DEPTH)), np.float32)
    assert np.array_equal(wrapped[..., :3], today)
    assert np.array_equal(wrapped[..., -6:-3], denoised.albedo) and np.array_equal(wrapped[..., -3:], denoised.normal)
    assert denoised.albedo.std() > 0.01  # textured: a real check of the sample positions


def test_pixel_samples_are_stratified(mi):
    # Two emitting quads meet at x = 0, through the centre line of pixel column 7 of 15. The
    # multi-jittered sampler puts 2 of a pixel's 4 samples on each side of that line, so every
    # pixel of the column sees exactly the mean radiance; independent samples do not.
    a, b = np.array([4.0, 1.0, 0.5]), np.array([0.5, 2.0, 3.0])

    def quad(x: float, radiance: np.ndarray) -> dict:
        return {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([x, 0.0, 0.0]),
                "emitter": {"type": "area", "radiance": {"type": "rgb", "value": radiance.tolist()}}}

    mis = mi.load_dict({"type": "scene", "left": quad(-1.0, a), "right": quad(1.0, b)})
    cam = look_at((0.0, 0.0, 3.0), (0.0, 0.0, 0.0), fov_x_deg=30.0, width=15, height=9)
    column = {s: pathtrace.trace(mis, cam, 4, seed=5, denoise=False, max_depth=1, sampler=s).raw[:, 7]
              for s in ("multijitter", "independent")}
    assert mitsuba_scene.SAMPLER == "multijitter"
    assert np.allclose(column["multijitter"], 0.5 * (a + b), rtol=1e-6)
    assert np.abs(column["independent"] - 0.5 * (a + b)).max() > 0.1


def test_half_covered_pixel_is_the_coverage_weighted_mean(mi):
    # Two coplanar quads meet at x = 0; the camera on the +z axis puts that edge through the
    # centre of pixel column 7 of 15, so that column is half one albedo, half the other.
    left, right = P.box((-1.0, 0.0, 0.0), (2.0, 2.0, 0.1)), P.box((1.0, 0.0, 0.0), (2.0, 2.0, 0.1))
    scene, _ = unwrap(merge_parts([("a", "wall", *left), ("b", "wall", *right)]), use_cache=False)
    ia, ib = scene.part_names.index("a") + 1, scene.part_names.index("b") + 1
    ca, cb = np.array([0.8, 0.1, 0.3]), np.array([0.1, 0.6, 0.9])

    def const(c, r, m):
        return lambda p, n: (np.tile(c, (len(p), 1)), np.full(len(p), r), np.full(len(p), m))

    atlas = groundtruth.bake_materials(rasterize(scene, 1024),
                                       {ia: const(ca, 0.2, 0.0), ib: const(cb, 0.9, 1.0)})
    mis = mitsuba_scene.scene(scene)
    cam = look_at((0.0, 0.0, 3.0), (0.0, 0.0, 0.0), fov_x_deg=30.0, width=15, height=9)
    gt = groundtruth.view_gt(groundtruth.gt_sampler(mis, atlas), cam)
    # Camera +x is image left, which is world -x here: quad a fills the left-hand columns.
    bc, rough, metal = gt["basecolor"][4], gt["roughness"][4], gt["metallic"][4]
    tol = 5e-3  # the 8-bit sRGB basecolor texture's quantisation
    assert np.abs(bc[7] - 0.5 * (ca + cb)).max() < tol
    assert abs(rough[7] - 0.55) < 1e-4 and abs(metal[7] - 0.5) < 1e-4
    # Two pixels (the filter's radius) away from the edge, each side is its own material.
    assert np.abs(bc[:6] - ca).max() < tol and np.abs(bc[9:] - cb).max() < tol


def test_runs_dataset_and_benchmark_share_one_ground_truth(mi, bedroom_uv):
    """The render generator's per-view GT (runs), the dataset's and the benchmark's agree on one view."""
    from mi_pipeline.camera import fly_through
    from mi_pipeline.dataset.generate import render_frames
    from mi_pipeline.evaluate.benchmark import benchmark_scene
    from mi_pipeline.generate.protocol import ViewConditions
    from mi_pipeline.generate.render_gen import RenderGenerator
    from mi_pipeline.io.images import linear_to_srgb
    from mi_pipeline.render import lighting
    from mi_pipeline.render.gbuffers import render_gbuffers

    res, atlas_size = 24, 128
    gen = RenderGenerator(bedroom_uv, seed=0, spp=1, atlas_size=atlas_size)
    cam = fly_through(bedroom_uv.first_view.with_size(res, res), bedroom_uv.target, 2)[0]
    run_gt = gen.gt(ViewConditions(cam, render_gbuffers(gen.geometry, bedroom_uv, cam), 0))

    class Recorder:
        """A predictor that returns, and keeps, the GT it is handed."""

        seen: list[dict] = []

        def predict(self, view):
            self.seen.append(view.gt)
            return view.gt

    benchmark_scene("bedroom", {"rec": Recorder()}, res=res, n_frames=2, spp=1, atlas_size=atlas_size)
    bench_gt = Recorder.seen[0]
    emitters, exposure = lighting.preset("room", *bedroom_uv.bbox)
    frame = render_frames(bedroom_uv, gen.atlas, emitters, exposure, [cam], [0], spp=1)[0]
    for k in ("basecolor", "roughness", "metallic"):
        assert np.array_equal(bench_gt[k], run_gt[k]), k
    # The dataset stores the same values, 0 off its mask.
    m = frame.mask
    assert np.array_equal(frame.basecolor, run_gt["basecolor"] * m[..., None])
    assert np.array_equal(frame.roughness, run_gt["roughness"] * m)
    assert np.array_equal(frame.metallic, run_gt["metallic"] * m)
    # And it is the anti-aliased GT, not the point-sampled one.
    assert not np.array_equal(run_gt["roughness"], groundtruth.gt_buffers(gen.geometry, cam, gen.atlas)["roughness"])
