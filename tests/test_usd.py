"""USD stages as Apple RoomPlan and DCC tools write them: Z up in centimetres, polygons, subsets, cameras."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mi_pipeline import cli
from mi_pipeline.io.cameras import read_cameras_file
from mi_pipeline.scene.loaders import load
from mi_pipeline.scene.mesh import SceneError

pxr = pytest.importorskip("pxr")


def box_mesh(stage, path: str, size: tuple[float, float, float], corner: tuple[float, float, float]):
    """A box of quads (cm) from ``corner``, with vertex-interpolated st."""
    from pxr import UsdGeom

    x, y, z = (np.array([0.0, s]) for s in size)
    pts = np.array([(a, b, c) for a in x for b in y for c in z]) + corner
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([tuple(p) for p in pts])
    mesh.CreateFaceVertexCountsAttr([4] * 6)
    mesh.CreateFaceVertexIndicesAttr([i for q in quads for i in q])
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", pxr.Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
    st.Set([(p[0] / 600.0, p[1] / 600.0) for p in pts])
    return mesh


def write_room(path: Path) -> Path:
    """A RoomPlan-like room: Z up, centimetres, a polygon floor with face-varying st, a sofa, a table with two
    material subsets, a camera, an invisible and a guide mesh (both to be left out)."""
    from pxr import Gf, Usd, UsdGeom, UsdShade

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    UsdGeom.Xform.Define(stage, "/Room")
    # RoomPlan's layout: an element's mesh, named for it, alone under its category's group.
    UsdGeom.Xform.Define(stage, "/Room/Floor_grp")
    floor = UsdGeom.Mesh.Define(stage, "/Room/Floor_grp/Floor0")
    floor.CreatePointsAttr([(0, 0, 0), (500, 0, 0), (500, 400, 0), (250, 450, 0), (0, 400, 0)])
    floor.CreateFaceVertexCountsAttr([5])
    floor.CreateFaceVertexIndicesAttr([0, 1, 2, 3, 4])
    st = UsdGeom.PrimvarsAPI(floor).CreatePrimvar("st", pxr.Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
    st.Set([(0, 0), (1, 0), (1, 0.8), (0.5, 1), (0, 0.8)])
    # Blender's layout: the object is a transform, its only child the mesh data with the tool's name.
    UsdGeom.Xform.Define(stage, "/Room/Sofa0")
    box_mesh(stage, "/Room/Sofa0/Cube_001", (200, 90, 80), (50, 300, 0))
    table = box_mesh(stage, "/Room/Table0", (120, 80, 75), (300, 100, 0))
    for name, faces in (("Wood", [1]), ("Steel", [0, 2, 3, 4, 5])):
        material = UsdShade.Material.Define(stage, f"/Looks/{name}")
        subset = UsdGeom.Subset.CreateGeomSubset(table, name, UsdGeom.Tokens.face, faces, "materialBind")
        UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(material)
    UsdGeom.Imageable(box_mesh(stage, "/Room/Hidden", (10, 10, 10), (0, 0, 0))).MakeInvisible()
    UsdGeom.Imageable(box_mesh(stage, "/Room/Guide", (10, 10, 10), (0, 0, 0))).CreatePurposeAttr(UsdGeom.Tokens.guide)
    cam = UsdGeom.Camera.Define(stage, "/Room/Camera")
    cam.CreateFocalLengthAttr(20.0)
    cam.CreateHorizontalApertureAttr(36.0)
    cam.CreateVerticalApertureAttr(24.0)
    # Row-vector matrix: local X -> world X, local Y (up) -> world Z, local Z -> world -Y (it looks along +Y).
    cam.AddTransformOp().Set(Gf.Matrix4d((1, 0, 0, 0), (0, 0, 1, 0), (0, -1, 0, 0), (250, -300, 160, 1)))
    stage.GetRootLayer().Save()
    return path


def test_roomplan_like_stage_loads_upright_in_meters(tmp_path):
    scene = load(str(write_room(tmp_path / "Room.usda")))
    assert scene.part_names == ["Floor0", "Sofa0", "Table0_Wood", "Table0_Steel"]
    assert scene.part_categories[:2] == ["floor", "soft"]
    lo, hi = scene.bbox
    # Z up in centimetres -> Y up in meters: (x, y, z) cm -> (x, z, -y) / 100 m.
    np.testing.assert_allclose(lo, [0.0, 0.0, -4.5], atol=1e-5)
    np.testing.assert_allclose(hi, [5.0, 0.8, 0.0], atol=1e-5)
    faces_per_part = np.bincount(scene.face_part, minlength=4)
    # The pentagon fans into 3 triangles; the table's top quad is Wood, its 5 other quads Steel, each subset with
    # only its own corners (the top's 4, all 8 for the sides).
    assert faces_per_part.tolist() == [3, 12, 2, 10]
    assert [len(np.unique(scene.faces[scene.face_part == k])) for k in (2, 3)] == [4, 8]
    assert len(scene.vertices) == 5 + 8 + 4 + 8
    # The floor's face-varying st: the corner at (500, 400) cm has st (1, 0.8), v = 1 - t in the project.
    at = np.flatnonzero(np.all(np.abs(scene.vertices - [5.0, 0.0, -4.0]) < 1e-5, axis=1))
    floor_vertices = np.unique(scene.faces[scene.face_part == 0])
    corner = np.intersect1d(at, floor_vertices)
    np.testing.assert_allclose(scene.uv[corner], [[1.0, 0.2]], atol=1e-6)
    (cam,) = scene.cameras
    np.testing.assert_allclose(cam.origin, [2.5, 1.6, 3.0], atol=1e-6)
    np.testing.assert_allclose(cam.forward, [0.0, 0.0, -1.0], atol=1e-6)
    np.testing.assert_allclose(cam.up, [0.0, 1.0, 0.0], atol=1e-6)
    assert cam.width / cam.height == pytest.approx(1.5, abs=0.01)
    assert cam.fov_x_deg == pytest.approx(np.degrees(2 * np.arctan(18.0 / 20.0)), abs=0.2)


def test_views_of_a_usd_room_and_a_bad_stage(tmp_path, capsys):
    room = write_room(tmp_path / "Room.usda")
    assert cli.main(["views", str(room), "--out", str(tmp_path / "run"), "--res", "32", "32"]) == 0
    # The stage's camera is the run's first view, in meters and Y up.
    first = read_cameras_file(tmp_path / "run" / "cameras.json")[0]
    np.testing.assert_allclose(first.origin, [2.5, 1.6, 3.0], atol=1e-5)
    np.testing.assert_allclose(first.forward, [0.0, 0.0, -1.0], atol=1e-5)
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\ndef Mesh \"Floor\" {\n")
    with pytest.raises(SceneError, match=r"bad\.usda: cannot read \.usda file"):
        load(str(bad))
    capsys.readouterr()
    assert cli.main(["views", str(bad), "--out", str(tmp_path / "run2")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.usda" in err[0] and not (tmp_path / "run2" / "views").exists()


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The volume a closed triangle mesh encloses, positive when its faces wind counter-clockwise seen from outside."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def test_point_instancer_animation_and_winding(tmp_path):
    """Houdini / Omniverse scatter chairs with a PointInstancer; an animated export is read at its first
    frame; a left-handed mesh and a mirrored one still face outwards."""
    from pxr import Gf, Usd, UsdGeom, Vt

    from mi_pipeline.scene.usd import load_usd

    path = tmp_path / "Scatter.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    # A 1-m box is 100 units: the stage says nothing of units, so the loader's frame is the file's.
    scatter = UsdGeom.PointInstancer.Define(stage, "/World/Scatter")
    UsdGeom.Xform.Define(stage, "/World/Scatter/Protos")
    chair = UsdGeom.Xform.Define(stage, "/World/Scatter/Protos/Chair")
    chair.AddTranslateOp().Set(Gf.Vec3d(0, 10, 0))  # the prototype root's own transform comes first
    box_mesh(stage, "/World/Scatter/Protos/Chair/Seat", (40, 40, 40), (0, 0, 0))
    scatter.CreatePrototypesRel().SetTargets([chair.GetPath()])
    scatter.CreateProtoIndicesAttr([0, 0, 0])
    scatter.CreatePositionsAttr(Vt.Vec3fArray([(100, 0, 0), (200, 0, 0), (300, 0, 0)]))
    scatter.CreateOrientationsAttr(Vt.QuathArray([Gf.Quath(1, 0, 0, 0)] * 3))
    scatter.DeactivateId(2)
    floor = box_mesh(stage, "/World/Floor", (500, 1, 500), (0, -1, 0))
    move = UsdGeom.Xformable(floor).AddTranslateOp()
    move.Set(Gf.Vec3d(-50, 0, 0), 1.0)
    move.Set(Gf.Vec3d(900, 0, 0), 24.0)
    left = box_mesh(stage, "/World/Left", (10, 10, 10), (0, 100, 0))
    left.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)
    left.CreateFaceVertexIndicesAttr([i for q in [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2),
                                                   (1, 3, 7, 5)] for i in q])
    mirrored = box_mesh(stage, "/World/Mirror", (10, 10, 10), (0, 100, 0))
    UsdGeom.Xformable(mirrored).AddScaleOp().Set(Gf.Vec3f(-1, 1, 1))
    stage.GetRootLayer().Save()

    scene, cameras, up, meters = load_usd(path)
    assert (up, meters, cameras) == ("y", None, [])
    names = scene.part_names
    # Two active instances of the chair (the third is deactivated), none at the prototype's own place.
    assert sorted(n for n in names if n.startswith("Chair")) == ["Chair", "Chair_2"]
    for k, x0 in enumerate((100, 200)):
        v = scene.vertices[np.unique(scene.faces[scene.face_part == names.index(["Chair", "Chair_2"][k])])]
        np.testing.assert_allclose(v.min(axis=0), [x0, 10, 0], atol=1e-4)
        np.testing.assert_allclose(v.max(axis=0), [x0 + 40, 50, 40], atol=1e-4)
    # The floor stands where its first time sample puts it.
    floor_v = scene.vertices[np.unique(scene.faces[scene.face_part == names.index("Floor")])]
    assert floor_v[:, 0].min() == pytest.approx(-50.0)
    for name in names:
        faces = scene.faces[scene.face_part == names.index(name)]
        assert signed_volume(scene.vertices, faces) > 0, name
