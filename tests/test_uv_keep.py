"""A scene file's own UVs: checked by chart coverage, kept, repacked per part, or replaced."""

from __future__ import annotations

import numpy as np
import pytest

from mi_pipeline.scene import primitives as P
from mi_pipeline.scene.mesh import merge_parts
from mi_pipeline.scene.unwrap import planar_unwrap, unwrap
from mi_pipeline.scene.uvlayout import coverage_counts, layout_problem

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
TWO = np.array([[0, 1, 2], [0, 2, 3]])


class TestCoverage:
    def test_unit_square_is_covered_once(self):
        c = coverage_counts(SQUARE, TWO, 64)
        assert c.shape == (64, 64) and (c == 1).all()

    def test_duplicate_faces_cover_twice(self):
        c = coverage_counts(SQUARE, np.concatenate([TWO, TWO[:, ::-1]]), 32)
        assert (c == 2).all()

    def test_half_triangle(self):
        c = coverage_counts(SQUARE, TWO[:1], 100)
        assert abs(c.mean() - 0.5) < 0.02 and c.max() == 1


def test_per_face_box_uvs_overlap_by_their_area():
    """Every face of a box on the whole [0, 1]² (Blender's default cube UVs, per face): refused by
    the UV area alone, and the raster agrees that the charts overlap."""
    uv = np.tile(SQUARE, (6, 1))
    faces = np.concatenate([TWO + 4 * k for k in range(6)])
    problem = layout_problem(uv, faces, np.ones(len(faces)))
    assert problem.startswith("charts overlap") and "6.0x" in problem
    counts = coverage_counts(uv, faces, 32)
    assert (counts == 6).all()


def room_with_uv():
    """The test room's parts (walls, a table) with a valid whole-scene layout from the planar unwrap."""
    pieces = [("walls", "wall", *P.box((0.0, 1.35, 0.0), (5.0, 2.7, 4.0))), ("table", "furniture", *P.box((1.0, 0.4, 0.5), (1.0, 0.8, 0.7)))]
    s = merge_parts(pieces, name="uvroom")
    vmap, faces, uv = planar_unwrap(s)
    return s.with_uv(s.vertices[vmap], faces, uv, vmap)


def test_valid_layout_is_kept():
    s = room_with_uv()
    assert layout_problem(s.uv, s.faces, s.face_areas()) is None
    kept, method = unwrap(s, use_cache=False)
    assert method == "file" and np.array_equal(kept.uv, s.uv)


def test_xatlas_choice_replaces_it(tmp_path, monkeypatch):
    monkeypatch.setenv("MI_PIPELINE_CACHE", str(tmp_path))
    s = room_with_uv()
    _, method = unwrap(s, uv="xatlas")
    assert method in ("xatlas", "planar")
    with pytest.raises(ValueError, match="unknown uv choice"):
        unwrap(s, uv="magic")


def test_per_part_layouts_are_repacked():
    # Every part gets its own layout filling [0, 1]² (one material per object): they overlap.
    s = room_with_uv()
    uv = s.uv.copy()
    for p in range(len(s.part_names)):
        verts = np.unique(s.faces[s.face_part == p])
        t = uv[verts]
        uv[verts] = (t - t.min(axis=0)) / (t.max(axis=0) - t.min(axis=0)).max()
    s.uv = uv
    assert "overlap" in layout_problem(s.uv, s.faces, s.face_areas())
    packed, method = unwrap(s, use_cache=False)
    assert method == "file-repacked"
    assert layout_problem(packed.uv, packed.faces, packed.face_areas()) is None
    # Each part's charts keep their shape: the new uv is a uniform scale plus offset of the old one.
    for p in range(len(s.part_names)):
        old = s.uv[s.faces[s.face_part == p]].reshape(-1, 2)
        new = packed.uv[packed.faces[packed.face_part == p]].reshape(-1, 2)
        d_old, d_new = old - old.mean(axis=0), new - new.mean(axis=0)
        k = np.linalg.norm(d_new) / np.linalg.norm(d_old)
        np.testing.assert_allclose(d_new, k * d_old, atol=1e-5)


def test_tiled_uvs_are_not_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("MI_PIPELINE_CACHE", str(tmp_path))
    s = room_with_uv()
    s.uv = s.uv * 3.0
    out, method = unwrap(s)
    assert "file UVs not used: they leave [0, 1]" in method and out.uv.max() <= 1.0


def test_glb_uvs_survive_to_the_export(mi, tmp_path):
    import trimesh

    from mi_pipeline.atlas.stage import run_bake
    from mi_pipeline.configs import BakeConfig, GenerateConfig, PredictConfig, ViewsConfig
    from mi_pipeline.export.stage import run_export
    from mi_pipeline.generate.stage import run_generate
    from mi_pipeline.render.views_stage import run_views
    from mi_pipeline.svbrdf.stage import run_predict

    s = room_with_uv()
    # trimesh's uv has v up; the project's v = 0 is the top row.
    visual = trimesh.visual.TextureVisuals(uv=np.column_stack([s.uv[:, 0], 1.0 - s.uv[:, 1]]))
    trimesh.Trimesh(s.vertices, s.faces, visual=visual, process=False).export(tmp_path / "room.glb")
    run = run_views(str(tmp_path / "room.glb"), tmp_path / "run", ViewsConfig(res=(48, 48)), progress=False)
    assert run.manifest()["stages"]["views"]["uv_method"] == "file"
    run_generate(run.root, GenerateConfig(prompt="plaster walls", spp=2), progress=False)
    run_predict(run.root, PredictConfig(predictor="oracle"), progress=False)
    run_bake(run.root, BakeConfig(size=128))
    run_export(run.root)
    out = trimesh.load(run.root / "export" / "scene.glb", force="mesh", process=False)
    got = {tuple(np.round(out.vertices[f], 4).ravel()): np.column_stack([out.visual.uv[f, 0], 1.0 - out.visual.uv[f, 1]])
           for f in out.faces}
    for f in s.faces:
        np.testing.assert_allclose(got[tuple(np.round(s.vertices[f].astype(np.float64), 4).ravel())], s.uv[f], atol=1e-5)
