"""Stop-the-Pop flicker with exact warping: known values, monotonicity in noise, masking."""

from __future__ import annotations

import numpy as np
import pytest

from mi_pipeline.camera import fly_through
from mi_pipeline.evaluate.flicker import FlickerResult, flicker, pair_mask, plot_flicker

RES, FRAMES = 96, 20


@pytest.fixture(scope="module")
def gt_scene(mi, bedroom_uv):
    """The bedroom, its Mitsuba scene and a sampler of its seeded GT maps."""
    from mi_pipeline.atlas.rasterize import rasterize
    from mi_pipeline.generate.render_gen import material_functions
    from mi_pipeline.materials import assign
    from mi_pipeline.render import groundtruth, mitsuba_scene

    scene = bedroom_uv
    assignment = assign("", list(zip(scene.part_names, scene.part_categories)), seed=0)
    atlas = groundtruth.bake_materials(rasterize(scene, 512), material_functions(scene, assignment, 0))
    mis = mitsuba_scene.scene(scene)
    return scene, mis, groundtruth.gt_sampler(mis, atlas)


def gt_sequence(gt_scene, res: int, n_frames: int, first: int | None = None) -> dict:
    """GT maps (anti-aliased, as a render), cameras, depths and positions of a fly-through;
    ``first`` successive frames of it when given."""
    from mi_pipeline.render.gbuffers import render_gbuffers

    scene, mis, gt_lookup = gt_scene
    cams = fly_through(scene.first_view.with_size(res, res), scene.target, n_frames)[:first]
    gbs = [render_gbuffers(mis, scene, c) for c in cams]
    return {
        "frames": [gt_lookup(c, supersample=4) for c in cams],
        "cameras": cams,
        "depths": [g.depth for g in gbs],
        "positions": [g.position for g in gbs],
    }


@pytest.fixture(scope="module")
def sequence(gt_scene):
    """The GT sequence of a 20-frame fly-through of the bedroom at 96²."""
    return gt_sequence(gt_scene, RES, FRAMES)


def means(r: FlickerResult) -> dict[str, float]:
    return {k: v["mean"] for k, v in r.per_map.items()}


def smooth_maps(position: np.ndarray, wavelength_m: float = 2.0) -> dict[str, np.ndarray]:
    """Maps that are smooth functions of the world position (H, W, 3): consistent by construction."""
    k = 2.0 * np.pi / wavelength_m

    def wave(direction: tuple[float, float, float]) -> np.ndarray:
        return (0.5 + 0.4 * np.sin(k * (position @ np.asarray(direction)))).astype(np.float32)

    return {"basecolor": np.stack([wave((1, 0.3, 0.2)), wave((0.2, 1, 0.5)), wave((0.4, 0.1, 1))], axis=-1),
            "roughness": wave((0.7, 0.7, 0.1)), "metallic": wave((0.1, 0.6, 0.8))}


class TestFlicker:
    def test_shapes_and_sum(self, sequence):
        r = flicker(sequence["frames"][:4], sequence["cameras"][:4], sequence["depths"][:4])
        assert set(r.per_map) == {"basecolor", "roughness", "metallic"}
        for v in r.per_map.values():
            assert v["per_frame"].shape == (3,)
            assert v["sum"] == pytest.approx(v["per_frame"].sum())
            assert v["mean"] == pytest.approx(v["per_frame"].mean())
        assert r.timings["warp"] > 0 and r.timings["flip"] > 0

    def test_static_camera_scores_zero(self, sequence):
        # The same view repeated: the warp is the identity, so nothing flickers.
        n = 4
        r = flicker([sequence["frames"][0]] * n, [sequence["cameras"][0]] * n, [sequence["depths"][0]] * n)
        assert max(means(r).values()) <= 1e-3

    def test_warp_is_exact_on_smooth_maps(self, sequence):
        # Maps that are smooth in world space differ after the warp only by bilinear
        # resampling error; pairing each frame with its neighbour's camera breaks that.
        frames = [smooth_maps(p) for p in sequence["positions"][:8]]
        cams, depths = sequence["cameras"][:8], sequence["depths"][:8]
        good = means(flicker(frames, cams, depths))
        wrong = means(flicker(frames[1:] + frames[:1], cams, depths))
        for k in good:
            assert good[k] <= 0.02
            assert wrong[k] >= 5.0 * good[k]

    def test_gt_fly_through_below_noise_and_monotone(self, sequence):
        # The consistent GT sequence scores only its resampling floor; per-frame i.i.d.
        # noise of growing std raises every map's score.
        rng = np.random.default_rng(0)
        frames, cams, depths = sequence["frames"], sequence["cameras"], sequence["depths"]
        scores = [means(flicker(frames, cams, depths))]
        for std in (0.01, 0.03, 0.1):
            noisy = [{k: np.clip(v + rng.normal(0.0, std, v.shape), 0, 1).astype(np.float32) for k, v in f.items()}
                     for f in frames]
            scores.append(means(flicker(noisy, cams, depths)))
        for k in scores[0]:
            series = [s[k] for s in scores]
            assert all(a < b for a, b in zip(series, series[1:])), (k, series)
        assert scores[0]["metallic"] <= 0.005
        assert max(scores[0].values()) <= 0.01

    def test_consistent_sequence_floor(self, gt_scene):
        """The issue's validation: GT maps along the default path (100 frames at 256²) score
        at most 0.005 mean FLIP on every map; 4 successive frames of it are scored here,
        ``bench/flicker.py --predictor oracle`` scores all 100."""
        s = gt_sequence(gt_scene, 256, 100, first=4)
        scores = means(flicker(s["frames"], s["cameras"], s["depths"]))
        assert max(scores.values()) <= 0.005, scores
        # Bilinear resampling of the same frames misses by far more than FLIP tolerates.
        bilinear = means(flicker(s["frames"], s["cameras"], s["depths"], interpolation="bilinear"))
        for k in ("basecolor", "roughness"):
            assert bilinear[k] > 2.0 * scores[k], (k, bilinear[k], scores[k])

    def test_masked_and_border_pixels_do_not_count(self, sequence):
        frames, cams, depths = sequence["frames"][:2], sequence["cameras"][:2], sequence["depths"][:2]
        base = means(flicker(frames, cams, depths, border_px=8))
        # Garbage in frame t + 1 wherever the pair's mask is False (border, background, disoccluded).
        from mi_pipeline.reproject import reproject

        known = reproject(cams[1], depths[1], [(cams[0], frames[0]["metallic"][..., None], depths[0])],
                          weighting="first", interpolation="cubic").known
        outside = ~pair_mask(known, depths[1], 8)
        rng = np.random.default_rng(1)
        spoiled = {k: np.where(outside if v.ndim == 2 else outside[..., None], rng.random(v.shape), v).astype(np.float32)
                   for k, v in frames[1].items()}
        after = means(flicker([frames[0], spoiled], cams, depths, border_px=8))
        unmasked = means(flicker([frames[0], spoiled], cams, depths, border_px=0))
        for k in base:
            assert after[k] == pytest.approx(base[k], abs=2e-3)
            assert unmasked[k] > base[k] + 0.01

    def test_pair_mask(self):
        known = np.ones((20, 30), bool)
        depth = np.ones((20, 30))
        depth[10, 15] = 0.0
        m = pair_mask(known, depth, 3)
        assert m.sum() == (20 - 6) * (30 - 6) - 1
        assert not m[:3].any() and not m[:, -3:].any() and not m[10, 15]

    def test_needs_two_frames(self, sequence):
        with pytest.raises(ValueError, match="2 frames"):
            flicker(sequence["frames"][:1], sequence["cameras"][:1], sequence["depths"][:1])

    def test_plot(self, sequence, tmp_path):
        from PIL import Image

        r = flicker(sequence["frames"][:3], sequence["cameras"][:3], sequence["depths"][:3])
        path = plot_flicker(r, tmp_path / "flicker.png", "bedroom GT")
        img = np.asarray(Image.open(path).convert("RGB"))
        assert img.shape == (360, 720, 3)
        # The first curve's colour (tab10 blue) is drawn.
        assert (np.abs(img.astype(int) - [31, 119, 180]).sum(axis=2) < 10).sum() > 50

    def test_accumulator_checks_keys(self, sequence):
        from mi_pipeline.evaluate.flicker import FlickerAccumulator

        acc = FlickerAccumulator()
        acc.add(sequence["frames"][0], sequence["cameras"][0], sequence["depths"][0])
        with pytest.raises(ValueError, match="differ"):
            acc.add({"basecolor": sequence["frames"][1]["basecolor"]}, sequence["cameras"][1], sequence["depths"][1])
        with pytest.raises(ValueError, match="2 frames"):
            acc.result()
