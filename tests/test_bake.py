"""Atlas baking: oracle round trip, visibility, gutter fill, the stage and the MeshLab reference."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from mi_pipeline.atlas.bake import BlendConfig, bake, texel_area
from mi_pipeline.atlas.gutter import group_means, push_pull
from mi_pipeline.atlas.rasterize import rasterize
from mi_pipeline.camera import _orbit, look_at, paper_schedule
from mi_pipeline.configs import BakeConfig, ViewsConfig
from mi_pipeline.io.images import linear_to_srgb

VIEW_RES, ATLAS = 256, 1024
PROMPT = "white marble floor, walnut furniture, golden vase"


@pytest.fixture(scope="module")
def oracle(mi, bedroom_uv):
    """GT atlas of the bedroom, its textured scene, 5 views of GT maps and a held-out camera."""
    from mi_pipeline.materials import assign, get
    from mi_pipeline.render import groundtruth, mitsuba_scene
    from mi_pipeline.render.gbuffers import render_gbuffers

    sc = bedroom_uv
    asg = assign(PROMPT, list(zip(sc.part_names, sc.part_categories)))
    fns = {i + 1: (lambda p, n, a=asg[name]: get(a.material).evaluate(p, n, 0, a.tint, a.scale))
           for i, name in enumerate(sc.part_names)}
    texels = rasterize(sc, ATLAS)
    raw = groundtruth.bake_materials(texels, fns)
    # GT gutters filled, so GT lookups at chart borders do not blend in a constant grey.
    gt = groundtruth.MaterialAtlas(*(push_pull(x, texels.inside) for x in (raw.basecolor, raw.roughness, raw.metallic)))
    mis = mitsuba_scene.scene(sc, mitsuba_scene.principled_bsdf(gt.basecolor, gt.roughness, gt.metallic))
    first = sc.first_view.with_size(VIEW_RES, VIEW_RES)
    views = []
    for c in paper_schedule(first, sc.target):
        g = render_gbuffers(mis, sc, c)
        views.append((c, g.depth, {**groundtruth.gt_buffers(mis, c, gt), "normal": g.normal, "part": g.part}))
    held = _orbit(first, np.asarray(sc.target), 12.0, 8.0, "held")
    return {"scene": sc, "texels": texels, "gt": gt, "mis": mis, "views": views, "held": held,
            "held_g": render_gbuffers(mis, sc, held), "held_gt": groundtruth.gt_buffers(mis, held, gt)}


def held_out_psnr(o: dict, maps: dict, coverage: np.ndarray | None) -> dict[str, float]:
    """PSNR (dB) per map at the held-out view on pixels whose texel some view saw (basecolor in sRGB)."""
    from mi_pipeline.render import groundtruth, mitsuba_scene

    atlas = groundtruth.MaterialAtlas(maps["basecolor"], maps["roughness"], maps["metallic"])
    got = groundtruth.gt_buffers(mitsuba_scene.scene(o["scene"]), o["held"], atlas)
    g = o["held_g"]
    seen = g.mask.copy()
    if coverage is not None:
        s = coverage.shape[0]
        ij = np.clip((g.uv * s).astype(int), 0, s - 1)
        seen &= coverage[ij[..., 1], ij[..., 0]]
    out = {}
    for k in ("basecolor", "roughness", "metallic"):
        a, b = got[k][seen], o["held_gt"][k][seen]
        if k == "basecolor":
            a, b = linear_to_srgb(a), linear_to_srgb(b)
        out[k] = float(10.0 * np.log10(1.0 / max(np.mean((a - b) ** 2), 1e-12)))
    return out


def test_oracle_round_trip(oracle):
    o = oracle
    res = bake(o["texels"], o["views"], BlendConfig(), texel_area(o["scene"], o["texels"]))
    psnr = held_out_psnr(o, res.maps, res.coverage)
    assert min(psnr.values()) >= 35.0, psnr
    assert res.basecolor.shape == (ATLAS, ATLAS, 3) and res.roughness.shape == (ATLAS, ATLAS)
    assert 0.0 < res.unseen_fraction < 1.0
    assert not (res.coverage & ~o["texels"].inside).any()
    assert (res.weight[res.coverage] > 0).all() and (res.weight[~res.coverage] == 0).all()


def test_ray_visibility_agrees_with_depth_test(oracle):
    o = oracle
    a = bake(o["texels"], o["views"][:2], BlendConfig())
    b = bake(o["texels"], o["views"][:2], BlendConfig(visibility="rays"), mi_scene=o["mis"])
    inside = o["texels"].inside
    assert (a.coverage[inside] == b.coverage[inside]).mean() > 0.97


def test_push_pull_fills_gutters():
    s = 128
    jj, ii = np.meshgrid(np.arange(s), np.arange(s))
    chart = (ii - 40) ** 2 + (jj - 50) ** 2 < 20**2
    values = np.where(chart[..., None], np.array([0.2, 0.5, 0.9], np.float32), np.nan)
    out = push_pull(values, chart)
    assert np.isfinite(out).all()
    assert np.array_equal(out[chart], values[chart])
    # Every texel near the chart holds the chart's (constant) value.
    from scipy import ndimage

    near = ndimage.binary_dilation(chart, iterations=8) & ~chart
    assert np.allclose(out[near], [0.2, 0.5, 0.9], atol=1e-6)


def test_bake_fills_unseen_and_gutters(oracle):
    o = oracle
    res = bake(o["texels"], o["views"][:1], BlendConfig())
    from scipy import ndimage

    near = ndimage.binary_dilation(o["texels"].inside, iterations=4) & ~o["texels"].inside
    assert np.isfinite(res.basecolor).all()
    assert (res.basecolor[near].sum(-1) > 0).all() and (res.roughness[near] > 0).all()
    unseen = o["texels"].inside & ~res.coverage
    assert unseen.any() and (res.basecolor[unseen].sum(-1) > 0).all()


def test_group_means_stay_in_their_group():
    # Two groups side by side: group 0 (left) known on its far-left quarter only, at 0.2 and 0.4
    # (weights 3 and 1); group 1 known right next to group 0's holes, at 0.9.
    values = np.zeros((4, 8), np.float32)
    known = np.zeros((4, 8), bool)
    groups = np.repeat([[0, 0, 0, 0, 1, 1, 1, -1]], 4, axis=0)
    values[:, 0], values[:, 1], values[:, 4] = 0.2, 0.4, 0.9
    known[:, [0, 1, 4]] = True
    weight = np.where(np.arange(8) == 0, 3.0, 1.0)[None].repeat(4, 0)
    mean, grouped = group_means(values, known, [groups], weight)
    assert np.allclose(mean[:, :4], 0.25) and np.allclose(mean[:, 4:7], 0.9) and np.all(mean[:, 7] == 0)
    assert np.array_equal(grouped, groups >= 0)
    # A second grouping only serves the texels whose first group has no known texel.
    known[:, 4] = False
    mean, grouped = group_means(values, known, [groups, np.zeros((4, 8), int)], weight)
    assert np.allclose(mean, 0.25) and grouped.all()


def test_unseen_texels_of_seen_parts_are_closer_to_gt_than_push_pull(oracle):
    o = oracle
    texels, view = o["texels"], o["views"][:1]
    res = bake(texels, view, BlendConfig(), texel_area(o["scene"], texels))
    raw = bake(texels, view, BlendConfig(fill=False))
    seen_parts = np.unique(texels.part[res.coverage])
    hole = texels.inside & ~res.coverage & np.isin(texels.part, seen_parts)
    assert hole.sum() > 1000
    plain = push_pull(raw.basecolor, raw.coverage)
    gt = o["gt"].basecolor
    err_group = np.abs(res.basecolor[hole] - gt[hole]).mean()
    err_plain = np.abs(plain[hole] - gt[hole]).mean()
    assert err_group < 0.5 * err_plain, (err_group, err_plain)


def test_occluded_texel_gets_no_weight(mi, box_room):
    from mi_pipeline.render import mitsuba_scene
    from mi_pipeline.render.gbuffers import render_gbuffers
    from mi_pipeline.scene.unwrap import unwrap

    scene = unwrap(box_room)[0]
    cam = look_at((0.0, 1.2, 1.0), (0.0, 0.0, -6.0), width=128, height=96)
    mis = mitsuba_scene.scene(scene)
    g = render_gbuffers(mis, scene, cam)
    grey = {"roughness": np.full(g.depth.shape, 0.5, np.float32)}
    texels = rasterize(scene, 256)
    res = bake(texels, [(cam, g.depth, grey)], BlendConfig(border_px=1.0, edge_px=1.0))
    # Floor texels (top face, y = 0) in the cube's shadow as seen from the camera.
    floor = texels.inside & (texels.part == 1) & (np.abs(texels.position[..., 1]) < 1e-4)
    p = texels.position[floor].astype(np.float64)
    d = cam.origin - p
    dist = np.linalg.norm(d, axis=1)
    from mi_pipeline.render.gbuffers import intersect

    si = intersect(mis, p + 1e-3 * d / dist[:, None], (d / dist[:, None]).astype(np.float32))
    blocked = np.asarray(si.is_valid()).astype(bool) & (np.asarray(si.t) < dist - 2e-3)
    px, z = cam.project(p)
    in_frame = (z > 0) & (px[:, 0] > 2) & (px[:, 0] < cam.width - 2) & (px[:, 1] > 2) & (px[:, 1] < cam.height - 2)
    w = res.weight[floor]
    assert (blocked & in_frame).sum() > 50
    assert (w[blocked] == 0).all()
    assert (w[~blocked & in_frame] > 0).mean() > 0.9


def test_stage_writes_atlas_and_refuses(tmp_path, mi):
    from mi_pipeline.atlas.stage import check_memory, run_bake
    from mi_pipeline.io.images import read_png
    from mi_pipeline.io.rundir import RunDir, RunError
    from mi_pipeline.io.views import write_maps
    from mi_pipeline.render.views_stage import run_views

    run = run_views("bedroom", tmp_path / "run", ViewsConfig(res=(96, 96)), progress=False)
    with pytest.raises(RunError, match="mi-pipeline predict"):
        run_bake(run.root, BakeConfig(size=128))
    with RunDir(run.root).stage("predict") as tmp:
        for name in run.view_names():
            h = 96
            write_maps(tmp / "views" / name, {"basecolor": np.full((h, h, 3), 0.25, np.float32),
                                              "roughness": np.full((h, h), 0.6, np.float32),
                                              "metallic": np.zeros((h, h), np.float32)})
    stats = run_bake(run.root, BakeConfig(size=128))
    atlas = run.root / "atlas"
    bc = read_png(atlas / "basecolor.png")
    assert bc.shape == (128, 128, 3) and np.allclose(bc, linear_to_srgb(np.float32(0.25)), atol=1 / 255)
    assert np.allclose(read_png(atlas / "roughness.png"), 0.6, atol=1 / 255)
    assert (atlas / "weight.exr").is_file() and (atlas / "coverage.png").is_file()
    assert 0 < stats["unseen_fraction"] < 1
    assert RunDir(run.root).manifest()["stages"]["bake"]["stats"]["bake_seconds"] >= 0
    with pytest.raises(ValueError, match="GiB"):
        check_memory(200_000)


@pytest.mark.skipif(importlib.util.find_spec("pymeshlab") is None, reason="pymeshlab is not installed")
def test_meshlab_reference(oracle):
    from mi_pipeline.atlas.meshlab import bake_meshlab

    o = oracle
    maps, seconds = bake_meshlab(o["scene"], o["views"], 512)
    assert maps["basecolor"].shape == (512, 512, 3) and maps["metallic"].shape == (512, 512) and seconds > 0
    # Oriented the right way up: a held-out view agrees with the ground truth.
    psnr = held_out_psnr(o, maps, None)
    assert psnr["basecolor"] > 25.0 and psnr["metallic"] > 25.0, psnr
