import numpy as np
import pytest

from quadinspect.terrain.noise import fractal_grid, perlin2


def test_perlin_is_deterministic_and_zero_on_lattice():
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    x, y = np.meshgrid(np.linspace(0, 7, 50), np.linspace(0, 3, 20))
    a, b = perlin2(x, y, 1.0, rng_a), perlin2(x, y, 1.0, rng_b)
    np.testing.assert_array_equal(a, b)
    # Gradient noise vanishes at lattice points and is not constant elsewhere.
    lattice = perlin2(np.arange(5.0), np.zeros(5), 1.0, np.random.default_rng(1))
    np.testing.assert_allclose(lattice, 0.0, atol=1e-12)
    assert a.std() > 0.05 and np.abs(a).max() < 1.0


def test_fractal_grid_amplitude_and_seed_dependence():
    kw = dict(amplitude=0.1, frequency=0.5, octaves=3, persistence=0.5)
    a = fractal_grid(80, 40, 0.1, rng=np.random.default_rng(0), **kw)
    b = fractal_grid(80, 40, 0.1, rng=np.random.default_rng(0), **kw)
    c = fractal_grid(80, 40, 0.1, rng=np.random.default_rng(1), **kw)
    assert a.shape == (40, 80)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.abs(a).max() == pytest.approx(0.1)


def test_more_roughness_means_more_small_scale_relief():
    def mean_slope(persistence):
        h = fractal_grid(
            200,
            200,
            0.05,
            amplitude=0.1,
            frequency=0.3,
            octaves=4,
            persistence=persistence,
            rng=np.random.default_rng(3),
        )
        gy, gx = np.gradient(h, 0.05)
        return np.hypot(gx, gy).mean()

    assert mean_slope(0.7) > 1.3 * mean_slope(0.3)


def test_bad_noise_arguments_raise():
    with pytest.raises(ValueError):
        perlin2(np.zeros(3), np.zeros(3), 0.0, np.random.default_rng())
    with pytest.raises(ValueError):
        fractal_grid(4, 4, 0.1, amplitude=1, frequency=1, octaves=0, persistence=0.5, rng=np.random.default_rng())
