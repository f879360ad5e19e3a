"""export_conditions on a tiny bathroom views run: files, value ranges, masks vs the progressive loop."""

from __future__ import annotations

import numpy as np
import pytest

from mi_pipeline.configs import ViewsConfig
from mi_pipeline.generate.conditions import depth_control, export_conditions, known_masks, lineart_control
from mi_pipeline.generate.progressive import run_progressive
from mi_pipeline.generate.protocol import ViewConditions
from mi_pipeline.io.images import read_png
from mi_pipeline.io.views import read_gbuffers
from mi_pipeline.io.cameras import read_cameras_file
from mi_pipeline.render.views_stage import run_views


@pytest.fixture(scope="module")
def views(mi, tmp_path_factory) -> list[ViewConditions]:
    """The bathroom's 5 views at 64x48, read back from a views run."""
    run = run_views("bathroom", tmp_path_factory.mktemp("run"), ViewsConfig(res=(64, 48)), progress=False)
    cams = read_cameras_file(run.cameras_path)
    return [ViewConditions(c, read_gbuffers(run.view_dir(c.name)), i) for i, c in enumerate(cams)]


class TestDepthControl:
    def test_known_values(self):
        depth = np.array([[0.0, 1.0], [2.0, 4.0]], np.float32)
        img = depth_control(depth)
        assert img.shape == (2, 2, 3)
        np.testing.assert_allclose(img[..., 0], [[0.0, 0.75], [0.5, 0.0]])
        assert (img[..., 0] == img[..., 2]).all()

    def test_empty(self):
        assert (depth_control(np.zeros((3, 4), np.float32)) == 0).all()


class TestLineartControl:
    def test_white_lines(self):
        c = np.array([[0.0, 1.0]], np.float32)
        np.testing.assert_array_equal(lineart_control(c), [[[0, 0, 0], [1, 1, 1]]])


class TestExportConditions:
    def test_files(self, views, tmp_path):
        paths = export_conditions(views, tmp_path)
        names = sorted(p.name for p in paths)
        expected = sorted([f"{v.camera.name}_{k}.png" for v in views for k in ("depth", "lineart", "mask")] + ["README.txt"])
        assert names == expected
        assert "NN_mask.png" in (tmp_path / "README.txt").read_text()
        for v in views:
            d = read_png(tmp_path / f"{v.camera.name}_depth.png")
            assert d.shape == (48, 64, 3)
            z, m = v.gbuffers.depth, v.gbuffers.mask
            np.testing.assert_allclose(d[..., 1], np.where(m, 1 - z / z[m].max(), 0), atol=0.5 / 255 + 1e-6)
            assert d[m, 0].min() == 0 and (d[~m] == 0).all()
            line = read_png(tmp_path / f"{v.camera.name}_lineart.png")
            np.testing.assert_allclose(line[..., 0], v.gbuffers.contour, atol=1 / 255)

    def test_first_mask_white(self, views, tmp_path):
        export_conditions(views, tmp_path)
        assert (read_png(tmp_path / f"{views[0].camera.name}_mask.png") == 1).all()

    def test_masks_match_progressive(self, views, tmp_path):
        """The exported masks are exactly what the progressive loop inpaints."""
        export_conditions(views, tmp_path)

        class Flat:
            name = "flat"

            def first(self, view):
                return np.full((*view.gbuffers.depth.shape, 3), 0.5, np.float32)

            def inpaint(self, view, image, known):
                return image

        loop = run_progressive(Flat(), views)
        for v, out, known in zip(views, loop, known_masks(views)):
            mask = read_png(tmp_path / f"{v.camera.name}_mask.png") > 0.5
            np.testing.assert_array_equal(mask, ~out.known)
            np.testing.assert_array_equal(known, out.known)
        # Later views keep a sizeable part of the earlier ones and still have holes.
        frac = np.mean([o.known.mean() for o in loop[1:]])
        assert 0.2 < frac < 0.98
