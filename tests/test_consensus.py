"""Consensus across views in the bake: the weighted median, the shrinkage, charts, and the bake on a synthetic atlas."""

from __future__ import annotations

import numpy as np
import pytest

from mi_pipeline.atlas.bake import BlendConfig, bake
from mi_pipeline.atlas.consensus import consensus, shrink_factor, weighted_median
from mi_pipeline.atlas.rasterize import face_charts, rasterize
from mi_pipeline.camera import look_at
from mi_pipeline.scene.mesh import Scene


class TestWeightedMedian:
    def test_known_values(self):
        v = np.array([0.9, 0.1, 0.5, 0.3, 0.7], np.float32)
        g = np.array([0, 0, 0, 1, 1])
        # Equal weights: the middle value; a heavy value: it.
        assert weighted_median(v, np.ones(5), g, 2).tolist() == pytest.approx([0.5, 0.3])
        assert weighted_median(v, np.array([3.0, 1, 1, 1, 2]), g, 2).tolist() == pytest.approx([0.9, 0.7])

    def test_lower_median_and_empty_group(self):
        med = weighted_median(np.array([0.2, 0.8], np.float32), np.ones(2), np.zeros(2, int), 3)
        assert med[0] == pytest.approx(0.2) and np.isnan(med[1:]).all()

    def test_zero_weights_ignored(self):
        v = np.array([0.0, 0.4, 1.0], np.float32)
        assert weighted_median(v, np.array([0.0, 1.0, 0.0]), np.zeros(3, int), 1)[0] == pytest.approx(0.4)


class TestShrink:
    """Two texels of one group, each seen by two views of equal weight."""

    texel = np.array([0, 0, 1, 1])
    weight = np.ones(4)
    group = np.zeros(2, int)

    def test_agreeing_views_keep_the_texels(self):
        values = np.array([0.2, 0.2, 0.8, 0.8])
        lam = shrink_factor(np.array([0.2, 0.8]), self.texel, self.weight, values, self.group, np.array([0.2]))
        assert lam.tolist() == [0.0, 0.0]

    def test_texels_spread_no_more_than_their_views_become_the_median(self):
        # Both texels blend to 0.5 from views 0.3 / 0.7: no spread beyond the views' noise.
        values = np.array([0.3, 0.7, 0.7, 0.3])
        lam = shrink_factor(np.array([0.5, 0.5]), self.texel, self.weight, values, self.group, np.array([0.3]))
        assert lam.tolist() == [1.0, 1.0]

    def test_unseen_texel_takes_the_median(self):
        blend = np.array([[0.2], [0.8], [0.0]], np.float32)
        out, applied = consensus(blend, self.texel, self.weight, np.array([[0.2], [0.2], [0.8], [0.8]]),
                                 np.zeros(3, int), "shrink")
        assert applied.all() and out[:2, 0].tolist() == pytest.approx([0.2, 0.8]) and out[2, 0] == pytest.approx(0.2)

    def test_off_is_the_identity(self):
        blend = np.array([[0.2], [0.8]], np.float32)
        out, applied = consensus(blend, self.texel, self.weight, np.ones((4, 1)), self.group, "off")
        assert out is blend and not applied.any()


def test_face_charts_split_uv_islands_and_parts():
    # Quad 0 (two triangles sharing an edge), quad 1 on its own vertices, quad 2 sharing a vertex of quad 1 but another part.
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7], [7, 8, 9]])
    chart = face_charts(faces, np.array([0, 0, 0, 0, 1]))
    assert chart[0] == chart[1] and chart[2] == chart[3] and len({chart[0], chart[2], chart[4]}) == 3


def _quad(x0: float, x1: float, uv0: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """A 1 m high quad in the plane z = 0 over [x0, x1], facing +z, and its UV square at uv0 (0.4 wide)."""
    v = np.array([[x0, 0, 0], [x1, 0, 0], [x1, 1, 0], [x0, 1, 0]], np.float32)
    u0, w0 = uv0
    uv = np.array([[u0, w0 + 0.4], [u0 + 0.4, w0 + 0.4], [u0 + 0.4, w0], [u0, w0]], np.float32)
    return v, uv


@pytest.fixture(scope="module")
def two_parts(mi):
    """A wall of part a (two UV islands, x < -0.55 and x > -0.45) and part b (x > 0.1), a part c no camera sees,
    three cameras, and per-view roughness / metallic that are constant per island and view."""
    from mi_pipeline.render import mitsuba_scene
    from mi_pipeline.render.gbuffers import render_gbuffers

    quads = [_quad(-1.2, -0.55, (0.05, 0.05)), _quad(-0.45, 0.0, (0.55, 0.05)),
             _quad(0.1, 1.0, (0.05, 0.55)), _quad(3.0, 4.0, (0.55, 0.55))]
    sc = Scene(vertices=np.concatenate([q[0] for q in quads]), uv=np.concatenate([q[1] for q in quads]),
               faces=np.array([[4 * i, 4 * i + 1, 4 * i + 2] for i in range(4)] + [[4 * i, 4 * i + 2, 4 * i + 3]
                                                                                   for i in range(4)], np.int32),
               face_part=np.array([0, 0, 1, 2] * 2, np.int32), part_names=["a", "b", "c"],
               part_categories=["wall", "wall", "wall"])
    mis = mitsuba_scene.scene(sc)
    # Roughness, metallic per view of island a1, island a2 and part b: the odd view out is outvoted.
    rough = {"a1": (0.2, 0.2, 0.8), "a2": (0.4, 0.9, 0.4), "b": (0.7, 0.1, 0.7)}
    metal = {"a1": (1.0, 0.0, 1.0), "a2": (1.0, 0.0, 1.0), "b": (0.0, 0.0, 1.0)}
    views, positions = [], []
    for i, x in enumerate((-0.3, 0.0, 0.3)):
        cam = look_at((x, 0.5, 3.0 + 0.05 * i), (0.0, 0.5, 0.0), width=96, height=96)
        g = render_gbuffers(mis, sc, cam)
        where = {"a1": (g.part == 1) & (g.position[..., 0] < -0.5), "a2": (g.part == 1) & (g.position[..., 0] > -0.5),
                 "b": g.part == 2}
        maps = {"basecolor": np.full(g.depth.shape + (3,), 0.3, np.float32),
                "roughness": np.zeros(g.depth.shape, np.float32), "metallic": np.zeros(g.depth.shape, np.float32),
                "normal": g.normal, "part": g.part.astype(np.float32)}
        for k, m in where.items():
            maps["roughness"][m], maps["metallic"][m] = rough[k][i], metal[k][i]
        views.append((cam, g.depth, maps))
        positions.append(g.position)
    texels = rasterize(sc, 64)
    island = {"a1": (texels.part == 1) & (texels.position[..., 0] < -0.5),
              "a2": (texels.part == 1) & (texels.position[..., 0] > -0.5), "b": texels.part == 2, "c": texels.part == 3}
    return texels, views, island, positions


def test_part_median_is_the_known_value(two_parts):
    texels, views, island, _ = two_parts
    off = bake(texels, views, BlendConfig(consensus="off"))
    on = bake(texels, views, BlendConfig(consensus="median"))
    assert off.coverage[island["b"]].mean() > 0.8
    # Part b: views 0.7, 0.1, 0.7 -> 0.7 (the blend mixes in the 0.1); metallic 0, 0, 1 -> 0.
    assert np.all(on.roughness[island["b"]] == np.float32(0.7)) and np.all(on.metallic[island["b"]] == 0.0)
    assert abs(off.roughness[island["b"] & off.coverage].mean() - 0.7) > 0.05
    # Part a pools both islands: roughness 0.2, 0.2, 0.8, 0.4, 0.9, 0.4 of similar weights, metallic 1, 0, 1.
    a = island["a1"] | island["a2"]
    assert len(np.unique(on.roughness[a])) == 1 and np.all(on.metallic[a] == 1.0)
    # Basecolor is left as it was, and so are the texels of part c, which no view saw.
    assert np.array_equal(on.basecolor, off.basecolor) and np.array_equal(on.weight, off.weight)
    c = island["c"]
    assert c.any() and not off.coverage[c].any()
    assert np.array_equal(on.roughness[c], off.roughness[c]) and np.array_equal(on.metallic[c], off.metallic[c])


def test_chart_median_per_uv_island(two_parts):
    texels, views, island, _ = two_parts
    on = bake(texels, views, BlendConfig(consensus="median", consensus_group="chart"))
    assert np.all(on.roughness[island["a1"]] == np.float32(0.2)) and np.all(on.roughness[island["a2"]] == np.float32(0.4))
    assert np.all(on.metallic[island["a1"] | island["a2"]] == 1.0)


def test_shrink_keeps_agreeing_texels(two_parts):
    texels, views, island, positions = two_parts
    # Views that agree on a roughness that varies along each part: the per-texel blend stays.
    agree = [(c, d, {**m, "roughness": (0.5 + 0.4 * np.sin(3.0 * p[..., 0])).astype(np.float32)})
             for (c, d, m), p in zip(views, positions)]
    off = bake(texels, agree, BlendConfig(consensus="off"))
    on = bake(texels, agree, BlendConfig(consensus="shrink"))
    median = bake(texels, agree, BlendConfig(consensus="median"))
    seen = off.coverage
    # The views differ only by where their pixels fall on the texel; the median erases the variation.
    assert np.abs(on.roughness[seen] - off.roughness[seen]).max() < 0.005
    assert np.abs(median.roughness[seen] - off.roughness[seen]).max() > 0.2


def test_config_rejects_unknown_consensus():
    with pytest.raises(ValueError, match="consensus"):
        BlendConfig(consensus="mean")
    with pytest.raises(ValueError, match="consensus"):
        BlendConfig(consensus_group="face")
