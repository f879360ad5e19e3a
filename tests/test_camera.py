"""Camera model: projection round trips, schedules, conversions, cameras.json."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mi_pipeline import camera as C


@pytest.fixture
def cam():
    return C.look_at((1.0, 1.6, 3.0), (0.0, 0.8, 0.0), fov_x_deg=60.0, width=320, height=240)


class TestProjection:
    def test_round_trip_pixel_world_pixel(self, cam):
        rng = np.random.default_rng(0)
        px = rng.uniform([0, 0], [cam.width, cam.height], (1000, 2))
        depth = rng.uniform(0.5, 20.0, 1000)
        world = cam.unproject(px, depth)
        back, z = cam.project(world)
        assert np.abs(back - px).max() < 1e-3
        assert np.allclose(z, depth, rtol=1e-9)

    def test_principal_point_and_axes(self, cam):
        (u, v), z = cam.project(cam.origin + 2.0 * cam.forward)
        assert abs(u - cam.width / 2) < 1e-9 and abs(v - cam.height / 2) < 1e-9 and abs(z - 2.0) < 1e-12
        # Camera +x (left) lands on the image's left half, +y (up) on the top half.
        (u, _), _ = cam.project(cam.origin + cam.forward + 0.1 * cam.left)
        (_, v), _ = cam.project(cam.origin + cam.forward + 0.1 * cam.up)
        assert u < cam.width / 2 and v < cam.height / 2

    def test_fov_edges(self, cam):
        half = math.radians(cam.fov_x_deg / 2)
        p = cam.origin + cam.forward + math.tan(half) * cam.left
        (u, _), _ = cam.project(p)
        assert abs(u) < 1e-9

    def test_rejects_bad_input(self):
        with pytest.raises(ValueError):
            C.Camera(np.full((4, 4), np.nan))
        with pytest.raises(ValueError):
            C.look_at((0, 0, 0), (0, 0, 0))


class TestSchedule:
    def test_paper_schedule_angles(self, cam):
        target = np.array([0.0, 0.8, 0.0])
        views = C.paper_schedule(cam, target)
        assert [v.name for v in views] == ["00", "01", "02", "03", "04"]

        def lon_lat(c):
            d = c.origin - target
            return math.degrees(math.atan2(d[0], d[2])), math.degrees(math.asin(d[1] / np.linalg.norm(d)))

        lon0, lat0 = lon_lat(views[0])
        expected = [(25, 0), (-25, 0), (0, 25), (0, -25)]
        for v, (dlon, dlat) in zip(views[1:], expected):
            lon, lat = lon_lat(v)
            assert abs(lon - lon0 - dlon) < 1e-6 and abs(lat - lat0 - dlat) < 1e-6
            assert abs(np.linalg.norm(v.origin - target) - np.linalg.norm(cam.origin - target)) < 1e-9
            # Every view looks at the target.
            (u, vv), _ = v.project(target)
            assert abs(u - v.width / 2) < 1e-6 and abs(vv - v.height / 2) < 1e-6

    def test_paper_schedule_takes_an_open_view_first(self, cam):
        target = np.array([0.0, 0.8, 0.0])
        plain = C.paper_schedule(cam, target, free=lambda p: np.ones(len(p), bool))
        # A view test failing every camera below 1 m (say, under a table top): the -lat view moves up.
        above = C.paper_schedule(cam, target, free=lambda p: np.ones(len(p), bool),
                                 open_view=lambda cams: np.array([c.origin[1] >= 1.0 for c in cams]))
        assert plain[4].origin[1] < 1.0 <= above[4].origin[1]
        for a, b in zip(plain[:4], above[:4]):
            np.testing.assert_array_equal(a.to_world, b.to_world)
        # Where the test fails every free place, the schedule keeps the first free one.
        none = C.paper_schedule(cam, target, free=lambda p: np.ones(len(p), bool),
                                open_view=lambda cams: np.zeros(len(cams), bool))
        np.testing.assert_array_equal(none[4].to_world, plain[4].to_world)

    def test_fly_through_is_smooth(self, cam):
        path = C.fly_through(cam, np.array([0.0, 0.8, 0.0]), n_frames=100)
        assert len(path) == 100
        steps = np.linalg.norm(np.diff([c.origin for c in path], axis=0), axis=1)
        assert steps.max() < 0.1 and steps.max() / max(np.median(steps), 1e-9) < 5


class TestConversions:
    def test_json_round_trip(self, cam):
        back = C.cameras_from_json(C.cameras_to_json([cam]))[0]
        assert np.allclose(back.to_world, cam.to_world) and back.fov_x_deg == cam.fov_x_deg

    @pytest.mark.parametrize("doc", [{}, {"cameras": []}, {"cameras": [{"fov_x_deg": 10}]},
                                     {"cameras": [{"to_world": [[1, 0], [0, 1]]}]},
                                     {"cameras": [{"to_world": (2 * np.eye(4)).tolist()}]}])
    def test_json_malformed(self, doc):
        with pytest.raises(ValueError):
            C.cameras_from_json(doc)

    def test_opencv_projection_agrees(self, cam):
        k, r, t = C.to_opencv(cam)
        pts = cam.unproject(np.array([[10.0, 20.0], [200.0, 100.0]]), np.array([2.0, 5.0]))
        pc = pts @ r.T + t
        uv = (pc @ k.T)[:, :2] / pc[:, 2:]
        assert np.abs(uv - cam.project(pts)[0]).max() < 1e-9
        back = C.from_opencv(k, r, t, cam.width, cam.height)
        assert np.allclose(back.to_world, cam.to_world) and abs(back.fov_x_deg - cam.fov_x_deg) < 1e-9

    def test_gltf_round_trip(self, cam):
        node, persp = C.to_gltf(cam)
        # glTF cameras look down their local -z.
        assert np.allclose(-node[:3, 2], cam.forward)
        back = C.from_gltf(node, persp["yfov"], cam.width, cam.height)
        assert np.allclose(back.to_world, cam.to_world) and abs(back.fov_x_deg - cam.fov_x_deg) < 1e-9

    def test_meshlab_rotation_is_orthonormal(self, cam):
        attrs = C.to_meshlab(cam)
        rot = np.array(attrs["RotationMatrix"].split(), float).reshape(4, 4)[:3, :3]
        assert np.allclose(rot @ rot.T, np.eye(3), atol=1e-8)
        assert np.allclose(rot[2], -cam.forward)
