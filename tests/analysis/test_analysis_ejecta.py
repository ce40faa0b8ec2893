"""Cumulative ejecta volume, its power-law fit and launch angles against known samples."""
import numpy as np
import pytest

from cratersim.analysis import ejecta


def test_speeds_one_to_n_give_the_exact_cumulative_volume():
    n = 50
    s = np.random.default_rng(0).permutation(np.arange(1.0, n + 1))
    v, V = ejecta.cumulative_volume(s, 1.0)
    assert np.array_equal(v, np.arange(1.0, n + 1))
    assert np.array_equal(V, np.arange(n, 0, -1.0))            # V(>= k) = n - k + 1
    k = np.arange(0.0, n + 2)
    assert np.array_equal(ejecta.volume_faster_than(s, 1.0, k), np.clip(n - k, 0, None))  # V(> k) = n - k


def test_cumulative_volume_weights_and_ties():
    s = np.array([3.0, 1.0, 2.0, 2.0, np.nan])
    w = np.array([100.0, 1.0, 10.0, 20.0, 1000.0])
    v, V = ejecta.cumulative_volume(s, w)
    assert np.array_equal(v, [1.0, 2.0, 3.0])
    assert np.array_equal(V, [131.0, 130.0, 100.0])
    assert np.array_equal(ejecta.volume_faster_than(s, w, [0.5, 1.0, 2.0, 2.5, 3.0]), [131, 130, 100, 100, 0])


@pytest.mark.parametrize("e", [1.2, 2.0])
def test_power_law_sample_recovers_its_exponent_and_prefactor(e):
    rng = np.random.default_rng(11)
    n, vmin, R, g, w = 20000, 0.3, 0.05, 9.8, 4e-9
    v = vmin * rng.uniform(size=n) ** (-1.0 / e)                 # V(>v) = n w (v / vmin)^-e
    fit = ejecta.fit_ejecta_distribution(v, w, R, g)
    assert fit["normalised"]
    assert fit["e"] == pytest.approx(e, rel=0.04)
    assert abs(fit["e"] - e) < 4 * fit["e_err"]
    x_min = vmin / np.sqrt(g * R)
    assert fit["C"] == pytest.approx(n * w / R ** 3 * x_min ** e, rel=0.1)
    # default window: between 10 grain volumes and half of the total
    assert fit["n_grains_fit"] == pytest.approx(n / 2 - 10, abs=2)
    assert fit["V"][0] == pytest.approx(n * w / R ** 3)          # the slowest point: all ejecta
    assert fit["V"][-1] == pytest.approx(w / R ** 3)             # the fastest: one grain


def test_explicit_fit_range():
    v = np.geomspace(1.0, 100.0, 401)
    fit = ejecta.fit_ejecta_distribution(v, 1.0, fit_range=(2.0, 50.0))
    assert not fit["normalised"]
    assert fit["fit_lo"] == 2.0 and fit["fit_hi"] == 50.0
    assert fit["n_grains_fit"] == np.count_nonzero((v >= 2.0) & (v <= 50.0))


def test_launch_angle_statistics():
    ang = np.radians([30.0, 45.0, 60.0])
    phi = np.array([0.0, 2.0, 4.0])
    vel = 3.0 * np.column_stack([np.cos(ang) * np.cos(phi), np.cos(ang) * np.sin(phi), np.sin(ang)])
    a = ejecta.launch_angles(vel)
    assert np.allclose(a, [30.0, 45.0, 60.0])
    st = ejecta.angle_stats(a)
    assert st["mean"] == pytest.approx(45.0)
    assert st["median"] == pytest.approx(45.0)
    assert st["std"] == pytest.approx(15.0)
    assert st["n"] == 3


def test_no_ejecta():
    fit = ejecta.fit_ejecta_distribution([], 1.0, 0.05, 9.8)
    assert fit["n_ejecta"] == 0 and fit["e"] is None
    assert ejecta.angle_stats([])["n"] == 0
