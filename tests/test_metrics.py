"""Metric tests against closed forms and limiting cases."""

from __future__ import annotations

import numpy as np
import pytest

from mi_pipeline.evaluate.metrics import (
    LPIPS_WEIGHTS_ENV,
    PSNR_MAX_DB,
    flip,
    lpips_available,
    lpips_distance,
    map_metrics,
    metal_confusion,
    precision_recall_f1,
    psnr,
    scale_invariant,
    ssim,
)


def smooth_image(h: int = 32, w: int = 32, seed: int = 0) -> np.ndarray:
    """An (H, W, 3) image in [0.2, 0.8] with gradients and a little texture."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w] / max(h, w)
    base = np.stack([0.2 + 0.6 * x, 0.2 + 0.6 * y, 0.5 + 0.2 * np.sin(6 * x)], axis=-1)
    return np.clip(base + 0.02 * rng.standard_normal((h, w, 3)), 0.2, 0.8).astype(np.float32)


class TestPsnr:
    @pytest.mark.parametrize("d", [0.01, 0.1, 0.25])
    def test_constant_offset(self, d: float) -> None:
        gt = smooth_image()
        assert psnr(gt + d, gt) == pytest.approx(-20 * np.log10(d), rel=1e-6)

    def test_identical_is_the_8bit_ceiling(self) -> None:
        gt = smooth_image()
        assert psnr(gt, gt) == pytest.approx(10 * np.log10(12 * 255**2)) == pytest.approx(PSNR_MAX_DB)
        # Rounding to 8 bits costs about the ceiling: its error is uniform over a step.
        assert psnr(np.round(gt * 255) / 255, gt) == pytest.approx(PSNR_MAX_DB, abs=0.3)
        assert psnr(255 * gt, 255 * gt, data_range=255.0) == pytest.approx(PSNR_MAX_DB)

    def test_data_range(self) -> None:
        gt = smooth_image()
        assert psnr(255 * (gt + 0.1), 255 * gt, data_range=255.0) == pytest.approx(20.0, rel=1e-6)

    def test_mask_excludes_corruption(self) -> None:
        gt = smooth_image()
        pred = gt + 0.1
        pred[:8] = 1.0 - gt[:8]
        mask = np.ones(gt.shape[:2], bool)
        mask[:8] = False
        assert psnr(pred, gt, mask) == pytest.approx(20.0, rel=1e-6)
        assert psnr(pred, gt) < 19.0

    def test_bad_input(self) -> None:
        gt = smooth_image()
        with pytest.raises(ValueError):
            psnr(gt, gt[:4])
        with pytest.raises(ValueError, match="no pixel"):
            psnr(gt, gt, np.zeros(gt.shape[:2], bool))


class TestSsim:
    def test_identical(self) -> None:
        gt = smooth_image()
        assert ssim(gt, gt) == pytest.approx(1.0)
        assert ssim(gt[..., 0], gt[..., 0]) == pytest.approx(1.0)

    def test_decreases_with_noise(self) -> None:
        gt = smooth_image()
        rng = np.random.default_rng(1)
        noise = rng.standard_normal(gt.shape)
        scores = [ssim(np.clip(gt + s * noise, 0, 1), gt) for s in (0.0, 0.02, 0.05, 0.2)]
        assert all(a > b for a, b in zip(scores, scores[1:]))

    def test_mask_excludes_corruption(self) -> None:
        gt = smooth_image()
        pred = gt.copy()
        pred[:, :10] = np.random.default_rng(2).random((32, 10, 3))
        mask = np.zeros(gt.shape[:2], bool)
        mask[:, 20:] = True  # farther than the 7x7 window's half width from the corruption
        assert ssim(pred, gt, mask) == pytest.approx(1.0)
        assert ssim(pred, gt) < 0.9


class TestScaleInvariant:
    def test_recovers_global_scale(self) -> None:
        gt = smooth_image()
        pred = gt * np.array([0.5, 0.7, 1.2], np.float32)
        np.testing.assert_allclose(scale_invariant(pred, gt, None), gt, atol=1e-5)

    def test_uses_mask_only(self) -> None:
        gt = smooth_image()
        pred = 0.5 * gt
        pred[:8] = 0.0
        mask = np.ones(gt.shape[:2], bool)
        mask[:8] = False
        out = scale_invariant(pred, gt, mask)
        np.testing.assert_allclose(out[mask], gt[mask], atol=1e-5)
        assert out.dtype == np.float32

    def test_clipped(self) -> None:
        gt = np.full((8, 8, 3), 0.9, np.float32)
        pred = np.full((8, 8, 3), 0.1, np.float32)
        pred[0, 0] = 0.5
        out = scale_invariant(pred, gt)
        assert out.max() <= 1.0 and out.min() >= 0.0


class TestFlip:
    def test_identical_is_zero(self) -> None:
        gt = smooth_image()
        err, mean = flip(gt, gt)
        assert err.shape == gt.shape[:2] and mean == 0.0 and np.all(err == 0)
        # Identical images skip the evaluator; its own answer next to them agrees.
        near = np.nextafter(gt, np.float32(1.0)).astype(np.float32)
        assert not np.array_equal(near, gt) and flip(gt, near)[1] < 1e-4

    def test_black_white_large(self) -> None:
        black, white = np.zeros((16, 16, 3), np.float32), np.ones((16, 16, 3), np.float32)
        assert flip(black, white)[1] > 0.5

    def test_single_channel(self) -> None:
        gt = smooth_image()[..., 0]
        err, mean = flip(gt, np.clip(gt + 0.3, 0, 1))
        assert err.shape == gt.shape and mean > 0.0

    def test_mask_ignores_unmasked(self) -> None:
        gt = smooth_image(64, 64)
        test = gt.copy()
        test[:, :16] = 1.0 - test[:, :16]
        mask = np.zeros(gt.shape[:2], bool)
        mask[:, 40:] = True  # well beyond FLIP's filter support at 67 ppd
        err, mean = flip(gt, test, mask)
        assert mean < 1e-3 and err[:, :16].mean() > 0.1


class TestLpips:
    def test_unavailable_is_none(self, monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
        gt = smooth_image()
        monkeypatch.delenv(LPIPS_WEIGHTS_ENV, raising=False)
        assert not lpips_available() and lpips_distance(gt, gt) is None
        monkeypatch.setenv(LPIPS_WEIGHTS_ENV, str(tmp_path / "missing.pth"))
        assert not lpips_available() and lpips_distance(gt, gt) is None


class TestMapMetrics:
    def test_keys_and_values(self, monkeypatch: pytest.MonkeyPatch) -> None:
        monkeypatch.delenv(LPIPS_WEIGHTS_ENV, raising=False)
        gt = {"basecolor": smooth_image(), "roughness": smooth_image()[..., 0], "metallic": smooth_image()[..., 1]}
        # A globally darker basecolor is perfect once scale-invariant; roughness is off by 0.1.
        pred = {"basecolor": 0.6 * gt["basecolor"], "roughness": gt["roughness"] + 0.1, "metallic": gt["metallic"]}
        out = map_metrics(pred, gt, np.ones((32, 32), bool))
        assert set(out) == {"basecolor", "roughness", "metallic"}
        assert out["basecolor"]["psnr"] == pytest.approx(PSNR_MAX_DB) and out["basecolor"]["ssim"] == pytest.approx(1.0, abs=1e-4)
        assert out["roughness"]["psnr"] == pytest.approx(20.0, rel=1e-5)
        assert out["metallic"]["psnr"] == pytest.approx(PSNR_MAX_DB)
        assert all(v["lpips"] is None for v in out.values())

    def test_missing_key_skipped(self) -> None:
        gt = {"roughness": smooth_image()[..., 0]}
        assert set(map_metrics(gt, gt, None)) == {"roughness"}


def test_metal_confusion_and_f1_count_masked_pixels():
    """A 4x4 view: GT metal in the top half, the prediction calls the left half (at 0.5); the last column is masked
    out. Of the 12 pixels counted: TN 2, FP 4, FN 2, TP 4, so precision 1/2, recall 2/3, F1 4/7."""
    gt = np.zeros((4, 4), np.float32)
    gt[:2] = 1.0
    pred = np.zeros((4, 4), np.float32)
    pred[:, :2] = 0.5  # exactly at the threshold counts as metal
    mask = np.ones((4, 4), bool)
    mask[:, 3] = False
    confusion = metal_confusion(pred, gt, mask)
    np.testing.assert_array_equal(confusion, [[2, 4], [2, 4]])
    assert precision_recall_f1(confusion) == pytest.approx((1 / 2, 2 / 3, 4 / 7))
    # Nothing called: precision and F1 are 0, not undefined.
    assert precision_recall_f1(metal_confusion(np.zeros((4, 4)), gt, mask)) == (0.0, 0.0, 0.0)
