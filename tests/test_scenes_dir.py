"""scenes/ at the top level: the shipped rooms as files, written by scripts/write_scenes.py, agree with the generator."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from mi_pipeline.camera import cameras_from_json
from mi_pipeline.scene.loaders import load
from mi_pipeline.scene.procedural import SCENES

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from write_scenes import schedule  # noqa: E402


@pytest.mark.parametrize("name", list(SCENES))
def test_files_match_the_generator(mi, name):
    from mi_pipeline.scene.conform import clean_faces

    folder = ROOT / "scenes" / name
    # The loader drops the zero-area faces the generator leaves (e.g. at a lathe's axis).
    ref, _ = clean_faces(SCENES[name](0))
    got = load(str(folder / "scene.xml"))
    assert got.part_names == ref.part_names and got.part_categories == ref.part_categories
    for k in range(len(ref.part_names)):
        a = ref.vertices[ref.faces[ref.face_part == k]]
        b = got.vertices[got.faces[got.face_part == k]]
        np.testing.assert_allclose(b, a, atol=1e-6, err_msg=ref.part_names[k])
    assert got.normals is not None and ref.normals is not None
    cams = schedule(SCENES[name](0))
    stored = cameras_from_json(json.loads((folder / "cameras.json").read_text()))
    assert len(got.cameras) == len(stored) == len(cams) == 5
    for a, b, c in zip(cams, stored, got.cameras):
        np.testing.assert_allclose(b.to_world, a.to_world, atol=1e-6)
        np.testing.assert_allclose(c.to_world, a.to_world, atol=1e-5)
        assert (c.width, c.height) == (a.width, a.height) and c.fov_x_deg == pytest.approx(a.fov_x_deg, abs=1e-4)
    glb = load(str(folder / "scene.glb"))
    assert sorted(glb.part_names) == sorted(ref.part_names) and len(glb.faces) == len(ref.faces)


def test_rewriting_gives_the_same_files(mi, tmp_path):
    from write_scenes import main

    sys_argv = sys.argv
    sys.argv = ["write_scenes.py", "--out", str(tmp_path)]
    try:
        main()
    finally:
        sys.argv = sys_argv
    for name in SCENES:
        for rel in ("scene.xml", "parts.json"):
            assert (tmp_path / name / rel).read_text() == (ROOT / "scenes" / name / rel).read_text(), (name, rel)
        # Camera matrices to the last bits of a float64 can differ with the numpy build (its SIMD sums).
        new, shipped = (json.loads((folder / name / "cameras.json").read_text())["cameras"] for folder in (tmp_path, ROOT / "scenes"))
        assert [c["name"] for c in new] == [c["name"] for c in shipped]
        for a, b in zip(new, shipped):
            np.testing.assert_allclose(a["to_world"], b["to_world"], rtol=0, atol=1e-12)
            assert (a["fov_x_deg"], a["width"], a["height"]) == pytest.approx((b["fov_x_deg"], b["width"], b["height"]), abs=1e-12)


def test_views_from_the_file_equal_views_by_name(mi, tmp_path):
    from mi_pipeline.configs import ViewsConfig
    from mi_pipeline.io.views import read_gbuffers
    from mi_pipeline.render.views_stage import run_views

    a = run_views("bathroom", tmp_path / "name", ViewsConfig(res=(40, 30)), progress=False)
    b = run_views(str(ROOT / "scenes" / "bathroom" / "scene.xml"), tmp_path / "file", ViewsConfig(res=(40, 30)),
                  progress=False)
    for v in a.view_names():
        ga, gb = read_gbuffers(a.root / "views" / v), read_gbuffers(b.root / "views" / v)
        np.testing.assert_allclose(gb.depth, ga.depth, atol=1e-5)
        assert np.array_equal(ga.part, gb.part)
