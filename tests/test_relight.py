"""Relit turntables: every atlas is seen through the same cameras, lights, exposure and samples."""

from __future__ import annotations

import numpy as np

from mi_pipeline.camera import look_at
from mi_pipeline.render.groundtruth import MaterialAtlas
from mi_pipeline.render.relight import RelightConfig, relight


def constant_atlas(grey: float, size: int = 32) -> MaterialAtlas:
    return MaterialAtlas(np.full((size, size, 3), grey, np.float32), np.full((size, size), 0.6, np.float32),
                         np.zeros((size, size), np.float32))


def test_atlases_differ_only_by_their_materials(mi, bedroom_uv):
    first = look_at(np.array([0.0, 1.5, 2.0]), bedroom_uv.target, fov_x_deg=70.0, width=24, height=24)
    cfg = RelightConfig(frames=2, env_frames=1, res=(24, 24), spp=2)
    dark, bright = constant_atlas(0.3), constant_atlas(0.7)
    out = relight(bedroom_uv, {"dark": dark, "again": dark, "bright": bright}, first, bedroom_uv.target, cfg)
    # The later atlases are swapped into the first one's scenes: the same frames as a scene of their own.
    alone = relight(bedroom_uv, {"bright": bright}, first, bedroom_uv.target, cfg)["bright"]
    for kind, n in (("light", 2), ("envmap", 1)):
        assert len(out["dark"][kind]) == n
        for a, same, b in zip(out["dark"][kind], out["again"][kind], out["bright"][kind]):
            assert a.shape == (24, 24, 3) and np.isfinite(a).all() and 0.0 <= a.min() and a.max() <= 1.0
            # The same atlas twice: the same frame bit for bit (shared exposure, cameras, seeds).
            np.testing.assert_array_equal(a, same)
            # A brighter basecolor under the same light reflects more, pixel by pixel on average.
            assert b.mean() > a.mean() + 0.05
        for b, b_alone in zip(out["bright"][kind], alone[kind]):
            np.testing.assert_array_equal(b, b_alone)
