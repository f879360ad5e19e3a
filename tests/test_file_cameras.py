"""Cameras stored in scene files (glTF camera nodes, Mitsuba XML sensors) and given beside them
(nerfstudio transforms.json) become the views."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mi_pipeline.camera import look_at, to_gltf, to_nerfstudio
from mi_pipeline.io.cameras import read_given_cameras
from mi_pipeline.io.ply import write_ply
from mi_pipeline.scene import primitives as P
from mi_pipeline.scene.loaders import load

ROOM = ((0.0, 1.35, 0.0), (5.0, 2.7, 4.0))


def room_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A closed box room (faces pointing out) and a table in it."""
    parts = [P.box(*ROOM), P.box((1.0, 0.4, 0.5), (1.0, 0.8, 0.7))]
    v = np.concatenate([p[0] for p in parts])
    f = np.concatenate([parts[0][1], parts[1][1] + len(parts[0][0])])
    return v, f


def _gltf_with_camera(tmp_path, v, f, nodes: list[dict], cameras: list[dict], roots: list[int]) -> str:
    """A .gltf of mesh (v, f) as the last node, plus the given camera ``nodes`` and ``cameras``."""
    import trimesh

    trimesh.Scene(trimesh.Trimesh(v, f, process=False)).export(tmp_path / "mesh.gltf")
    doc = json.loads((tmp_path / "mesh.gltf").read_text())
    doc.update({"scene": 0, "scenes": [{"nodes": roots + [len(nodes)]}], "nodes": nodes + [{"mesh": 0}], "cameras": cameras})
    path = tmp_path / "cam.gltf"
    path.write_text(json.dumps(doc))
    return str(path)


def test_gltf_camera_node_is_the_first_view(mi, tmp_path):
    v, f = room_mesh()
    cam = look_at((-1.5, 1.6, 1.2), (1.0, 0.9, -1.0), fov_x_deg=70.0, width=640, height=480)
    node, persp = to_gltf(cam)
    path = _gltf_with_camera(tmp_path, v, f, [{"camera": 0, "matrix": node.T.ravel().tolist()}],
                             [{"type": "perspective", "perspective": persp}], [0])
    s = load(path)
    assert len(s.cameras) == 1
    first = s.first_view
    np.testing.assert_allclose(first.origin, cam.origin, atol=1e-5)
    np.testing.assert_allclose(first.forward, cam.forward, atol=1e-5)
    np.testing.assert_allclose(first.up, cam.up, atol=1e-5)
    assert first.fov_y_deg == pytest.approx(cam.fov_y_deg, abs=1e-4)
    assert first.width / first.height == pytest.approx(640 / 480, abs=1e-2)
    # The target is the surface the camera looks at (on its axis, inside the room).
    assert np.allclose(np.cross(s.target - first.origin, first.forward), 0.0, atol=1e-4)
    assert np.all(np.abs(s.target - ROOM[0]) <= np.asarray(ROOM[1]) / 2 + 1e-4)


def test_gltf_nested_nodes_compose(mi, tmp_path):
    # A camera node under a translated, rotated parent: world = parent @ child, -Z forward.
    v, f = P.box((0.0, 0.0, -5.0), (1.0, 1.0, 1.0))[:2]
    half = math.sqrt(0.5)
    nodes = [{"translation": [1.0, 2.0, 0.0], "rotation": [0.0, half, 0.0, half], "children": [1]},
             {"camera": 0, "translation": [0.0, 0.0, 3.0]}]
    cameras = [{"type": "perspective", "perspective": {"yfov": 0.8, "aspectRatio": 2.0, "znear": 0.1}}]
    cam = load(_gltf_with_camera(tmp_path, v, f, nodes, cameras, [0])).first_view
    # +90 degrees about Y maps local +Z to world +X, so the camera sits at x = 1 + 3 looking down -X.
    np.testing.assert_allclose(cam.origin, [4.0, 2.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(cam.forward, [-1.0, 0.0, 0.0], atol=1e-6)
    assert cam.fov_y_deg == pytest.approx(math.degrees(0.8), abs=1e-4) and cam.width == 2 * cam.height


def _xml_with_sensors(tmp_path, cams) -> str:
    v, f = room_mesh()
    write_ply(tmp_path / "room.ply", v, f, np.zeros((len(v), 2)))
    sensors = []
    for c in cams:
        rows = " ".join(f"{x:.9g}" for x in c.to_world.ravel())
        sensors.append(
            f'<sensor type="perspective"><float name="fov" value="{c.fov_y_deg:.9g}"/><string name="fov_axis" value="y"/>'
            f'<transform name="to_world"><matrix value="{rows}"/></transform>'
            f'<film type="hdrfilm"><integer name="width" value="{c.width}"/><integer name="height" value="{c.height}"/></film>'
            "</sensor>")
    path = tmp_path / "scene.xml"
    path.write_text('<scene version="3.0.0">' + "".join(sensors)
                    + '<shape type="ply" id="room"><string name="filename" value="room.ply"/></shape></scene>')
    return str(path)


def test_mitsuba_five_sensors_are_the_views(mi, tmp_path):
    from mi_pipeline.io.cameras import read_cameras_file
    from mi_pipeline.render.views_stage import run_views

    cams = [look_at((-1.8 + 0.6 * k, 1.5, 1.5), (0.0, 1.0, -1.5), fov_x_deg=60.0, width=48, height=32) for k in range(5)]
    run = run_views(_xml_with_sensors(tmp_path, cams), tmp_path / "run", progress=False)
    got = read_cameras_file(run.cameras_path)
    assert [c.name for c in got] == ["00", "01", "02", "03", "04"]
    for a, b in zip(got, cams):
        np.testing.assert_allclose(a.to_world, b.to_world, atol=1e-5)
        assert a.fov_x_deg == pytest.approx(b.fov_x_deg, abs=1e-3) and (a.width, a.height) == (48, 32)


def test_one_sensor_starts_the_schedule(mi, tmp_path):
    from mi_pipeline.io.cameras import read_cameras_file
    from mi_pipeline.render.views_stage import run_views

    cam = look_at((-1.5, 1.5, 1.5), (0.5, 1.0, -1.5), fov_x_deg=60.0, width=48, height=32)
    run = run_views(_xml_with_sensors(tmp_path, [cam]), tmp_path / "run", progress=False)
    got = read_cameras_file(run.cameras_path)
    assert len(got) == 5
    np.testing.assert_allclose(got[0].to_world, cam.to_world, atol=1e-5)


# Y up, metres -> Z up, centimetres (the frame Blender and 3ds Max keep a room in).
_TO_Z_CM = 100.0 * np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _frames(cams, m: np.ndarray, **extra) -> list[dict]:
    """nerfstudio frames of ``cams`` written in the frame the linear map ``m`` (3, 3) takes them to."""
    rot = m / np.cbrt(np.linalg.det(m))
    out = []
    for k, c in enumerate(cams):
        t = np.asarray(to_nerfstudio(c)["transform_matrix"])
        t[:3, :3], t[:3, 3] = rot @ t[:3, :3], m @ t[:3, 3]
        out.append({**to_nerfstudio(c), "transform_matrix": t.tolist(), **{key: v.format(k) for key, v in extra.items()}})
    return out


def _transforms(tmp_path, frames: list[dict], **shared) -> Path:
    path = tmp_path / "transforms.json"
    path.write_text(json.dumps({**shared, "frames": frames}))
    return path


def test_transforms_frames_turn_and_scale_with_their_file(mi, tmp_path):
    """A transforms.json written in the file's frame (Z up, centimetres) gives cameras that stand
    where they stood once the file is turned to Y up and metres; five or more are the views."""
    from mi_pipeline.io.cameras import read_cameras_file
    from mi_pipeline.render.views_stage import run_views
    from mi_pipeline.configs import ViewsConfig

    v, f = room_mesh()
    write_ply(tmp_path / "room.ply", v @ _TO_Z_CM.T, f, np.zeros((len(v), 2)))
    cams = [look_at((-1.8 + 0.6 * k, 1.5, 1.5), (0.0, 1.0, -1.5), fov_x_deg=55.0 + 3 * k, width=48, height=32)
            for k in range(5)]
    path = _transforms(tmp_path, _frames(cams, _TO_Z_CM, file_path="images/frame_{:05d}.jpg"), camera_model="OPENCV")
    run = run_views(str(tmp_path / "room.ply"), tmp_path / "run",
                    ViewsConfig(cameras=path, up="z", scale=0.01), progress=False)
    got = read_cameras_file(run.cameras_path)
    assert [c.name for c in got] == [f"frame_{k:05d}" for k in range(5)]
    for a, b in zip(got, cams):
        np.testing.assert_allclose(a.to_world, b.to_world, atol=1e-6)
        assert a.fov_x_deg == pytest.approx(b.fov_x_deg, abs=1e-6) and (a.width, a.height) == (48, 32)


def test_transforms_intrinsics(tmp_path, caplog):
    """Shared intrinsics with a frame's own winning; the NeRF scenes' camera_angle_x; what a
    centred pinhole cannot render is said in one line; names fall back to indices."""
    eye = np.eye(4).tolist()
    frames = [{"file_path": "a.png", "transform_matrix": eye},
              {"file_path": "b.png", "transform_matrix": eye, "fl_x": 50.0, "fl_y": 50.0}]
    (a, b), in_file_frame = read_given_cameras(_transforms(tmp_path, frames, fl_x=100.0, fl_y=100.0, w=200, h=100))
    assert in_file_frame and (a.name, b.name) == ("a", "b") and (a.width, a.height) == (200, 100)
    assert a.fov_x_deg == pytest.approx(90.0) and b.fov_x_deg == pytest.approx(2 * math.degrees(math.atan(2.0)))
    # OpenGL camera axes (-z forward) become Mitsuba's (+z forward).
    np.testing.assert_allclose(a.forward, [0.0, 0.0, -1.0], atol=1e-12)
    nerf = [{"file_path": "./train/r_0", "transform_matrix": eye}, {"file_path": "./val/r_0", "transform_matrix": eye}]
    with caplog.at_level("WARNING", logger="mi_pipeline"):
        c, _ = read_given_cameras(_transforms(tmp_path, nerf, camera_angle_x=math.radians(40.0), w=64, h=48,
                                              k1=0.1, cx=30.0))
    assert [x.name for x in c] == ["00", "01"] and c[0].fov_x_deg == pytest.approx(40.0)
    assert len(caplog.records) == 1 and "an off-centre principal point, lens distortion left out" in caplog.text
    with pytest.raises(ValueError, match="not a pinhole"):
        read_given_cameras(_transforms(tmp_path, nerf, camera_model="OPENCV_FISHEYE", fl_x=20.0, w=64, h=48))
    with pytest.raises(ValueError, match="frame 00: no w"):
        read_given_cameras(_transforms(tmp_path, nerf, fl_x=20.0))
    # Without w and h (the NeRF scenes), the frames' images give the size; their .png is left out.
    from PIL import Image

    for sub in ("train", "val"):
        (tmp_path / sub).mkdir()
        Image.new("RGB", (40, 30)).save(tmp_path / sub / "r_0.png")
    sized, _ = read_given_cameras(_transforms(tmp_path, nerf, camera_angle_x=math.radians(40.0)))
    assert [(c.width, c.height) for c in sized] == [(40, 30)] * 2 and sized[0].fov_x_deg == pytest.approx(40.0)
    with pytest.raises(ValueError, match="not a rigid transform"):
        read_given_cameras(_transforms(tmp_path, [{"transform_matrix": (2 * np.eye(4)).tolist()}], fl_x=20.0, w=8, h=8))


def test_transforms_written_z_up_beside_a_y_up_export_are_turned(mi, tmp_path, caplog):
    """A Blender add-on writes its cameras in Blender's Z-up world while Blender's glTF and OBJ
    exports turn the room to Y up: the cameras, standing along Z, are turned as the export turned
    the room, with one line; cameras already upright are kept."""
    v, f = room_mesh()
    write_ply(tmp_path / "room.ply", v, f, np.zeros((len(v), 2)))
    cams = [look_at((-1.8 + 0.6 * k, 1.5, 1.5), (0.0, 1.0, -1.5), fov_x_deg=60.0, width=48, height=32) for k in range(5)]
    given, _ = read_given_cameras(_transforms(tmp_path, _frames(cams, _TO_Z_CM / 100.0)))  # Blender's world, metres
    with caplog.at_level("WARNING", logger="mi_pipeline"):
        s = load(str(tmp_path / "room.ply"), up="y", cameras=given)
    assert "cameras turned to Y up" in caplog.text
    for a, b in zip(s.cameras, cams, strict=True):
        np.testing.assert_allclose(a.to_world, b.to_world, atol=1e-9)
    caplog.clear()
    with caplog.at_level("WARNING", logger="mi_pipeline"):
        kept = load(str(tmp_path / "room.ply"), up="y", cameras=cams)
    assert "cameras" not in caplog.text and all(np.array_equal(a.to_world, b.to_world) for a, b in zip(kept.cameras, cams))
    # Cameras looking straight down at the floor, up along Z, stand in the room as they are (turned
    # they would stand outside it): kept.
    down = [look_at((0.5 * k, 2.4, 0.0), (0.5 * k, 0.0, 0.001), (0.0, 0.0, 1.0), 60.0, 48, 32) for k in range(5)]
    assert all(np.array_equal(a.to_world, b.to_world)
               for a, b in zip(load(str(tmp_path / "room.ply"), up="y", cameras=down).cameras, down))
