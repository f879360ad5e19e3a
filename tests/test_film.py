"""The film's Gaussian pixel filter: closed-form values on constants and ramps, and the
anti-aliased atlas lookup it serves."""

from __future__ import annotations

import numpy as np
import pytest

from mi_pipeline.render.film import GAUSSIAN_STDDEV_PX, gaussian_film


class TestGaussianFilm:
    def test_constant_stays_constant(self):
        img = np.full((48, 36, 3), 0.3, np.float32)
        out = gaussian_film(img, 4)
        assert out.shape == (12, 9, 3) and out.dtype == np.float32
        np.testing.assert_allclose(out, 0.3, atol=1e-6)

    @pytest.mark.parametrize("factor", [2, 3, 4])
    def test_ramp_gives_its_value_at_pixel_centres(self, factor):
        """A symmetric, normalised kernel maps a linear function of the position to its value
        at each pixel centre, (i + 0.5) in pixels, away from the edge extension."""
        h, w = 10, 12
        ys, xs = np.mgrid[0:h * factor, 0:w * factor]
        samples = (0.7 * (xs + 0.5) / factor - 0.2 * (ys + 0.5) / factor).astype(np.float32)
        out = gaussian_film(samples, factor)
        yc, xc = np.mgrid[0:h, 0:w] + 0.5
        inner = (slice(2, -2), slice(2, -2))
        np.testing.assert_allclose(out[inner], (0.7 * xc - 0.2 * yc)[inner], atol=1e-5)

    def test_blurs_like_the_gaussian(self):
        """A single bright pixel's samples spread over its neighbours with the Gaussian's weights:
        the 1-pixel neighbour gets exp(-1 / (2 sigma^2)) of the centre within the sampling error."""
        factor = 8
        samples = np.zeros((9 * factor, 9 * factor), np.float32)
        samples[4 * factor:5 * factor, 4 * factor:5 * factor] = 1.0
        out = gaussian_film(samples, factor)
        assert out[4, 4] == out.max()
        ratio = out[4, 5] / out[4, 4]
        # The box of the bright pixel widens the Gaussian a little (variance + 1/12 px²).
        sigma2 = GAUSSIAN_STDDEV_PX**2 + 1.0 / 12.0
        assert ratio == pytest.approx(np.exp(-1.0 / (2.0 * sigma2)), rel=0.1)
        np.testing.assert_allclose(out, out.T, atol=1e-6)

    def test_bad_shape(self):
        with pytest.raises(ValueError, match="4 x 4"):
            gaussian_film(np.zeros((10, 12), np.float32), 4)


def test_supersampled_lookup(mi, bedroom_uv):
    """Anti-aliased atlas lookups have the view's shape, and a constant texture stays that
    constant wherever the filter's 2-pixel reach stays on the surface."""
    from scipy.ndimage import binary_erosion

    from mi_pipeline.render import groundtruth, mitsuba_scene

    mis = mitsuba_scene.scene(bedroom_uv)
    rough = np.full((64, 64), 0.4, np.float32)
    lookup = groundtruth.TextureSampler(mis, {"r": (rough, False)})
    cam = bedroom_uv.first_view.with_size(40, 32)
    point, film = lookup(cam)["r"], lookup(cam, supersample=4)["r"]
    assert film.shape == point.shape == (32, 40)
    covered = point > 0
    assert covered.mean() > 0.9
    np.testing.assert_allclose(point[covered], 0.4, atol=1e-6)
    inner = binary_erosion(covered, iterations=2, border_value=1)
    assert inner.mean() > 0.8
    np.testing.assert_allclose(film[inner], 0.4, atol=1e-5)
