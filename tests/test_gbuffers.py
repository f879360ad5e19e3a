"""G-buffers and ground-truth buffers against closed forms and Mitsuba's own sensor."""

from __future__ import annotations

import numpy as np
import pytest

from mi_pipeline.atlas.rasterize import rasterize
from mi_pipeline.camera import look_at, paper_schedule
from mi_pipeline.render import groundtruth, mitsuba_scene, pathtrace
from mi_pipeline.render.gbuffers import contours, pixel_rays, render_gbuffers
from mi_pipeline.scene.unwrap import unwrap

from conftest import rel_err


def test_plane_depth_closed_form(mi, box_room):
    # Looking straight down from 2.5 m at the floor's top face (y = 0): z depth is 2.5 everywhere.
    cam = look_at((0.0, 2.5, 2.0), (0.0, 0.0, 2.0), up=(0.0, 0.0, -1.0), fov_x_deg=40.0, width=64, height=48)
    g = render_gbuffers(mitsuba_scene.scene(box_room), box_room, cam)
    assert g.mask.all()
    assert rel_err(g.depth, 2.5).max() < 1e-4
    assert np.allclose(g.normal, [0.0, 1.0, 0.0], atol=1e-5)
    assert np.abs(g.position[..., 1]).max() < 1e-4


def test_box_face_depth_and_normals(mi, box_room):
    # Facing the cube's front face (z = -2.5) from z = 1: z depth 3.5 on the face, normal +z.
    cam = look_at((0.0, 0.5, 1.0), (0.0, 0.5, -3.0), fov_x_deg=10.0, width=32, height=32)
    g = render_gbuffers(mitsuba_scene.scene(box_room), box_room, cam)
    cube = g.part == box_room.part_names.index("cube") + 1
    assert cube.all()
    assert rel_err(g.depth, 3.5).max() < 1e-4
    assert np.allclose(g.normal, [0.0, 0.0, 1.0], atol=1e-5)
    # World position of every pixel agrees with the camera's own unprojection of its depth.
    world = cam.unproject(cam.pixel_centers(), g.depth)
    assert np.abs(world - g.position).max() < 1e-4


def test_rays_match_mitsuba_sensor(mi):
    import drjit as dr

    cam = look_at((0.3, 1.2, 2.0), (0.0, 0.5, 0.0), fov_x_deg=55.0, width=40, height=30)
    sensor = mitsuba_scene.sensor(cam)
    idx = dr.arange(mi.UInt32, cam.width * cam.height)
    pos = mi.Vector2f(mi.Float(idx % cam.width) + 0.5, mi.Float(idx // cam.width) + 0.5)
    ray_mi, _ = sensor.sample_ray(0.0, 0.0, pos / mi.Vector2f(cam.width, cam.height), mi.Point2f(0.5, 0.5))
    ours, _ = pixel_rays(cam)
    d_mi, d_ours = np.asarray(ray_mi.d).T, np.asarray(ours.d).T
    assert np.abs(d_mi - d_ours).max() < 1e-5


def test_part_ids_agree_across_views(mi, bedroom_uv):
    mis = mitsuba_scene.scene(bedroom_uv)
    cams = [c.with_size(96, 96) for c in paper_schedule(bedroom_uv.first_view, bedroom_uv.target)]
    g0 = render_gbuffers(mis, bedroom_uv, cams[0])
    for c in cams[1:]:
        g = render_gbuffers(mis, bedroom_uv, c)
        # Project each covered pixel of view 00 into view c; where c sees the same point, the part matches.
        px, z = c.project(g0.position[g0.mask])
        ij = np.floor(px).astype(int)
        inside = (ij[:, 0] >= 0) & (ij[:, 0] < c.width) & (ij[:, 1] >= 0) & (ij[:, 1] < c.height) & (z > 0)
        ij, z, p0 = ij[inside], z[inside], g0.part[g0.mask][inside]
        same = np.abs(g.depth[ij[:, 1], ij[:, 0]] - z) < 0.005 * z
        assert same.sum() > 1000
        assert (g.part[ij[same, 1], ij[same, 0]] == p0[same]).mean() > 0.97


def test_contours_mark_silhouettes(mi, box_room):
    cam = look_at((0.0, 1.5, 2.0), (0.0, 0.5, -3.0), fov_x_deg=50.0, width=96, height=96)
    g = render_gbuffers(mitsuba_scene.scene(box_room), box_room, cam)
    lines = g.contour > 0
    p = np.pad(g.part, 1, constant_values=-1)
    # Pixels whose four neighbours share their part, away from the cube's creases, carry no line.
    same = np.ones_like(lines)
    for di, dj in ((0, 1), (2, 1), (1, 0), (1, 2)):
        same &= p[di:di + g.part.shape[0], dj:dj + g.part.shape[1]] == g.part
    floor_interior = same & (g.part == 1)
    assert lines.any() and lines.mean() < 0.1
    assert not (lines & floor_interior).any()
    # Every pair of neighbours across a part boundary has a line on one side.
    for a, b in ((g.part[:, :-1], g.part[:, 1:]), (g.part[:-1], g.part[1:])):
        la, lb = (lines[:, :-1], lines[:, 1:]) if a.shape[1] < 96 else (lines[:-1], lines[1:])
        across = a != b
        assert (la | lb)[across].all()
    assert contours(np.ones((4, 4)), np.tile([0.0, 1.0, 0.0], (4, 4, 1)), np.ones((4, 4), int)).sum() == 0


def test_intersect_compiles_one_kernel_for_any_arrays(mi, box_room):
    """Rays from NumPy arrays of any length and memory alignment reuse one compiled kernel
    (Dr.Jit writes the alignment of the memory it reads into the kernel)."""
    import drjit as dr

    from mi_pipeline.render.gbuffers import intersect

    mis = mitsuba_scene.scene(box_room)
    rng = np.random.default_rng(0)
    pool = rng.standard_normal((4096, 3)).astype(np.float32)
    pool /= np.linalg.norm(pool, axis=1, keepdims=True)
    hashes = []
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        # Slices at odd offsets start at every alignment a 16-byte allocator can give.
        for start, n in ((0, 1000), (1, 1000), (3, 1003), (5, 2001), (7, 3000)):
            dr.kernel_history_clear()
            si = intersect(mis, np.array([0.0, 1.0, 0.0]), pool[start:start + n])
            dr.eval(si.t)
            hashes += [k["hash"] for k in dr.kernel_history() if k.get("size", 0) >= 1000]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert len(hashes) == 5 and len(set(hashes)) == 1


def test_camera_inside_geometry(mi, box_room):
    from mi_pipeline.render.freespace import FreeSpace

    space = FreeSpace(box_room, mitsuba_scene.scene(box_room))
    assert space.inside_solid(np.array([0.0, 0.5, -3.0]))
    assert not space.inside_solid(np.array([0.0, 1.5, 2.0]))


def test_constant_material_gt_equals_material(mi, box_room):
    scene, _ = unwrap(box_room, use_cache=False)
    texels = rasterize(scene, 256)
    cube_id = scene.part_names.index("cube") + 1
    colour, rough, metal = np.array([0.6, 0.2, 0.05]), 0.35, 1.0

    def const(p, n, c=colour, r=rough, m=metal):
        return np.tile(c, (len(p), 1)), np.full(len(p), r), np.full(len(p), m)

    atlas = groundtruth.bake_materials(texels, {cube_id: const})
    mis = mitsuba_scene.scene(scene, mitsuba_scene.principled_bsdf(atlas.basecolor, atlas.roughness, atlas.metallic))
    cam = look_at((0.0, 0.5, 1.0), (0.0, 0.5, -3.0), fov_x_deg=10.0, width=32, height=32)
    gt = groundtruth.gt_buffers(mis, cam, atlas)
    # Basecolor goes through the 8-bit sRGB texture: within its quantization step.
    assert np.abs(gt["basecolor"] - colour).max() < 4e-3
    assert np.abs(gt["roughness"] - rough).max() < 1e-5
    assert np.abs(gt["metallic"] - metal).max() < 1e-6
    # One sampler serves any number of views and gives each what a fresh lookup does.
    sampler = groundtruth.gt_sampler(mis, atlas)
    other = look_at((0.3, 0.8, 1.5), (0.0, 0.5, -3.0), fov_x_deg=40.0, width=24, height=16)
    for c in (cam, other, cam):
        fresh, reused = groundtruth.gt_buffers(mis, c, atlas), sampler(c)
        assert all(np.array_equal(fresh[k], reused[k]) for k in fresh)
    # Asking for some textures gives exactly those, with the same values.
    some = sampler(other, names=["roughness"])
    assert list(some) == ["roughness"] and np.array_equal(some["roughness"], sampler(other)["roughness"])


def test_path_trace_is_deterministic_and_lit(mi, box_room):
    from mi_pipeline.render import lighting

    scene, _ = unwrap(box_room, use_cache=False)
    em, _ = lighting.preset("room", *scene.bbox)
    mis = mitsuba_scene.scene(scene, None, em)
    cam = look_at((0.0, 1.5, 2.0), (0.0, 0.5, -3.0), fov_x_deg=50.0, width=32, height=32)
    a = pathtrace.trace(mis, cam, spp=4, seed=3, denoise=False).raw
    b = pathtrace.trace(mis, cam, spp=4, seed=3, denoise=False).raw
    assert np.array_equal(a, b) and np.isfinite(a).all() and a.mean() > 0


def test_rasterize_covers_charts(mi, bedroom_uv):
    texels = rasterize(bedroom_uv, 256)
    # Every texel's world point lies on its triangle's plane, and its part matches the triangle's.
    inside = texels.inside
    f = texels.face[inside]
    tri = bedroom_uv.vertices[bedroom_uv.faces[f]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    dist = np.abs(np.einsum("nc,nc->n", texels.position[inside] - tri[:, 0], n))
    assert dist.max() < 1e-4
    assert (texels.part[inside] == bedroom_uv.face_part[f] + 1).all()
    # Each triangle's uv centroid texel is covered (no chart missed).
    cen = bedroom_uv.uv[bedroom_uv.faces].mean(axis=1)
    ij = np.clip((cen * 256).astype(int), 0, 255)
    big = bedroom_uv.face_areas() > 1e-3
    assert inside[ij[big, 1], ij[big, 0]].mean() > 0.99


@pytest.mark.parametrize("name", ["bedroom", "kitchen", "livingroom", "bathroom"])
def test_shipped_scenes_deterministic_and_sane(name):
    from mi_pipeline.scene.procedural import SCENES

    a, b, c = SCENES[name](0), SCENES[name](0), SCENES[name](1)
    assert np.array_equal(a.vertices, b.vertices) and not np.array_equal(a.vertices, c.vertices)
    assert {"floor", "walls"} <= set(a.part_names) and len(a.part_names) >= 10
    lo, hi = a.bbox
    assert (hi - lo).max() < 6.0 and lo[1] > -0.2
