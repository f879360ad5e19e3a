"""A user's own closed room: automatic cameras inside it, in either face winding."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mi_pipeline.scene import primitives as P
from mi_pipeline.scene.mesh import Scene, merge_parts

ROOM = ((0.0, 1.35, 0.0), (5.0, 2.7, 4.0))
FURNITURE = {
    "bed": ((-1.2, 0.25, -1.0), (1.6, 0.5, 2.0)),
    "table": ((1.5, 0.4, 0.8), (1.0, 0.8, 0.7)),
    "wardrobe": ((2.1, 1.0, -1.5), (0.6, 2.0, 1.0)),
}


def closed_room(inward: bool) -> Scene:
    """A closed 5 x 2.7 x 4 m box room (one surface: walls, floor, ceiling) with three pieces of furniture.

    ``inward`` turns the room's faces (and normals) towards its inside; otherwise they
    point out, as a scaled cube from a modelling tool does.
    """
    v, f, n = P.box(*ROOM)
    if inward:
        f, n = f[:, ::-1], -n
    # P.box's triangles come in pairs per side: -x, +x, -y (floor), +y (ceiling), -z, +z.
    side = {"floor": [4, 5], "ceiling": [6, 7], "walls": [0, 1, 2, 3, 8, 9, 10, 11]}
    pieces = [(k, k.rstrip("s"), v, f[rows], n) for k, rows in side.items()]
    pieces += [(k, "furniture", *P.box(c, s)) for k, (c, s) in FURNITURE.items()]
    return merge_parts(pieces, name="closed_room")


def write_obj(scene: Scene, path: Path) -> Path:
    """``scene`` as an OBJ with one ``o`` object and ``usemtl`` per part."""
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in scene.vertices]
    for k, name in enumerate(scene.part_names):
        lines += [f"o {name}", f"usemtl {name}"]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in scene.faces[scene.face_part == k]]
    path.write_text("\n".join(lines) + "\n")
    return path


def inside_box(p: np.ndarray, box: tuple, pad: float = 0.0) -> bool:
    c, s = np.asarray(box[0]), np.asarray(box[1]) / 2 + pad
    return bool(np.all(np.abs(np.asarray(p) - c) < s))


@pytest.mark.parametrize("inward", [True, False])
def test_free_space_ignores_winding(mi, inward):
    from mi_pipeline.render.freespace import FreeSpace

    space = FreeSpace(closed_room(inward))
    assert space.is_room
    assert space.inside_solid(np.array([-1.2, 0.2, -1.0]))  # inside the bed
    assert not space.inside_solid(np.array([0.0, 1.5, 0.0]))  # the room's air
    assert not space.free(np.array([[0.0, 1.5, 9.0]]))[0]  # outside the room is not free


def test_a_room_open_above_gets_its_cameras_inside(mi):
    """Walls and a floor without a ceiling (Apple RoomPlan, many architectural exports): a walled room, not a
    closed one, so the cameras stand inside it, below the walls' top, and the lights stay the open-scene preset's."""
    from mi_pipeline.render.freespace import FreeSpace, auto_first_view
    from mi_pipeline.scene.procedural import SCENES

    v, f, n = P.box(*ROOM)
    side = {"floor": [4, 5], "walls": [0, 1, 2, 3, 8, 9, 10, 11]}
    pieces = [(k, k.rstrip("s"), v, f[rows], n) for k, rows in side.items()]
    scene = merge_parts(pieces + [(k, "furniture", *P.box(c, s)) for k, (c, s) in FURNITURE.items()], name="open_above")
    space = FreeSpace(scene)
    assert space.is_walled and not space.is_room
    assert space.free(np.array([[0.0, 1.5, 0.0]]))[0]
    # Just above the walls every ray going down still hits the room, yet a camera there is outside it.
    assert not space.free(np.array([[0.0, 2.8, 0.0], [0.0, 1.5, 9.0]])).any()
    cam, _, kind = auto_first_view(scene)
    assert kind == "room" and inside_box(cam.origin, ROOM) and cam.origin[1] < 2.7
    # The shipped rooms are cut-aways, their front wall missing and their floor reaching past the opening: neither,
    # though almost every ray going down hits that floor (their views look in from outside).
    for name in SCENES:
        space = FreeSpace(SCENES[name](0))
        assert not space.is_walled and not space.is_room, name


def test_a_view_facing_a_wardrobe_at_arms_length_is_not_open(mi):
    from mi_pipeline.camera import look_at
    from mi_pipeline.render.freespace import FreeSpace

    space = FreeSpace(closed_room(False))
    first = look_at((-1.5, 1.6, 1.6), (0.5, 0.8, -0.5), fov_x_deg=60.0, width=64, height=64)
    # 0.45 m from the wardrobe's -x face (x = 1.8), looking straight at it: every ray ends within about 0.6 m.
    close = look_at((1.35, 1.0, -1.5), (2.0, 1.0, -1.5), fov_x_deg=60.0, width=64, height=64)
    across = look_at((1.35, 1.0, -1.5), (-2.0, 1.0, -1.5), fov_x_deg=60.0, width=64, height=64)
    assert space.open_test(first)([first, close, across]).tolist() == [True, False, True]


def test_fly_through_from_a_view_near_a_wall(mi):
    from mi_pipeline.camera import NoFreePath, fly_through, look_at
    from mi_pipeline.render.freespace import FreeSpace

    space = FreeSpace(closed_room(True))
    # A user's view 0.2 m from the +z wall (z = 2), closer than the 0.3 m margin.
    first = look_at((0.0, 1.6, 1.8), (0.0, 1.0, 0.0), fov_x_deg=60.0, width=32, height=32)
    target = np.array([0.0, 1.0, 0.0])
    assert not space.free(first.origin[None])[0]
    with pytest.raises(NoFreePath, match="free space"):
        fly_through(first, target, 20, free=space.free)
    free = space.free_around(first.origin)
    path = fly_through(first, target, 20, free=free)
    origins = np.stack([c.origin for c in path])
    assert free(origins).all() and (origins[:, 2] < 2.0 - 0.5 * 0.2 + 1e-6).all()
    # The camera moves: a path standing still would measure no flicker at all.
    assert np.linalg.norm(np.diff(origins, axis=0), axis=1).max() > 1e-3


def test_fly_through_from_a_view_in_front_of_a_doorway(mi):
    """A user's camera just inside a room's door (Omniverse scenes put it there) sees the opening behind it:
    fewer of its rays hit than a closed room asks, so the fly-through asks its paths only as much enclosure
    as the view has, and still never leaves through the door."""
    from mi_pipeline.camera import fly_through, look_at
    from mi_pipeline.render.freespace import ENCLOSED_HITS, FreeSpace

    slabs = {"floor": ((0.0, -0.05, 0.0), (5.0, 0.1, 4.0)), "ceiling": ((0.0, 2.75, 0.0), (5.0, 0.1, 4.0)),
             "wall_back": ((0.0, 1.35, -2.05), (5.0, 2.7, 0.1)), "wall_left": ((-2.55, 1.35, 0.0), (0.1, 2.7, 4.0)),
             "wall_right": ((2.55, 1.35, 0.0), (0.1, 2.7, 4.0)),
             # The front wall (z = 2) with a door 1 m wide and 2.2 m high in its middle.
             "wall_a": ((-1.5, 1.35, 2.05), (2.0, 2.7, 0.1)), "wall_b": ((1.5, 1.35, 2.05), (2.0, 2.7, 0.1)),
             "lintel": ((0.0, 2.45, 2.05), (1.0, 0.5, 0.1))}
    scene = merge_parts([(k, k.split("_")[0], *P.box(c, s)) for k, (c, s) in slabs.items()], name="door_room")
    space = FreeSpace(scene)
    assert space.is_room
    first = look_at((0.0, 1.6, 1.6), (0.0, 1.0, -1.0), fov_x_deg=60.0, width=32, height=32)
    target = np.array([0.0, 1.0, -1.0])
    share = float(space.enclosure(space.probe(first.origin[None]))[0])
    assert share < ENCLOSED_HITS and not space.free(first.origin[None])[0]
    free = space.free_around(first.origin)
    path = fly_through(first, target, 20, free=free)
    origins = np.stack([c.origin for c in path])
    assert (origins[:, 2] < 2.0).all() and np.linalg.norm(np.diff(origins, axis=0), axis=1).max() > 1e-3
    # Through the door and outside, the room encloses a camera less than it does the view.
    assert not free(np.array([[0.0, 1.6, 2.6], [0.0, 1.6, 3.5]])).any()


def test_object_is_framed_from_outside(mi):
    from mi_pipeline.render.freespace import auto_first_view

    cube = merge_parts([("cube", "object", *P.box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)))])
    cam, target, kind = auto_first_view(cube)
    assert kind == "object" and not inside_box(cam.origin, ((0, 0, 0), (1, 1, 1)), 0.5)
    px, z = cam.project(cube.vertices)
    assert (z > 0).all() and (px >= 0).all() and (px <= cam.width).all()


def four_walled_room() -> Scene:
    """:func:`closed_room` (faces out) with each wall a part of its own: wall_-x, wall_+x, wall_-z, wall_+z."""
    v, f, n = P.box(*ROOM)
    side = {"floor": [4, 5], "ceiling": [6, 7], "wall_-x": [0, 1], "wall_+x": [2, 3], "wall_-z": [8, 9], "wall_+z": [10, 11]}
    pieces = [(k, k.split("_")[0], v, f[rows], n) for k, rows in side.items()]
    pieces += [(k, "furniture", *P.box(c, s)) for k, (c, s) in FURNITURE.items()]
    return merge_parts(pieces, name="four_walls")


def _parts_seen(scene: Scene, cams: list, share: float = 0.05) -> set[str]:
    """Names of the parts covering at least ``share`` of some camera's pixels (its G-buffer part ids)."""
    from mi_pipeline.render import mitsuba_scene
    from mi_pipeline.render.gbuffers import render_gbuffers

    mis = mitsuba_scene.scene(scene)
    seen = set()
    for c in cams:
        part = render_gbuffers(mis, scene, c.with_size(48, 48)).part
        seen |= {scene.part_names[k - 1] for k in np.unique(part) if k and (part == k).mean() >= share}
    return seen


def test_the_room_schedule_sees_every_wall_and_piece_of_furniture(mi):
    """From the automatic first view, the room schedule's five views stand in free space at eye height and see each
    wall and each piece of furniture over 5 % of some view; the paper's orbit of one corner does not."""
    from mi_pipeline.camera import paper_schedule
    from mi_pipeline.render.freespace import FreeSpace, auto_first_view, room_schedule

    scene = four_walled_room()
    space = FreeSpace(scene)
    first, target, kind = auto_first_view(scene)
    assert kind == "room"
    cams = room_schedule(space, first, 5)
    assert [c.name for c in cams] == ["00", "01", "02", "03", "04"]
    np.testing.assert_array_equal(cams[0].to_world, first.to_world)
    assert space.free(np.stack([c.origin for c in cams])).all()
    assert all(abs(c.origin[1] - 1.6) < 1e-6 and c.fov_x_deg == first.fov_x_deg for c in cams)
    wanted = {"wall_-x", "wall_+x", "wall_-z", "wall_+z", *FURNITURE}
    assert wanted <= _parts_seen(scene, cams)
    assert not wanted <= _parts_seen(scene, paper_schedule(first, target, free=space.free))
    # Each view adds to what the ones before it saw: no two stand at one place facing one way.
    keys = {(tuple(np.round(c.origin, 3)), tuple(np.round(c.forward, 3))) for c in cams}
    assert len(keys) == 5
    assert len(room_schedule(space, first, 3)) == 3


def test_views_stage_picks_the_schedule(mi, tmp_path):
    """A room file gets the room schedule by default, ``schedule="paper"`` the paper's; a shipped scene the paper's; an
    object asked for the room schedule is refused in one line before anything is written."""
    from mi_pipeline.camera import paper_schedule
    from mi_pipeline.configs import ViewsConfig
    from mi_pipeline.io.cameras import read_cameras_file
    from mi_pipeline.render.freespace import FreeSpace
    from mi_pipeline.render.views_stage import run_views
    from mi_pipeline.scene.loaders import load
    from mi_pipeline.scene.mesh import SceneError

    obj = write_obj(four_walled_room(), tmp_path / "room.obj")
    runs = {k: run_views(str(obj), tmp_path / k, ViewsConfig(res=(24, 24), schedule=k), progress=False) for k in ("auto", "paper")}
    assert [r.manifest()["stages"]["views"]["schedule"] for r in runs.values()] == ["room", "paper"]
    room, paper = (read_cameras_file(r.cameras_path) for r in runs.values())
    loaded = load(str(obj))
    space = FreeSpace(loaded)
    expect = paper_schedule(loaded.first_view, loaded.target, free=space.free, open_view=space.open_test(loaded.first_view))
    for got, want in zip(paper, expect):
        np.testing.assert_allclose(got.to_world, want.to_world, atol=1e-6)
    assert len(room) == 5 and np.allclose(room[0].to_world, paper[0].to_world)
    # The paper's views all face the first view's target; the room's turn about the room.
    turn = [math.degrees(math.acos(np.clip(c.forward @ room[0].forward, -1, 1))) for c in room[1:]]
    assert max(turn) > 90.0
    six = run_views(str(obj), tmp_path / "six", ViewsConfig(res=(24, 24), room_views=6), progress=False)
    assert len(read_cameras_file(six.cameras_path)) == 6
    shipped = read_cameras_file(run_views("bathroom", tmp_path / "bath", ViewsConfig(res=(24, 24)), progress=False).cameras_path)
    scene = load("bathroom")
    space = FreeSpace(scene)
    expect = paper_schedule(scene.first_view, scene.target, free=space.free, open_view=space.open_test(scene.first_view))
    for got, want in zip(shipped, expect):
        np.testing.assert_allclose(got.to_world, want.to_world, atol=1e-6)
    cube = write_obj(merge_parts([("cube", "object", *P.box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)))]), tmp_path / "cube.obj")
    with pytest.raises(SceneError, match="room schedule needs a room"):
        run_views(str(cube), tmp_path / "cube", ViewsConfig(res=(24, 24), schedule="room"), progress=False)
    assert not (tmp_path / "cube").exists()


def test_a_camera_outside_the_closed_room_is_passed_over(mi, tmp_path, caplog):
    """Blender's default camera left in a file stands outside the room: the views start from the file's camera inside
    it, or, with none inside, from the automatic view (at the automatic schedule's size), saying so in one line."""
    import json

    from mi_pipeline.camera import look_at, to_nerfstudio
    from mi_pipeline.configs import ViewsConfig
    from mi_pipeline.io.cameras import read_cameras_file
    from mi_pipeline.io.scene_files import read_scene
    from mi_pipeline.render.freespace import auto_first_view
    from mi_pipeline.render.views_stage import AUTO_RES, run_views

    obj = write_obj(four_walled_room(), tmp_path / "room.obj")
    outside = look_at((7.4, 5.0, 6.9), (0.0, 1.0, 0.0), fov_x_deg=40.0, width=64, height=36, name="outside")
    inside = look_at((-0.5, 1.5, 1.4), (1.5, 0.8, -1.0), fov_x_deg=60.0, width=64, height=48, name="inside")
    for name, cams in (("both", [outside, inside]), ("alone", [outside])):
        doc = {"frames": [{**to_nerfstudio(c), "file_path": f"images/{c.name}.png"} for c in cams]}
        (tmp_path / f"{name}.json").write_text(json.dumps(doc))
    both = run_views(str(obj), tmp_path / "both", ViewsConfig(cameras=tmp_path / "both.json"), progress=False)
    assert "room.obj: the file's first camera stands outside the closed room" in caplog.text
    first = read_cameras_file(both.cameras_path)[0]
    np.testing.assert_allclose(first.origin, inside.origin, atol=1e-6)
    assert (first.width, first.height) == (64, 48)
    np.testing.assert_allclose(read_scene(both.scene_dir).first_view.to_world, first.to_world, atol=1e-6)
    alone = run_views(str(obj), tmp_path / "alone", ViewsConfig(cameras=tmp_path / "alone.json"), progress=False)
    first = read_cameras_file(alone.cameras_path)[0]
    auto, _, _ = auto_first_view(four_walled_room())
    np.testing.assert_allclose(first.origin, auto.origin, atol=1e-6)
    assert (first.width, first.height) == AUTO_RES


@pytest.fixture(scope="module")
def room_runs(tmp_path_factory):
    from mi_pipeline.atlas.stage import run_bake
    from mi_pipeline.configs import BakeConfig, GenerateConfig, PredictConfig, ViewsConfig
    from mi_pipeline.generate.stage import run_generate
    from mi_pipeline.render.views_stage import run_views
    from mi_pipeline.svbrdf.stage import run_predict

    root = tmp_path_factory.mktemp("rooms")
    runs = {}
    for inward in (True, False):
        obj = write_obj(closed_room(inward), root / f"room_{'in' if inward else 'out'}.obj")
        runs[inward] = run = run_views(str(obj), root / f"run_{inward}", ViewsConfig(res=(96, 96)), progress=False)
        run_generate(run.root, GenerateConfig(prompt="oak floor, white plaster walls", spp=4), progress=False)
        run_predict(run.root, PredictConfig(predictor="oracle"), progress=False)
        run_bake(run.root, BakeConfig(size=512))
    return runs


def test_auto_cameras_stand_inside_the_room(room_runs):
    from mi_pipeline.io.views import read_gbuffers
    from mi_pipeline.io.cameras import read_cameras_file

    for run in room_runs.values():
        cams = read_cameras_file(run.cameras_path)
        assert len(cams) == 5
        for c in cams:
            assert inside_box(c.origin, ROOM, -0.2), c.origin
            assert not any(inside_box(c.origin, box, 0.2) for box in FURNITURE.values()), (c.name, c.origin)
            g = read_gbuffers(run.root / "views" / c.name)
            assert g.mask.mean() >= 0.98
        # View 00 stands at eye height above the floor.
        assert abs(cams[0].origin[1] - 1.6) < 0.05


def test_windings_give_the_same_views(room_runs):
    from mi_pipeline.io.views import read_gbuffers
    from mi_pipeline.io.cameras import read_cameras_file

    a, b = room_runs[True], room_runs[False]
    for ca, cb in zip(read_cameras_file(a.cameras_path), read_cameras_file(b.cameras_path)):
        np.testing.assert_allclose(ca.to_world, cb.to_world, atol=1e-6)
        ga, gb = read_gbuffers(a.root / "views" / ca.name), read_gbuffers(b.root / "views" / cb.name)
        np.testing.assert_allclose(ga.depth, gb.depth, atol=1e-4)
        assert np.array_equal(ga.part, gb.part)


def test_windings_give_the_same_atlas(room_runs):
    from mi_pipeline.io.images import linear_to_srgb, read_png
    from mi_pipeline.io.views import read_gbuffers, read_gt

    # The two unwraps lay charts out differently: compare the atlases where the views look,
    # and measure the noise floor as the same comparison of the exact GT view buffers
    # (sampled from each run's GT atlas through its own layout).
    seen, truth = {}, {}
    for inward, run in room_runs.items():
        atlas = read_png(run.root / "atlas" / "basecolor.png").astype(np.float64)
        rows, gts = [], []
        for name in run.view_names():
            g = read_gbuffers(run.root / "views" / name)
            texel = np.clip((g.uv[g.mask] * atlas.shape[0]).astype(int), 0, atlas.shape[0] - 1)
            rows.append(atlas[texel[:, 1], texel[:, 0]])
            gts.append(linear_to_srgb(read_gt(run.root / "views" / name)["basecolor"][g.mask]))
        seen[inward], truth[inward] = np.concatenate(rows), np.concatenate(gts)
        assert np.abs(seen[inward] - truth[inward]).mean() < 0.015
    floor = np.abs(truth[True] - truth[False]).mean()
    assert np.abs(seen[True] - seen[False]).mean() <= 1.2 * floor + 0.002
    # Two-sided shading: the outward room is lit like the inward one, not black.
    for run in room_runs.values():
        assert read_png(run.root / "views" / "00" / "rgb.png").mean() > 0.1


def _luma(img: np.ndarray) -> np.ndarray:
    return img[..., :3] @ np.array([0.2126, 0.7152, 0.0722])


@pytest.mark.parametrize("preset", ["room", "envmap"])
def test_closed_room_lighting_is_exposed(mi, preset):
    from mi_pipeline.render import lighting, mitsuba_scene, pathtrace
    from mi_pipeline.render.freespace import auto_first_view

    scene = closed_room(False)
    em, exposure = lighting.scene_preset(preset, scene)
    assert exposure is None and "ceiling" in em and not any(e.get("type") == "envmap" for e in em.values())
    cam = auto_first_view(scene)[0].with_size(64, 64)
    exposure = lighting.auto_exposure(scene, em, cam)
    grey = {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.6}}}
    frame = lighting.tonemap(pathtrace.trace(mitsuba_scene.scene(scene, grey, em), cam, 16).image, exposure)
    assert 0.25 < _luma(frame).mean() < 0.85 and (frame >= 254 / 255).all(axis=-1).mean() < 0.05


def test_closed_room_relit_frames_and_finite_psnr(room_runs):
    from mi_pipeline.configs import EvaluateConfig
    from mi_pipeline.evaluate.stage import run_evaluate
    from mi_pipeline.io.images import read_png
    from mi_pipeline.render.relight import RelightConfig
    from mi_pipeline.render.relight_stage import run_relight

    run = room_runs[False]
    run_relight(run.root, RelightConfig(frames=2, env_frames=2, res=(48, 48), spp=8))
    frames = sorted((run.root / "relit").glob("*.png"))
    assert len(frames) == 8
    for f in frames:
        img = read_png(f)
        assert 0.12 < _luma(img).mean() < 0.85, f.name
        assert (img >= 254 / 255).all(axis=-1).mean() < 0.1, f.name
    metrics = run_evaluate(run.root, EvaluateConfig(flicker_frames=3, flicker_res=(32, 32)))
    assert np.isfinite(metrics["relit"]["psnr"]) and np.isfinite(metrics["relit"]["flip"])


def test_z_up_centimetre_and_messy_files_match_the_original(mi, tmp_path, caplog):
    from dataclasses import replace

    from mi_pipeline.configs import ViewsConfig
    from mi_pipeline.io.views import read_gbuffers
    from mi_pipeline.io.cameras import read_cameras_file
    from mi_pipeline.render.views_stage import run_views

    room = closed_room(False)
    # Z up (x, y, z) -> (x, -z, y); centimetres; a copy with duplicate (re-wound) and degenerate faces.
    z_up = replace(room, vertices=room.vertices[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0]))
    cm = replace(room, vertices=room.vertices * 100.0)
    extra = np.array([[0, 0, 1]])
    messy = replace(room, faces=np.concatenate([room.faces, room.faces[:6, ::-1], extra]),
                    face_part=np.concatenate([room.face_part, room.face_part[:6], [0]]))
    variants = {"orig": (room, {}), "zup": (z_up, {"up": "z"}), "cm": (cm, {}), "messy": (messy, {})}
    runs = {}
    for name, (scene, kwargs) in variants.items():
        obj = write_obj(scene, tmp_path / f"{name}.obj")
        runs[name] = run_views(str(obj), tmp_path / f"run_{name}", ViewsConfig(res=(48, 48), **kwargs), progress=False)
    assert "taken as centimetres" in caplog.text and "dropped 1 degenerate and 6 duplicate faces" in caplog.text
    ref = read_cameras_file(runs["orig"].cameras_path)
    for name in ("zup", "cm", "messy"):
        for a, b in zip(ref, read_cameras_file(runs[name].cameras_path)):
            np.testing.assert_allclose(a.to_world, b.to_world, atol=1e-4, err_msg=name)
            da = read_gbuffers(runs["orig"].root / "views" / a.name).depth
            db = read_gbuffers(runs[name].root / "views" / b.name).depth
            np.testing.assert_allclose(da, db, atol=1e-3, err_msg=name)


def test_refine_rebuilds_the_lights_the_closed_room_was_rendered_with(room_runs):
    """A closed room's views are lit from inside; refine must fit them under those lights, not the open-room preset."""
    from mi_pipeline.generate.render_gen import RenderGenerator
    from mi_pipeline.io.scene_files import read_scene
    from mi_pipeline.refine.stage import known_emitters

    run = room_runs[True]
    scene = read_scene(run.scene_dir)
    rebuilt = known_emitters(run, scene)
    used = RenderGenerator(scene, "oak floor, white plaster walls", atlas_size=64).emitters
    assert set(rebuilt) == set(used) and "ceiling" in rebuilt
    for k, v in used.items():
        if "position" in v:
            np.testing.assert_allclose(rebuilt[k]["position"], v["position"])
