"""Parts come from each format's own structure: OBJ objects/groups/materials, glTF nodes, PLY labels, Mitsuba ids."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mi_pipeline.io.ply import write_ply
from mi_pipeline.scene import primitives as P
from mi_pipeline.scene.loaders import load
from mi_pipeline.scene.mesh import SceneError

NAMES = ["floor", "bed", "lamp"]


def boxes() -> list[tuple[np.ndarray, np.ndarray]]:
    """Three boxes (vertices, faces), one per name in NAMES."""
    return [P.box((2.0 * i, 0.5, 0.0), (1.0, 1.0, 1.0))[:2] for i in range(len(NAMES))]


def obj_text(tag: str) -> str:
    """An OBJ with one ``tag`` (o or g) statement per box, quads for faces and texture coordinates."""
    lines, base = [], 0
    for name, (v, f) in zip(NAMES, boxes()):
        lines.append(f"{tag} {name}")
        lines += [f"v {x} {y} {z}" for x, y, z in v]
        lines += [f"vt {k % 2} {k // 2 % 2}" for k in range(len(v))]
        # P.box gives two triangles per quad (k, k+1, k+2), (k, k+2, k+3): write the quads.
        for a, b, c in f[::2] + base + 1:
            lines.append(f"f {a}/{a} {b}/{b} {c}/{c} {c + 1}/{c + 1}")
        base += len(v)
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("tag", ["o", "g"])
def test_obj_objects_and_groups(mi, tmp_path, tag):
    path = tmp_path / f"room_{tag}.obj"
    path.write_text(obj_text(tag))
    s = load(str(path))
    assert s.part_names == NAMES and len(s.faces) == 36
    assert s.part_categories == ["floor", "soft", "object"]
    # Each part holds its own box's 12 triangles.
    for k in range(len(NAMES)):
        x = s.vertices[s.faces[s.face_part == k]][..., 0]
        assert (s.face_part == k).sum() == 12 and np.allclose(x.mean(), 2.0 * k)


def test_obj_materials_within_one_group(mi, tmp_path):
    text = "g room\nv 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\nusemtl oak\nf 1 2 3\nusemtl plaster\nf 1 3 4\n"
    (tmp_path / "m.obj").write_text(text)
    assert load(str(tmp_path / "m.obj")).part_names == ["oak", "plaster"]


def test_obj_bad_line_is_one_error(tmp_path):
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 9\n")
    with pytest.raises(SceneError, match="does not exist"):
        load(str(tmp_path / "bad.obj"))


def _ply(path, with_table: bool) -> None:
    vs, fs, parts, base = [], [], [], 0
    for k, (v, f) in enumerate(boxes()):
        vs.append(v)
        fs.append(f + base)
        parts.append(np.full(len(f), k))
        base += len(v)
    v = np.concatenate(vs)
    write_ply(path, v, np.concatenate(fs), np.zeros((len(v), 2)), None, np.concatenate(parts))
    if with_table:
        path.with_name("parts.json").write_text(json.dumps({"parts": [{"id": i + 1, "name": n} for i, n in enumerate(NAMES)]}))


@pytest.mark.parametrize("with_table", [True, False])
def test_ply_face_labels(mi, tmp_path, with_table):
    _ply(tmp_path / "mesh.ply", with_table)
    s = load(str(tmp_path / "mesh.ply"))
    assert s.part_names == (NAMES if with_table else ["part_0", "part_1", "part_2"])
    assert np.bincount(s.face_part).tolist() == [12, 12, 12]


def test_gltf_nodes(mi, tmp_path):
    import trimesh

    scene = trimesh.Scene()
    for name, (v, f) in zip(NAMES, boxes()):
        scene.add_geometry(trimesh.Trimesh(v, f, process=False), node_name=name, geom_name=f"{name}_mesh")
    scene.export(tmp_path / "room.glb")
    s = load(str(tmp_path / "room.glb"))
    assert sorted(s.part_names) == sorted(NAMES) and len(s.faces) == 36


def test_mitsuba_shape_ids(mi, tmp_path):
    shapes = []
    for name, (v, f) in zip(NAMES, boxes()):
        write_ply(tmp_path / f"{name}.ply", v, f, np.zeros((len(v), 2)))
        shapes.append(f'<shape type="ply" id="{name}"><string name="filename" value="{name}.ply"/></shape>')
    (tmp_path / "scene.xml").write_text(f'<scene version="3.0.0">{"".join(shapes)}</scene>')
    s = load(str(tmp_path / "scene.xml"))
    assert s.part_names == sorted(NAMES) and len(s.faces) == 36


def test_obj_normals_are_kept(mi, tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 1 0 1\nvn 0 2 0\nvn 0 1 0\nf 1//1 2//1 3//2\n"
    (tmp_path / "n.obj").write_text(text)
    s = load(str(tmp_path / "n.obj"))
    np.testing.assert_allclose(s.normals, [[0.0, 1.0, 0.0]] * 3)
    # A face without normals: the mesh is flat shaded.
    (tmp_path / "m.obj").write_text(text + "v 0 0 1\nf 1 3 4\n")
    assert load(str(tmp_path / "m.obj")).normals is None


def test_part_sums_add_each_channel_over_each_part():
    """Three pixels of part 0, one of part 2, none of part 1: the sums by hand, and zero rows for absent parts."""
    from mi_pipeline.scene.parts import part_sums

    values = np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0], [4.0, 40.0]])
    sums = part_sums(values, np.array([0, 0, 2, 0]), 4)
    np.testing.assert_array_equal(sums, [[7.0, 70.0], [0.0, 0.0], [3.0, 30.0], [0.0, 0.0]])
