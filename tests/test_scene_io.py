"""Scene loading (real third-party files), the UV atlas, the views stage and bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mi_pipeline.configs import ViewsConfig
from mi_pipeline.scene import unwrap as U
from mi_pipeline.scene.loaders import load
from mi_pipeline.scene.mesh import SceneError
from mi_pipeline.scene.procedural import SCENES

ASSIMP = Path("/usr/share/assimp/models")
needs_assimp = pytest.mark.skipif(not ASSIMP.is_dir(), reason="Debian's assimp-testmodels is not installed")


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mi_pipeline.cli", *args], capture_output=True, text=True, cwd=cwd)


@needs_assimp
@pytest.mark.parametrize("rel, n_faces", [
    ("OBJ/box.obj", 12),
    ("OBJ/cube_usemtl.obj", 12),
    ("PLY/cube_binary.ply", 12),
    ("PLY/Wuson.ply", 3732),
    ("glTF2/BoxTextured-glTF-Binary/BoxTextured.glb", 12),
    ("glTF2/BoxTextured-glTF/BoxTextured.gltf", 12),
])
def test_loads_third_party_files(rel, n_faces):
    s = load(str(ASSIMP / rel))
    assert len(s.faces) == n_faces and np.isfinite(s.vertices).all()
    assert s.first_view is not None
    # The automatic first view sees the whole object in front of it.
    px, z = s.first_view.project(s.vertices)
    assert (z > 0).all() and (px >= 0).all() and (px[:, 0] <= s.first_view.width).all()


@needs_assimp
def test_part_names_from_materials():
    s = load(str(ASSIMP / "OBJ/cube_usemtl.obj"))
    assert set(s.part_names) == {"mtl", "mtl2", "mtl3"}


@pytest.mark.parametrize("name, category", [
    ("FloorLamp_Pole", "object"), ("Room_floor", "floor"), ("Door_Handle", "metal_fixture"), ("Laptop", "appliance"),
    ("TableLeg.001", "furniture"), ("BedsideTable", "furniture"), ("Curtains", "soft"), ("walls", "wall"),
    ("kitchen_counter", "furniture"), ("TV", "appliance"), ("Cube.003", "object"), ("oven_door", "appliance"),
    ("Cabinet_Door.002", "furniture"), ("Front_Door", "wall"), ("WC_Custom_2", "sanitary"), ("Basin", "sanitary"),
    ("sink_cabinet", "furniture"), ("Bathtub", "sanitary")])
def test_category_from_a_name(name, category):
    # Whole words, the last naming word winning: an exporter's "FloorLamp" is no floor, a "Laptop" no tap.
    from mi_pipeline.scene.mesh import category_for

    assert category_for(name) == category


@needs_assimp
@pytest.mark.parametrize("rel", [
    "glTF2/IndexOutOfRange/IndexOutOfRange.gltf",
    "glTF2/IndexOutOfRange/AllIndicesOutOfRange.gltf",
    "glTF2/wrongTypes/badArray.gltf",
    "glTF2/wrongTypes/badObject.gltf",
    "glTF2/BoxWithInfinites-glTF-Binary/BoxWithInfinites.glb",
    "glTF2/MissingBin/BoxTextured.gltf",
    "PLY/points.ply",
])
def test_malformed_files_fail_cleanly(rel, tmp_path):
    out = tmp_path / "run"
    r = cli("views", str(ASSIMP / rel), "--out", str(out))
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("mi-pipeline: error:") and "Traceback" not in r.stderr
    assert not out.exists()


def test_bad_input_lines(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"cameras": [{"to_world": [[1, 0, 0]]}]}')
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    unknown = tmp_path / "mesh.xyz"
    unknown.write_text("1 2 3\n")
    inside = tmp_path / "inside.json"
    inside.write_text(json.dumps({"cameras": [{"to_world": [[-1, 0, 0, 1.68], [0, 1, 0, 1.5], [0, 0, -1, 0.6], [0, 0, 0, 1]]}]}))
    cases = [
        (["views", str(tmp_path / "missing.obj")], "no such file"),
        (["views", str(unknown)], "unknown scene format"),
        (["views", str(empty)], "no triangles"),
        (["views", str(nan)], "NaN"),
        (["views", "bedroom", "--cameras", str(bad)], "cameras.json"),
        (["views", "bedroom", "--cameras", str(inside)], "inside the scene's geometry"),
    ]
    for args, needle in cases:
        out = tmp_path / "run"
        r = cli(*args, "--out", str(out))
        assert r.returncode != 0, args
        assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, (args, r.stderr)
        assert not out.exists()


def test_xatlas_failure_falls_back(bedroom_uv, monkeypatch, tmp_path):
    from mi_pipeline.scene.procedural import bedroom

    monkeypatch.setenv("MI_PIPELINE_CACHE", str(tmp_path))
    monkeypatch.setattr(U, "xatlas_unwrap", lambda *a, **k: None)
    s, method = U.unwrap(bedroom(0))
    assert method == "planar"
    assert s.uv.min() >= 0 and s.uv.max() <= 1
    # Charts do not overlap: rasterized texel count matches summed uv area within a few %.
    from mi_pipeline.atlas.rasterize import rasterize

    tri = s.uv[s.faces]
    uv_area = 0.5 * np.abs(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])).sum()
    covered = rasterize(s, 512).inside.mean()
    assert covered <= uv_area * 1.15 + 0.02
    # The second call reads the cache (xatlas is not asked again) and names the method that made it.
    monkeypatch.setattr(U, "xatlas_unwrap", lambda *a, **k: pytest.fail("the cached layout was recomputed"))
    monkeypatch.setattr(U, "planar_unwrap", lambda *a, **k: pytest.fail("the cached layout was recomputed"))
    s2, method2 = U.unwrap(bedroom(0))
    assert method2 == "planar" and np.array_equal(s2.uv, s.uv)


def test_xatlas_hang_is_contained(box_room):
    # A child that outlives its time limit is killed and reported as a failure.
    assert U.xatlas_unwrap(box_room.vertices, box_room.faces, timeout_s=0.001) is None


def test_xatlas_segfault_is_contained(box_room, monkeypatch, tmp_path):
    # A child that dies of SIGSEGV (as xatlas does on some meshes) leaves this process running.
    crash = tmp_path / "crash.sh"
    crash.write_text("#!/bin/sh\nkill -SEGV $$\n")
    crash.chmod(0o755)
    monkeypatch.setattr(U.sys, "executable", str(crash))
    assert U.xatlas_unwrap(box_room.vertices, box_room.faces) is None


def test_views_stage_deterministic(tmp_path):
    from mi_pipeline.io.scene_files import read_scene
    from mi_pipeline.io.views import read_gbuffers

    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        r = cli("views", "bathroom", "--out", str(out), "--res", "64", "48")
        assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in (a / "views").iterdir())
    assert names == ["00", "01", "02", "03", "04"]
    for n in names:
        for f in ("depth.exr", "normal.exr", "part.png", "contour.png", "uv.exr", "position.exr"):
            assert (a / "views" / n / f).read_bytes() == (b / "views" / n / f).read_bytes()
    g = read_gbuffers(a / "views" / "00")
    assert g.depth.shape == (48, 64) and g.mask.mean() > 0.5
    scene = read_scene(a / "scene")
    parts = json.loads((a / "scene" / "parts.json").read_text())["parts"]
    assert [p["name"] for p in parts] == scene.part_names and scene.uv is not None
    assert set(np.unique(g.part)) <= set(range(len(parts) + 1))


def test_scene_export_glb(tmp_path):
    import trimesh

    r = cli("scene", "export", "kitchen", str(tmp_path / "k.glb"))
    assert r.returncode == 0, r.stderr
    mesh = trimesh.load(tmp_path / "k.glb", force="mesh")
    assert len(mesh.faces) > 500
    with pytest.raises(SceneError):
        load(str(tmp_path / "nothing.glb"))


def test_stage_keys_ignore_the_working_directory(tmp_path, monkeypatch):
    from mi_pipeline.io.rundir import RunDir
    from mi_pipeline.render.views_stage import run_views

    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    run = tmp_path / "run"
    run_views("bathroom", run, ViewsConfig(res=(32, 24)), progress=False)
    key = RunDir(run).manifest()["stages"]["views"]["key"]
    (work / "unrelated.bin").write_bytes(b"x" * 1000)
    run_views("bathroom", run, ViewsConfig(res=(32, 24)), progress=False)
    assert RunDir(run).manifest()["stages"]["views"]["key"] == key


@pytest.mark.parametrize("poking", [False, True])
def test_a_one_object_room_shell_is_split_into_floor_walls_and_ceiling(tmp_path, poking):
    """A modelling tool's room: one scaled cube (faces outward) for the shell, another object inside;
    a rug poking 0.6 m out through a wall (which makes the scene's bounds larger than the room's)
    changes nothing."""
    import trimesh

    lines, offset = [], 1
    objects = [("Room", (0, 1.35, 0), (5, 2.7, 4)), ("Table", (0.5, 0.4, 0.3), (1.2, 0.8, 0.7))]
    for name, centre, size in objects + ([("Rug", (0, 0.01, 1.6), (2, 0.02, 2))] if poking else []):
        m = trimesh.creation.box(extents=size)
        m.apply_translation(centre)
        lines += [f"o {name}"] + ["v %.4f %.4f %.4f" % tuple(v) for v in m.vertices]
        lines += ["f %d %d %d" % tuple(f + offset) for f in m.faces]
        offset += len(m.vertices)
    (tmp_path / "room.obj").write_text("\n".join(lines) + "\n")
    scene = load(str(tmp_path / "room.obj"))
    rug = ["Rug"] if poking else []
    assert scene.part_names == ["Room_walls", "Table", *rug, "Room_floor", "Room_ceiling"]
    assert scene.part_categories == ["wall", "furniture", *["soft"] * len(rug), "floor", "ceiling"]
    centres = scene.vertices[scene.faces].mean(axis=1)
    floor, ceiling = scene.part_names.index("Room_floor"), scene.part_names.index("Room_ceiling")
    np.testing.assert_allclose(centres[scene.face_part == floor, 1], 0.0, atol=1e-6)
    np.testing.assert_allclose(centres[scene.face_part == ceiling, 1], 2.7, atol=1e-6)
    assert (scene.face_part == 0).sum() == 8 and (scene.face_part == 1).sum() == 12


@pytest.mark.parametrize("name", sorted(SCENES))
def test_up_axis_is_found_from_the_furniture(name):
    """Every shipped room as a Z-up file (its furniture resting on the lowest Z) is turned by
    'auto' with a note naming --views.up y, and left alone as the Y-up file it is; an explicit
    axis is kept, with a note naming the other one when the furniture says otherwise."""
    from dataclasses import replace

    from mi_pipeline.scene.conform import choose_up

    room = SCENES[name](0)
    # Y up (x, y, z) -> Z up (x, -z, y), the inverse of conform's Z-to-Y rotation.
    z_up = replace(room, vertices=room.vertices[:, [0, 2, 1]] * [1, -1, 1], normals=None)
    assert choose_up(room, "auto") == ("y", None)
    axis, note = choose_up(z_up, "auto")
    assert axis == "z" and "--views.up y" in note
    axis, note = choose_up(z_up, "y")
    assert axis == "y" and "--views.up z" in note
    assert choose_up(z_up, "z") == ("z", None) and choose_up(room, "y") == ("y", None)


def boxes_scene(boxes: list[tuple[str, str, tuple, tuple]]) -> "Scene":
    """A scene of axis-aligned boxes (name, category, (x0, y0, z0), (x1, y1, z1)), one part each."""
    from mi_pipeline.scene import primitives as P
    from mi_pipeline.scene.mesh import merge_parts

    return merge_parts([(name, cat, *P.box((np.add(lo, hi)) / 2, np.subtract(hi, lo))) for name, cat, lo, hi in boxes])


def test_up_axis_from_what_stands_on_what():
    """A Z-up bathroom whose vanity hangs on the wall: two parts stand on the floor, four stand on
    the vanity and on each other, and that is what turns it (the floor alone could not)."""
    from mi_pipeline.scene.conform import choose_up, resting_parts

    boxes = [
        ("Slab", "object", (0, 0, -0.1), (3, 3, 0)), ("Cabinet", "object", (0.2, 2.1, 0.1), (1.8, 2.6, 0.8)),
        ("Top", "object", (0.25, 2.15, 0.8), (1.75, 2.6, 0.84)), ("Basin", "object", (0.5, 2.2, 0.84), (0.9, 2.5, 0.98)),
        ("Tap", "object", (1.2, 2.5, 0.84), (1.23, 2.53, 1.06)), ("Bottle", "object", (0.6, 2.3, 0.98), (0.66, 2.36, 1.2)),
        ("WC", "object", (2.2, 1.0, 0), (2.6, 1.6, 0.4)), ("Mat", "object", (0.8, 1.2, 0), (1.4, 1.7, 0.01))]
    scene = boxes_scene(boxes)
    assert resting_parts(scene) == {"y": 1, "z": 6}
    axis, note = choose_up(scene, "auto")
    assert axis == "z" and note.startswith("6 parts rest on something along Z and 1 along Y")
    # With the vanity's contents gone, the floor alone leans Z without settling it: kept, and said so.
    bare = boxes_scene([b for b in boxes if b[0] not in ("Top", "Basin", "Tap", "Bottle")])
    axis, note = choose_up(bare, "auto")
    assert axis == "y" and note.startswith("2 parts rest on something along Z and 1 along Y: too close to call")


def test_up_axis_from_the_parts_named_floor_and_ceiling():
    """Three cabinets hung on one wall of a Z-up room start at its lowest Y, not its lowest Z: the
    furniture says Y up, and the slabs named Floor and Ceiling, which face Z, overrule it."""
    from dataclasses import replace

    from mi_pipeline.scene.conform import choose_up

    scene = boxes_scene([("Floor", "floor", (0, 0, -0.1), (4, 3, 0)), ("Ceiling", "ceiling", (0, 0, 2.5), (4, 3, 2.6))]
                        + [(f"Cabinet{i}", "object", (0.2 + i, 0, 0.4 + 0.3 * i), (0.8 + i, 0.4, 1.0 + 0.3 * i))
                           for i in range(3)])
    axis, note = choose_up(scene, "auto")
    assert axis == "z" and note.startswith("its parts named floor or ceiling face Z: taken as Z-up")
    axis, note = choose_up(scene, "y")
    assert axis == "y" and "--views.up z" in note
    unnamed = replace(scene, part_categories=["object"] * 5)
    assert choose_up(unnamed, "auto") == ("y", None)


def test_obj_and_gltf_name_parts_by_one_rule(tmp_path):
    """3ds Max names objects Box001 and puts the meaning on the material: an OBJ group and a glTF
    node are both named "<object>_<material>", the object alone when the material is a tool's
    default, and the category comes from the last part word of either."""
    import trimesh
    from trimesh.visual.material import PBRMaterial
    from trimesh.visual.texture import TextureVisuals

    objects = [("Box001", "Floor_Parquet"), ("Desk", "Wood"), ("Box002", "Material.001")]
    lines, gltf = [], trimesh.Scene()
    for i, (name, material) in enumerate(objects):
        lines += [f"g {name}", f"v {i} 0 0", f"v {i + 1} 0 0", f"v {i} 1 0", f"usemtl {material}", "f -3 -2 -1"]
        mesh = trimesh.Trimesh([[i, 0, 0], [i + 1, 0, 0], [i, 1, 0]], [[0, 1, 2]], process=False)
        mesh.visual = TextureVisuals(uv=np.zeros((3, 2)), material=PBRMaterial(name=material))
        gltf.add_geometry(mesh, node_name=name, geom_name=f"{name}_mesh")
    (tmp_path / "max.obj").write_text("\n".join(lines) + "\n")
    gltf.export(tmp_path / "max.glb")
    for path in ("max.obj", "max.glb"):
        scene = load(str(tmp_path / path), up="y")
        assert sorted(zip(scene.part_names, scene.part_categories)) == [
            ("Box001_Floor_Parquet", "floor"), ("Box002", "object"), ("Desk_Wood", "furniture")], path


def test_obj_objects_inside_groups_are_parts(tmp_path):
    """Rhino writes each object (``o``) inside its layer's group (``g``): the objects are the parts, named in
    their layer's context where their own name says nothing; a legacy exporter's groups within one object
    are the parts too (the finer of the two statements is the part, whichever it is)."""
    rhino = [("Desk top", "Furniture::Desk", "Oak"), ("Desk leg 1", "Furniture::Desk", "Steel"),
             ("object_3", "Architecture::Walls", "Default"), ("Floor lamp shade", "Lighting", "Linen"),
             ("Floor lamp pole", "Lighting", "Brass")]
    legacy = [("Chair", "Chair_Seat", "Leather"), ("Chair", "Chair_Leg", "Steel"), ("Sofa", "Sofa_Body", "Wool")]
    expected = {"rhino": [("Architecture__Walls_object_3", "wall"), ("Desk_leg_1_Steel", "furniture"),
                          ("Desk_top_Oak", "furniture"), ("Floor_lamp_pole_Brass", "object"),
                          ("Floor_lamp_shade_Linen", "object")],
                "legacy": [("Chair_Leg_Steel", "furniture"), ("Chair_Seat_Leather", "furniture"),
                           ("Sofa_Body_Wool", "soft")]}
    for label, objects in (("rhino", rhino), ("legacy", legacy)):
        lines = []
        for i, (obj, group, material) in enumerate(objects):
            lines += [f"o {obj}", f"g {group}", f"usemtl {material}", f"v {i} 0 0", f"v {i + 1} 0 0", f"v {i} 1 0",
                      "f -3 -2 -1"]
        (tmp_path / f"{label}.obj").write_text("\n".join(lines) + "\n")
        scene = load(str(tmp_path / f"{label}.obj"), up="y")
        assert sorted(zip(scene.part_names, scene.part_categories)) == expected[label], label


def test_a_chair_modelled_as_child_objects_is_a_chair(tmp_path):
    """Blender and Omniverse build a chair from child objects (an empty ``Chair`` holding ``Seat`` and
    ``Leg.001``): the parts take the nearest ancestor naming a kind of part, a piece of a thing (a shade)
    the nearest naming a whole thing, a named thing keeps its own name, and a tool's default material
    name (Omniverse's ``OmniPBR_01``) is left off."""
    import trimesh
    from trimesh.visual.material import PBRMaterial
    from trimesh.visual.texture import TextureVisuals

    from mi_pipeline.scene.mesh import object_in_context

    gltf = trimesh.Scene()
    gltf.graph.update(frame_to="Chair", frame_from=gltf.graph.base_frame)
    gltf.graph.update(frame_to="Group", frame_from="Chair")
    gltf.graph.update(frame_to="PendantLamp", frame_from=gltf.graph.base_frame)
    for i, (name, parent) in enumerate((("Seat", "Chair"), ("Leg.001", "Group"), ("Cushion", "Chair"), ("Cube", None),
                                        ("Shade", "PendantLamp"), ("Vase", "PendantLamp"))):
        mesh = trimesh.Trimesh([[i, 0, 0], [i + 1, 0, 0], [i, 1, 0]], [[0, 1, 2]], process=False)
        mesh.visual = TextureVisuals(uv=np.zeros((3, 2)), material=PBRMaterial(name="OmniPBR_01"))
        gltf.add_geometry(mesh, node_name=name, geom_name=f"{name}_mesh", parent_node_name=parent)
    gltf.export(tmp_path / "chair.glb")
    scene = load(str(tmp_path / "chair.glb"), up="y")
    # A piece of a thing is that thing's (the chair's cushion, the lamp's shade); a thing stands on its own.
    assert sorted(zip(scene.part_names, scene.part_categories)) == [
        ("Chair_Cushion", "soft"), ("Chair_Leg.001", "furniture"), ("Chair_Seat", "furniture"), ("Cube", "object"),
        ("PendantLamp_Shade", "object"), ("Vase", "object")]
    assert object_in_context("Sofa0", ["Sofa_grp", "Room"]) == "Sofa0"
    assert object_in_context("Cube_001", ["Arch_grp", "Room"]) == "Cube_001"
    assert object_in_context("Door", ["Drawer_3", "Kitchen_Cabinet", "Room"]) == "Kitchen_Cabinet_Door"
    assert object_in_context("Door", ["Room"]) == "Door"
    # A handle or a bed's pillow is made otherwise than what holds it: "an oak cabinet" does not reach it.
    assert object_in_context("Handle", ["Kitchen_Cabinet"]) == "Handle"
    assert object_in_context("Pillow_L", ["Bed"]) == "Pillow_L"


def test_gltf_scaled_and_mirrored_nodes_keep_normals_and_winding(tmp_path):
    """A node scaled along one axis keeps its shading normals perpendicular to its faces (they go through
    the inverse transpose), and a mirrored node (scale -1, as a modelling tool's mirror writes it) still
    winds its triangles counter-clockwise seen from outside, as glTF's determinant rule says."""
    import trimesh

    from mi_pipeline.scene import primitives as P

    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    wedge = trimesh.Trimesh(v, f, process=False)
    wedge.vertex_normals = np.repeat(wedge.face_normals[3:4], 4, axis=0)  # the slanted face's normal everywhere
    g = trimesh.Scene()
    g.add_geometry(wedge, node_name="Tall", geom_name="wedge", transform=np.diag([1.0, 3.0, 1.0, 1.0]))
    bv, bf, _ = P.box((2.0, 0.5, 0.0), (1.0, 1.0, 1.0))
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
    g.add_geometry(trimesh.Trimesh(bv, bf, process=False), node_name="Mirrored", geom_name="box", transform=mirror)
    g.export(tmp_path / "nodes.glb", include_normals=True)
    scene = load(str(tmp_path / "nodes.glb"), up="y", scale=1.0)
    a, b, c = (scene.vertices[scene.faces[:, k]].astype(np.float64) for k in range(3))
    signed = np.einsum("ij,ij->i", a, np.cross(b, c))
    for k, name in enumerate(scene.part_names):
        assert signed[scene.face_part == k].sum() > 0, name
    # The slanted face after the scale: its geometric normal is what the shading normals must be.
    tall = scene.part_names.index("Tall")
    slanted = scene.faces[scene.face_part == tall][-1]
    p = scene.vertices[slanted].astype(np.float64)
    face_n = np.cross(p[1] - p[0], p[2] - p[0])
    face_n /= np.linalg.norm(face_n)
    np.testing.assert_allclose(np.linalg.norm(scene.normals[slanted], axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(scene.normals[slanted], np.repeat(face_n[None], 3, axis=0), atol=1e-5)


def test_rooms_written_as_tools_export_them(tmp_path, caplog):
    """bench/tool_rooms.py's 3ds Max OBJ comes out in metres and Y up, and its Blender glb keeps
    its instanced furniture as one part per node and material (no trimesh primitive index),
    its default-named materials off the names, and its camera from under the rig."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("tool_rooms", Path(__file__).parents[1] / "bench" / "tool_rooms.py")
    tool_rooms = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool_rooms)
    lounge = load(str(tool_rooms.write_lounge(tmp_path)))
    np.testing.assert_allclose(lounge.bbox[1] - lounge.bbox[0], [6.24, 2.90, 4.74], atol=1e-4)
    assert dict(zip(lounge.part_names, lounge.part_categories))["Box001_Floor_Parquet"] == "floor"
    cafe = load(str(tool_rooms.write_cafe(tmp_path)))
    names = set(cafe.part_names)
    assert {f"Table{s}_{m}" for s in ("", ".001", ".002", ".003") for m in ("Oak", "Metal_Black")} <= names
    assert {"Counter_Marble", "Counter_Wood_Dark", "Walls", "Chair.007"} <= names and len(names) == 24
    assert len(cafe.cameras) == 1 and cafe.cameras[0].width == 768
    # SketchUp: inches as its header says (a 16 x 12 ft room, not the 1.9 m one a centimetre
    # guess gives), default colour names on the shell categorized by shape.
    den_file = tool_rooms.write_den(tmp_path)
    with caplog.at_level("WARNING", logger="mi_pipeline"):
        den = load(str(den_file))
    assert "the file states its units are inches: scaled by 0.0254" in caplog.text
    np.testing.assert_allclose(den.bbox[1] - den.bbox[0], [16 * 0.3048, 102 * 0.0254, 12 * 0.3048], atol=1e-4)
    cats = dict(zip(den.part_names, den.part_categories))
    assert cats["Mesh1_Model_Color_A06"] == "wall" and cats["Mesh1_Model"] == "ceiling"
    assert cats["Mesh1_Model_Wood_Floor_Dark"] == "floor" and cats["Lamp_1_Metal_Brass"] == "object"
    np.testing.assert_allclose(load(str(den_file), scale=1.0).bbox[1].max(), 192.0)
    # Omniverse-style USD: Z up in centimetres, three instanced stools, left-handed boxes wound outward.
    pytest.importorskip("pxr")
    diner = load(str(tool_rooms.write_diner(tmp_path)))
    np.testing.assert_allclose(diner.bbox[1] - diner.bbox[0], [6.24, 2.90, 4.74], atol=1e-4)
    assert sum(n.startswith("Stool_Seat") for n in diner.part_names) == 3 and len(diner.cameras) == 1
    for name in ("BaseCabinet_00", "BaseCabinet_01", "Ceiling"):
        faces = diner.faces[diner.face_part == diner.part_names.index(name)]
        tri = diner.vertices[faces]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        outward = tri.mean(axis=1) - diner.vertices[np.unique(faces)].mean(axis=0)
        assert np.all(np.sum(normal * outward, axis=1) > 0), name


def test_a_sketchup_collada_room(tmp_path, caplog):
    """bench/tool_rooms.py's SketchUp COLLADA: inches and Z up as its asset says, every face's edge lines
    dropped, the components named as the user named them (not SketchUp's ids), nested and mirrored
    instances placed and wound outward."""
    import importlib.util

    pytest.importorskip("assimp_py")
    spec = importlib.util.spec_from_file_location("tool_rooms", Path(__file__).parents[1] / "bench" / "tool_rooms.py")
    tool_rooms = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool_rooms)
    kids = load(str(tool_rooms.write_kids(tmp_path)))
    # A 14 x 11 ft room, 8 ft high.
    np.testing.assert_allclose(kids.bbox[1] - kids.bbox[0], [14 * 0.3048, 8 * 0.3048, 11 * 0.3048], atol=1e-4)
    assert {"Bed_Fabric_Blue", "Desk_Lamp_Metal_Chrome", "Chair_Plastic_Red", "Chair_Plastic_Red_2",
            "Bookshelf_Books_Mixed"} <= set(kids.part_names)
    legs = [n for n in kids.part_names if n.startswith("Chair_Leg_Metal_Aluminum_Anodized")]
    assert len(legs) == 8
    cats = dict(zip(kids.part_names, kids.part_categories))
    assert cats["SketchUp_Wood_Floor_Light"] == "floor" and cats["SketchUp"] == "ceiling"
    # The second chair is a mirrored copy: its legs (the last four) still face out, standing on the floor.
    for name in legs[4:]:
        faces = kids.faces[kids.face_part == kids.part_names.index(name)]
        tri = kids.vertices[faces]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        outward = tri.mean(axis=1) - kids.vertices[np.unique(faces)].mean(axis=0)
        assert np.all(np.sum(normal * outward, axis=1) > 0), name
        assert abs(kids.vertices[np.unique(faces)][:, 1].min() - kids.bbox[0][1]) < 1e-4
    # Zipped as Google Earth's .kmz (doc.kml links the model) it is the same room.
    import zipfile

    with zipfile.ZipFile(tmp_path / "kids.kmz", "w") as z:
        z.writestr("doc.kml", "<kml><Placemark><Model><Link><href>models/kids.dae</href></Link></Model></Placemark></kml>")
        z.write(tmp_path / "kids.dae", "models/kids.dae")
        z.write(tmp_path / "kids.dae", "models/backup/old.dae")
    kmz = load(str(tmp_path / "kids.kmz"))
    assert kmz.part_names == kids.part_names and np.array_equal(kmz.vertices, kids.vertices)
    with zipfile.ZipFile(tmp_path / "two.zae", "w") as z:
        z.write(tmp_path / "kids.dae", "a.dae")
        z.write(tmp_path / "kids.dae", "b.dae")
    with pytest.raises(SceneError, match=r"two\.zae: the archive holds 2 \.dae files and no manifest naming one"):
        load(str(tmp_path / "two.zae"))
    (tmp_path / "broken.dae").write_text("<COLLADA><asset>")
    with pytest.raises(SceneError, match=r"broken\.dae: cannot read \.dae file"):
        load(str(tmp_path / "broken.dae"))


def test_shell_categories_by_shape():
    """Unnamed parts of a room-sized scene: a vertical part along the bounds spanning the
    height is a wall, a horizontal one covering the bottom a floor; a box in the middle stays
    an object, and nothing moves in a scene smaller than a room (a table's top is no ceiling)."""
    from mi_pipeline.scene.conform import shell_categories
    from mi_pipeline.scene.mesh import Scene

    def quad(corners):
        return np.array(corners, float), np.array([[0, 1, 2], [0, 2, 3]])

    def scene(size):
        pieces = [quad([[0, 0, 0], [size, 0, 0], [size, 0, size], [0, 0, size]]),  # floor
                  quad([[0, 0, 0], [0, size, 0], [0, size, size], [0, 0, size]]),  # wall at x = 0
                  quad([[0.4 * size, 0.3 * size, 0.5 * size], [0.6 * size, 0.3 * size, 0.5 * size],
                        [0.6 * size, 0.5 * size, 0.5 * size], [0.4 * size, 0.5 * size, 0.5 * size]])]
        v = np.concatenate([p[0] for p in pieces])
        f = np.concatenate([p[1] + 4 * i for i, p in enumerate(pieces)])
        return Scene(v, f, np.repeat(np.arange(3), 2), ["Color_A06", "FrontColor", "Mesh3"], ["object"] * 3)

    room, note = shell_categories(scene(3.0))
    assert room.part_categories == ["floor", "wall", "object"] and "Color_A06 as floor" in note
    table = scene(1.0)
    assert shell_categories(table) == (table, None)
