"""Reprojection tests: identity, a solid texture checked against each view's own rendering,
ray-traced visibility, the torch reference, and an analytic occlusion case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mi_pipeline import backend
from mi_pipeline.camera import Camera, look_at, paper_schedule
from mi_pipeline.evaluate.metrics import PSNR_MAX_DB, psnr
from mi_pipeline.render import mitsuba_scene
from mi_pipeline.render.gbuffers import GBuffers, render_gbuffers
from mi_pipeline.reproject.torch_ref import reproject_torch
from mi_pipeline.reproject.warp import reproject
from mi_pipeline.scene.procedural import SCENES

SIZE = 160


def solid_texture(position: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(H, W, 3) smooth colour in [0, 1] as a function of world position only."""
    phase = np.array([0.0, 1.3, 2.6], np.float32)
    k = np.array([2.3, 3.1, 2.7], np.float32)
    img = 0.5 + 0.45 * np.sin(k * position + phase)
    return np.ascontiguousarray(np.where(mask[..., None], img, 0.0), dtype=np.float32)


@pytest.fixture(scope="module")
def bedroom() -> dict:
    """The bedroom, its Mitsuba scene, the 5-view schedule at SIZE and every view's G-buffers."""
    scene = SCENES["bedroom"](0)
    mi_scene = mitsuba_scene.scene(scene)
    cams = paper_schedule(scene.first_view.with_size(SIZE, SIZE), scene.target)
    gbs = [render_gbuffers(mi_scene, scene, c) for c in cams]
    images = [solid_texture(g.position, g.mask) for g in gbs]
    return {"mi_scene": mi_scene, "cams": cams, "gbs": gbs, "images": images}


def raytraced_visibility(mi_scene, gb: GBuffers, source: Camera) -> np.ndarray:
    """(H, W) bool: the target pixel's surface point (from its G-buffer) is inside
    ``source``'s image and no geometry lies between it and the source's centre."""
    mi = backend.mitsuba()
    p = gb.position.reshape(-1, 3).astype(np.float64)
    pix, z = source.project(p)
    inside = (z > 0) & (pix[:, 0] >= 0) & (pix[:, 0] < source.width) & (pix[:, 1] >= 0) & (pix[:, 1] < source.height)
    to_src = source.origin - p
    dist = np.linalg.norm(to_src, axis=1)
    d = to_src / np.maximum(dist, 1e-12)[:, None]
    o = p + d * (1e-3 * dist)[:, None]
    ray = mi.Ray3f(mi.Point3f(*[mi.Float(o[:, i].astype(np.float32)) for i in range(3)]),
                   mi.Vector3f(*[mi.Float(d[:, i].astype(np.float32)) for i in range(3)]),
                   mi.Float((dist * (1 - 2e-3)).astype(np.float32)))
    occluded = np.asarray(mi_scene.ray_test(ray)).astype(bool)
    return (inside & ~occluded & gb.mask.ravel()).reshape(gb.depth.shape)


class TestIdentity:
    def test_view_into_itself(self, bedroom):
        cam, gb, img = bedroom["cams"][0], bedroom["gbs"][0], bedroom["images"][0]
        res = reproject(cam, gb.depth, [(cam, img, gb.depth)])
        assert res.image.shape == img.shape and res.known.shape == gb.depth.shape
        assert res.weights.shape == (1, SIZE, SIZE)
        np.testing.assert_array_equal(res.known, gb.mask)
        # Exact to below 8-bit precision: the MSE is under the quantization floor.
        assert psnr(res.image, img, gb.mask) == pytest.approx(PSNR_MAX_DB)

    @pytest.mark.parametrize("channels", [1, 4, 5])
    def test_any_channel_count(self, bedroom, channels):
        """Channels + depth span one or two 4-float packets."""
        cam, gb = bedroom["cams"][0], bedroom["gbs"][0]
        img = np.ascontiguousarray(np.resize(bedroom["images"][0], (SIZE, SIZE, channels)))
        res = reproject(cam, gb.depth, [(cam, img, gb.depth)])
        assert res.image.shape == (SIZE, SIZE, channels)
        np.testing.assert_array_equal(res.known, gb.mask)
        assert psnr(res.image, img, gb.mask) == pytest.approx(PSNR_MAX_DB)

    def test_uncovered_target_pixels_are_unknown(self, bedroom):
        cam, gb, img = bedroom["cams"][0], bedroom["gbs"][0], bedroom["images"][0]
        depth = gb.depth.copy()
        depth[:, : SIZE // 2] = 0.0
        res = reproject(cam, depth, [(cam, img, gb.depth)])
        assert not res.known[:, : SIZE // 2].any()
        np.testing.assert_array_equal(res.known[:, SIZE // 2 :], gb.mask[:, SIZE // 2 :])


class TestSolidTexture:
    """View 00 warped into view 01 (25 degrees apart) against view 01's own rendering."""

    def test_psnr_and_visibility(self, bedroom):
        (ca, cb), (ga, gb) = bedroom["cams"][:2], bedroom["gbs"][:2]
        res = reproject(cb, gb.depth, [(ca, bedroom["images"][0], ga.depth)])
        truth = raytraced_visibility(bedroom["mi_scene"], gb, ca)
        value = psnr(res.image, bedroom["images"][1], res.known)
        agree = float((res.known == truth)[gb.mask].mean())
        print(f"solid texture 00->01: PSNR {value:.1f} dB on {res.known.mean():.1%} known, mask agreement {agree:.4f}")
        assert res.known.sum() > 0.4 * gb.mask.sum()
        assert value >= 40.0
        assert agree >= 0.99

    def test_ray_test_visibility(self, bedroom):
        (ca, cb), (ga, gb) = bedroom["cams"][:2], bedroom["gbs"][:2]
        res = reproject(cb, gb.depth, [(ca, bedroom["images"][0], ga.depth)], mi_scene=bedroom["mi_scene"])
        truth = raytraced_visibility(bedroom["mi_scene"], gb, ca)
        agree = float((res.known == truth)[gb.mask].mean())
        print(f"ray-test mode 00->01: mask agreement {agree:.4f}")
        assert agree >= 0.995
        assert psnr(res.image, bedroom["images"][1], res.known) >= 40.0

    @pytest.mark.parametrize("ray_test", [False, True])
    def test_cubic(self, bedroom, ray_test):
        """Cubic keeps what bilinear sees except bands at depth edges, and its colours match
        view 01's own rendering of the smooth solid texture at least as well."""
        (ca, cb), (ga, gb) = bedroom["cams"][:2], bedroom["gbs"][:2]
        source = [(ca, bedroom["images"][0], ga.depth)]
        mi_scene = bedroom["mi_scene"] if ray_test else None
        bilinear = reproject(cb, gb.depth, source, mi_scene=mi_scene)
        cubic = reproject(cb, gb.depth, source, mi_scene=mi_scene, interpolation="cubic")
        assert not (cubic.known & ~bilinear.known).any()
        assert cubic.known.sum() > 0.85 * bilinear.known.sum()
        both = cubic.known
        truth = bedroom["images"][1]
        assert psnr(cubic.image, truth, both) >= max(50.0, psnr(bilinear.image, truth, both))

    def test_four_sources(self, bedroom):
        cams, gbs, imgs = bedroom["cams"], bedroom["gbs"], bedroom["images"]
        for weighting in ("angle", "first"):
            res = reproject(cams[4], gbs[4].depth, [(cams[i], imgs[i], gbs[i].depth) for i in range(4)], weighting=weighting)
            assert psnr(res.image, imgs[4], res.known) >= 40.0
            total = res.weights.sum(0)
            np.testing.assert_allclose(total[res.known], 1.0, atol=1e-5)
            assert np.all(total[~res.known] == 0.0)

    def test_first_source_wins(self, bedroom):
        cams, gbs, imgs = bedroom["cams"], bedroom["gbs"], bedroom["images"]
        sources = [(cams[i], imgs[i], gbs[i].depth) for i in range(4)]
        res = reproject(cams[4], gbs[4].depth, sources, weighting="first")
        alone = reproject(cams[4], gbs[4].depth, sources[:1])
        assert set(np.unique(res.weights)) <= {0.0, 1.0}
        np.testing.assert_array_equal(res.weights[0] == 1.0, alone.known)
        assert res.known.sum() > alone.known.sum()

    def test_angle_weights_closed_form(self, bedroom):
        """Sources 00 and 03 into view 04: w_s is ((1 + cos a_s) / 2) ** 8 normalised, a_s the
        angle at the point between the rays from 04 and from s; 00 (25 deg of orbit away)
        outweighs 03 (50 deg) wherever both see the point."""
        cams, gbs, imgs = bedroom["cams"], bedroom["gbs"], bedroom["images"]
        res = reproject(cams[4], gbs[4].depth, [(cams[i], imgs[i], gbs[i].depth) for i in (0, 3)])
        both = (res.weights[0] > 0) & (res.weights[1] > 0)
        assert both.sum() > 100
        p = gbs[4].position[both].astype(np.float64)

        def unit(v: np.ndarray) -> np.ndarray:
            return v / np.linalg.norm(v, axis=-1, keepdims=True)

        ray_t = unit(p - cams[4].origin)
        w = [((1 + np.sum(ray_t * unit(p - cams[i].origin), -1)) / 2) ** 8 for i in (0, 3)]
        np.testing.assert_allclose(res.weights[0][both], w[0] / (w[0] + w[1]), atol=2e-3)
        assert np.all(res.weights[0][both] > res.weights[1][both])


class TestTorchReference:
    @pytest.mark.parametrize("weighting", ["angle", "first"])
    def test_agrees_with_drjit(self, bedroom, weighting):
        cams, gbs, imgs = bedroom["cams"], bedroom["gbs"], bedroom["images"]
        sources = [(cams[i], imgs[i], gbs[i].depth) for i in range(4)]
        a = reproject(cams[4], gbs[4].depth, sources, weighting=weighting)
        b = reproject_torch(cams[4], gbs[4].depth, sources, weighting=weighting)
        assert (a.known == b.known).mean() >= 0.995
        same = a.known & b.known & (np.abs(a.weights - b.weights).max(0) < 1e-4)
        assert same.mean() >= 0.99 * a.known.mean()
        assert np.abs(a.image - b.image)[same].max() < 1e-3


class TestProjection:
    def test_matches_camera_project(self):
        """A source image holding its own pixel coordinates, warped across a flat wall, gives
        back the continuous pixel coordinates Camera.project computes for the target's points
        (bilinear interpolation of a linear function is exact)."""
        n = 96
        src = look_at((0.3, 0.2, 0.0), (0.0, 0.0, 5.0), width=n, height=n - 16)
        tgt = look_at((-0.4, 0.0, 0.5), (0.2, 0.1, 5.0), fov_x_deg=50.0, width=n + 8, height=n)

        wall_depth = TestProjection.wall_depth
        image = src.pixel_centers().astype(np.float32)
        res = reproject(tgt, wall_depth(tgt), [(src, image, wall_depth(src))])
        pix, _ = src.project(tgt.unproject(tgt.pixel_centers(), wall_depth(tgt)))
        interior = np.all((pix > 1.0) & (pix < np.array([src.width, src.height]) - 1.0), axis=-1)
        assert interior.sum() > 2000
        assert res.known[interior].all()
        assert np.abs(res.image[interior] - pix[interior]).max() < 0.02

    def test_cubic_is_exact_on_quadratics(self):
        """Warped across a flat wall, a source image holding quadratics of its pixel coordinates
        comes back exactly with Catmull-Rom interpolation; bilinear misses (x / n)**2 by
        f (1 - f) / n**2 at fraction f, up to 1 / (4 n**2)."""
        n = 96
        src = look_at((0.3, 0.2, 0.0), (0.0, 0.0, 5.0), width=n, height=n - 16)
        tgt = look_at((-0.2, 0.1, 0.3), (0.2, 0.1, 5.0), fov_x_deg=50.0, width=n + 8, height=n)
        d_src, d_tgt = self.wall_depth(src), self.wall_depth(tgt)

        def quadratics(xy: np.ndarray) -> np.ndarray:
            x, y = xy[..., 0] / n, xy[..., 1] / n
            return np.stack([x * x, x * y, y * y], -1).astype(np.float32)

        pix, _ = src.project(tgt.unproject(tgt.pixel_centers(), d_tgt))
        interior = np.all((pix > 2.0) & (pix < np.array([src.width, src.height]) - 2.0), axis=-1)
        assert interior.sum() > 2000
        errors = {}
        for interpolation in ("bilinear", "cubic"):
            res = reproject(tgt, d_tgt, [(src, quadratics(src.pixel_centers()), d_src)],
                            interpolation=interpolation)
            assert res.known[interior].all()
            errors[interpolation] = np.abs(res.image[interior] - quadratics(pix[interior])).max()
        assert errors["cubic"] < 2e-6
        assert 0.2 / n**2 < errors["bilinear"] <= 0.25 / n**2 * 1.01

    @staticmethod
    def wall_depth(cam: Camera) -> np.ndarray:
        """Camera z of the wall z = 5 for each pixel centre of ``cam``."""
        ray = cam.ray_directions_camera(cam.pixel_centers()) @ cam.to_world[:3, :3].T
        t = (5.0 - cam.origin[2]) / ray[..., 2]
        return (t * (ray @ cam.forward)).astype(np.float32)


class TestOcclusion:
    """A square at z = 2 in front of a wall at z = 5; the source at the origin, the
    target 1 m to the side, both looking down +z (camera axes = world axes)."""

    N = 128

    @staticmethod
    def depth(cam: Camera) -> np.ndarray:
        """Analytic z depth of the square-and-wall scene for a camera looking down +z."""
        ray = cam.ray_directions_camera(cam.pixel_centers())
        o = cam.origin
        hit = o[:2] + ray[..., :2] * (2.0 - o[2])
        on_square = np.all(np.abs(hit) <= 0.5, axis=-1)
        return np.where(on_square, 2.0 - o[2], 5.0 - o[2]).astype(np.float32)

    def test_background_behind_the_square_is_unknown(self):
        src = look_at((0, 0, 0), (0, 0, 1), width=self.N, height=self.N)
        tgt = look_at((1, 0, 0), (1, 0, 1), width=self.N, height=self.N)
        np.testing.assert_allclose(src.left, [1, 0, 0], atol=1e-12)
        d_src, d_tgt = self.depth(src), self.depth(tgt)
        image = np.where(d_src[..., None] < 3.0, 1.0, 0.25).astype(np.float32) * np.ones(3, np.float32)
        res = reproject(tgt, d_tgt, [(src, image, d_src)])

        p = tgt.unproject(tgt.pixel_centers(), d_tgt)
        wall = d_tgt > 3.0
        # The square's shadow on the wall, seen from the source: |x|, |y| < 1.25.
        r = np.abs(p[..., :2]).max(-1)
        half_fov = 5.0 * math.tan(math.radians(30.0))
        shadow = wall & (r < 1.25 - 0.1)
        lit = wall & (r > 1.25 + 0.1) & (np.abs(p[..., :2]).max(-1) < half_fov - 0.1)
        assert shadow.sum() > 200 and lit.sum() > 200
        assert not res.known[shadow].any()
        assert res.known[lit].all()
        # Known wall pixels carry the wall's colour only: nothing bleeds off the square's edge.
        np.testing.assert_allclose(res.image[wall & res.known], 0.25, atol=1e-5)
        square = (d_tgt < 3.0) & res.known
        assert square.sum() > 200
        np.testing.assert_allclose(res.image[square], 1.0, atol=1e-5)

    def test_cubic_footprint_must_be_visible(self):
        """Cubic: a point is known only when its 4 x 4 footprint is planar, so its known set is
        the bilinear one less a band along the occlusion edges, and no colour crosses them."""
        src = look_at((0, 0, 0), (0, 0, 1), width=self.N, height=self.N)
        tgt = look_at((1, 0, 0), (1, 0, 1), width=self.N, height=self.N)
        d_src, d_tgt = self.depth(src), self.depth(tgt)
        image = np.where(d_src[..., None] < 3.0, 1.0, 0.25).astype(np.float32)
        bilinear = reproject(tgt, d_tgt, [(src, image, d_src)])
        cubic = reproject(tgt, d_tgt, [(src, image, d_src)], interpolation="cubic")
        assert not (cubic.known & ~bilinear.known).any()
        lost = bilinear.known & ~cubic.known
        assert 0 < lost.sum() < 0.1 * bilinear.known.sum()
        values = cubic.image[cubic.known, 0]
        assert np.isin(np.round(values, 5), [1.0, 0.25]).all()


class TestKernel:
    def test_one_compiled_kernel_for_any_cameras(self, bedroom):
        """Cameras and sizes are kernel inputs: a new view pair at another size reuses the same kernels."""
        import drjit as dr

        cams, gbs, imgs = bedroom["cams"], bedroom["gbs"], bedroom["images"]
        small = [c.with_size(96, 80) for c in cams[:2]]
        calls = [lambda: reproject(cams[1], gbs[1].depth, [(cams[0], imgs[0], gbs[0].depth)]),
                 lambda: reproject(small[0], np.ones((80, 96), np.float32),
                                   [(small[1], np.zeros((80, 96, 3), np.float32), np.ones((80, 96), np.float32))])]
        hashes = []
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        try:
            for call in calls:
                dr.kernel_history_clear()
                call()
                hashes.append([k["hash"] for k in dr.kernel_history() if k.get("size", 0) > 1000])
        finally:
            dr.set_flag(dr.JitFlag.KernelHistory, False)
        assert len(hashes[0]) == 2 and hashes[0] == hashes[1]

    def test_bad_shapes(self, bedroom):
        cam, gb, img = bedroom["cams"][0], bedroom["gbs"][0], bedroom["images"][0]
        with pytest.raises(ValueError, match="target depth"):
            reproject(cam, gb.depth[:-1], [(cam, img, gb.depth)])
        with pytest.raises(ValueError, match="source 0"):
            reproject(cam, gb.depth, [(cam, img[:-1], gb.depth)])
        with pytest.raises(ValueError, match="weighting"):
            reproject(cam, gb.depth, [(cam, img, gb.depth)], weighting="mean")
        with pytest.raises(ValueError, match="interpolation"):
            reproject(cam, gb.depth, [(cam, img, gb.depth)], interpolation="lanczos")
        with pytest.raises(ValueError, match="at least one"):
            reproject(cam, gb.depth, [])
