"""FBX files as 3ds Max and Maya write them: centimetres, objects built of child objects, pivots, mirrored copies."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mi_pipeline import cli
from mi_pipeline.scene.loaders import load
from mi_pipeline.scene.mesh import SceneError

pytest.importorskip("assimp_py")
ASSIMP = Path("/usr/share/assimp/models/FBX")
needs_models = pytest.mark.skipif(not ASSIMP.is_dir(), reason="Debian's assimp-testmodels is not installed")
needs_exporter = pytest.mark.skipif(shutil.which("assimp") is None, reason="Debian's assimp-utils is not installed")


def part_volumes(scene) -> dict[str, float]:
    """Per part, the volume its triangles enclose: positive when they wind counter-clockwise seen from outside."""
    a, b, c = (scene.vertices[scene.faces[:, k]].astype(np.float64) for k in range(3))
    signed = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    return {name: float(signed[scene.face_part == k].sum()) for k, name in enumerate(scene.part_names)}


def write_room(folder: Path) -> Path:
    """A 6 x 2.8 x 5 m room in centimetres as 3ds Max lays it out: the shell under a ``Room`` group, two chairs
    built of child objects (the second a mirrored copy, scale -1 along x), a table whose legs are its child;
    written as a glb, then as FBX by Assimp's exporter (ASCII: its binary writer's files do not read back)."""
    import trimesh
    from trimesh.visual.material import PBRMaterial
    from trimesh.visual.texture import TextureVisuals

    from mi_pipeline.scene import primitives as P

    def mesh(center, size, material):
        v, f, _ = P.box(center, size)
        m = trimesh.Trimesh(v, f, process=False)
        m.visual = TextureVisuals(uv=(v[:, [0, 2]] + 300.0) / 600.0, material=PBRMaterial(name=material))
        return m

    g = trimesh.Scene()
    base = g.graph.base_frame
    g.graph.update(frame_to="Room", frame_from=base)
    for name, c, s, mat in [("Floor", (0, -5, 0), (600, 10, 500), "Parquet"), ("Wall_N", (0, 140, -255), (600, 280, 10), "Paint"),
                            ("Wall_S", (0, 140, 255), (600, 280, 10), "Paint"), ("Wall_E", (305, 140, 0), (10, 280, 500), "Paint"),
                            ("Wall_W", (-305, 140, 0), (10, 280, 500), "Paint"), ("Ceiling", (0, 285, 0), (600, 10, 500), "Paint")]:
        g.add_geometry(mesh(c, s, mat), node_name=name, geom_name=name, parent_node_name="Room")
    for chair, x, sx in (("Chair_01", -100.0, 1.0), ("Chair_02", 100.0, -1.0)):
        tf = np.diag([sx, 1.0, 1.0, 1.0])
        tf[0, 3] = x
        g.graph.update(frame_to=chair, frame_from=base, matrix=tf)
        for piece, c, s in (("Seat", (0, 46, 0), (44, 4, 44)), ("Back", (10, 70, 20), (44, 44, 4))):
            g.add_geometry(mesh(c, s, "Steel_Black"), node_name=piece if chair == "Chair_01" else f"{piece}.001",
                           geom_name=f"{chair}_{piece}", parent_node_name=chair)
    g.add_geometry(mesh((0, 73, -100), (120, 4, 80), "Oak"), node_name="Table", geom_name="Table_top")
    g.add_geometry(mesh((0, 36, -100), (100, 72, 60), "Steel"), node_name="Legs", geom_name="Table_legs",
                   parent_node_name="Table")
    g.export(folder / "room.glb")
    subprocess.run(["assimp", "export", str(folder / "room.glb"), str(folder / "Room.fbx"), "-ffbxa"], check=True,
                   capture_output=True)
    return folder / "Room.fbx"


@needs_exporter
def test_a_3ds_max_room_loads_in_meters_with_its_objects_named(tmp_path):
    scene = load(str(write_room(tmp_path)))
    assert sorted(zip(scene.part_names, scene.part_categories)) == sorted([
        ("Floor_Parquet", "floor"), ("Wall_N_Paint", "wall"), ("Wall_S_Paint", "wall"), ("Wall_E_Paint", "wall"),
        ("Wall_W_Paint", "wall"), ("Ceiling_Paint", "ceiling"), ("Chair_01_Seat_Steel_Black", "furniture"),
        ("Chair_01_Back_Steel_Black", "furniture"), ("Chair_02_Seat.001_Steel_Black", "furniture"),
        ("Chair_02_Back.001_Steel_Black", "furniture"), ("Table_Oak", "furniture"), ("Table_Legs_Steel", "furniture")])
    # Hundreds of units across: centimetres, scaled to meters.
    lo, hi = scene.bbox
    np.testing.assert_allclose(lo, [-3.1, -0.1, -2.6], atol=1e-5)
    np.testing.assert_allclose(hi, [3.1, 2.9, 2.6], atol=1e-5)
    # The mirrored chair stands at +1 m with its back on the far side of x, and every part faces out.
    volumes = part_volumes(scene)
    assert all(v > 0 for v in volumes.values()), volumes
    back_part = scene.part_names.index("Chair_02_Back.001_Steel_Black")
    back = scene.vertices[np.unique(scene.faces[scene.face_part == back_part])]
    np.testing.assert_allclose([back[:, 0].min(), back[:, 0].max()], [0.68, 1.12], atol=1e-5)
    # The UVs come through: u = (x + 300 cm) / 600 cm on the floor.
    floor = np.unique(scene.faces[scene.face_part == scene.part_names.index("Floor_Parquet")])
    np.testing.assert_allclose(scene.uv[floor, 0], (scene.vertices[floor, 0] + 3.0) / 6.0, atol=1e-5)


@needs_exporter
def test_views_of_an_fbx_room_and_a_bad_file(tmp_path, capsys):
    room = write_room(tmp_path)
    assert cli.main(["views", str(room), "--out", str(tmp_path / "run"), "--res", "32", "32"]) == 0
    assert (tmp_path / "run" / "views" / "00" / "depth.exr").is_file()
    bad = tmp_path / "bad.fbx"
    bad.write_bytes(b"Kaydara FBX Binary  \x00" + bytes(200))
    with pytest.raises(SceneError, match=r"bad\.fbx: cannot read \.fbx file"):
        load(str(bad))
    capsys.readouterr()
    assert cli.main(["views", str(bad), "--out", str(tmp_path / "run2")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].count("bad.fbx") == 1 and not (tmp_path / "run2" / "views").exists()


@needs_models
def test_third_party_fbx_pivots_mirroring_and_3ds_max():
    """Files from Assimp's test set: FBX pivots (Assimp's helper nodes stay out of the names), a mirrored
    cube facing out, and a 3ds Max box whose one material names the file's one part."""
    pivots = load(str(ASSIMP / "cubes_with_mirroring_and_pivot.fbx"), up="y", scale=1.0)
    assert pivots.part_names == ["Cube2_Mat_Green", "Cube1_Mat_Green", "Cube3_Mat_Red", "Cube1_Mat_Red"]
    assert all(v > 0 for v in part_volumes(pivots).values())
    box = load(str(ASSIMP / "maxPbrMaterial_metalRough.fbx"))
    assert box.part_names == ["PBR_Material"] and len(box.faces) == 12
