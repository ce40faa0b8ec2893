"""Scalar kernels also run as plain Python (.py_func): the compiled code and its Python source
agree, and a failure here shows a Python traceback instead of a numba one.  The contact law
is also checked against its closed forms: the normal force of a resting Hertz contact and the
Coulomb cap of a sliding one."""
import math

import numpy as np
import pytest

from cratersim import kernels as K


def test_dt_rule_shrinks_at_once_grows_by_at_most_dt_grow():
    cases = [(1e-6, 0.5e-6, 1e-5), (1e-6, 1e-5, 1e-5), (1e-6, 1.01e-6, 1e-5), (1e-6, 5e-6, 2e-6), (2e-6, 5e-6, 2e-6)]
    for dt, target, dtmax in cases:
        assert K.dt_rule(dt, target, dtmax) == K.dt_rule.py_func(dt, target, dtmax)
    assert K.dt_rule.py_func(1e-6, 0.5e-6, 1e-5) == 0.5e-6                    # shrinks to the target
    assert K.dt_rule.py_func(1e-6, 1e-5, 1e-5) == pytest.approx(K.DT_GROW * 1e-6)  # grows by DT_GROW
    assert K.dt_rule.py_func(1e-6, 1.01e-6, 1e-5) == 1e-6                     # within DT_HYST: kept
    assert K.dt_rule.py_func(2e-6, 5e-6, 2e-6) == 2e-6                        # never above dtmax


@pytest.mark.parametrize("n, threads", [(10, 1), (25_000, 2), (100_000, 2), (100_000, 8), (10 ** 7, 64)])
def test_nblocks(n, threads):
    got = K.nblocks(n, threads)
    assert got == K.nblocks.py_func(n, threads)
    assert 2 <= got <= 16 and got <= max(2, 2 * threads)


def test_cell_axes_and_cell_of():
    for slow in (0, 1, 2):
        axes = K.cell_axes(slow)
        assert tuple(axes) == tuple(K.cell_axes.py_func(slow))
        assert sorted(axes) == [0, 1, 2] and axes[2] == slow
    rng = np.random.default_rng(0)
    for x, y, z in rng.uniform(-0.01, 0.05, (50, 3)):
        args = (x, y, z, 0.0, 0.0, 0.0, 0.004, 10, 10, 10)
        c = K._cell_of(*args)
        # the Python source calls the compiled _slab (a module global): the same arithmetic
        assert c == K._cell_of.py_func(*args)
        assert 0 <= c < 1000


def test_near_wall():
    L = (0.02, 0.02, 0.05)
    for mask in (0, 1, 0b11111, 0b111111):
        for p in ((0.001, 0.01, 0.02), (0.019, 0.01, 0.049), (0.01, 0.01, 0.02)):
            assert K._near_wall(*p, 0.002, mask, *L) == K._near_wall.py_func(*p, 0.002, mask, *L)
    assert K._near_wall.py_func(0.01, 0.01, 0.049, 0.002, 0b111111, *L)       # the lid
    assert not K._near_wall.py_func(0.01, 0.01, 0.049, 0.002, 0b011111, *L)  # no lid


def _hertz_args(dn, vt=0.0, mu=0.5, fric=K.FRICTION_CAP_ELASTIC, h=(0.0, 0.0, 0.0)):
    est, reff, meff, ktr, dt = 1e9, 0.5e-3, 1e-5, 0.8, 1e-7
    # n along x, j approaching i at 0.1 m/s, sliding along y at vt
    return (1.0, 0.0, 0.0, dn, reff, meff, -0.1, vt, 0.0, -0.1, vt, 0.0, est, ktr, 0.3, 0.2, mu, dt,
            h[0], h[1], h[2], fric), (est, reff)


@pytest.mark.parametrize("fric", [K.FRICTION_OFF, K.FRICTION_CAP_ELASTIC, K.FRICTION_CAP_TOTAL])
def test_hertz_as_python_and_compiled(fric):
    for dn in (1e-7, 1e-6, 1e-5):  # touching: the pair pass calls it for overlapping pairs only
        for vt in (0.0, 0.3):
            args, _ = _hertz_args(dn, vt, 0.5, fric, h=(0.0, 2e-7, 0.0))
            got = K._hertz(*args)
            ref = K._hertz.py_func(*args)
            assert np.allclose(got, ref, rtol=1e-13, atol=0.0), (got, ref)


def test_hertz_normal_force_is_the_closed_form():
    """No motion: f = (4/3) E* sqrt(R*) d^(3/2) along -n on i (n points from i to j)."""
    dn = 1e-5
    args, (est, reff) = _hertz_args(dn, fric=K.FRICTION_OFF)
    args = list(args)
    args[6:12] = [0.0] * 6  # at rest
    fx = K._hertz.py_func(*args)[0]
    assert fx == pytest.approx(-4.0 / 3.0 * est * math.sqrt(reff) * dn ** 1.5, rel=1e-12)


def test_hertz_slider_caps_the_tangential_force():
    """A stretched spring slides: |g| at most mu times the elastic normal force
    (FRICTION_CAP_ELASTIC) or the total normal force (FRICTION_CAP_TOTAL, contact.friction_cap =
    "normal"); the two differ here, as the dashpot pushes (the pair approaches)."""
    dn, mu = 1e-5, 0.5
    f_el = 4.0 / 3.0 * 1e9 * math.sqrt(0.5e-3) * dn ** 1.5
    caps = {}
    for fric in (K.FRICTION_CAP_ELASTIC, K.FRICTION_CAP_TOTAL):
        args, (est, reff) = _hertz_args(dn, vt=0.3, mu=mu, fric=fric, h=(0.0, 1e-3, 0.0))
        fx, fy, fz, gx, gy, gz = K._hertz.py_func(*args)[:6]
        g = math.sqrt(gx * gx + gy * gy + gz * gz)
        caps[fric] = g
        if fric == K.FRICTION_CAP_ELASTIC:
            assert g == pytest.approx(mu * f_el, rel=1e-9)
        else:
            assert g == pytest.approx(mu * abs(fx - gx), rel=1e-9)
    assert caps[K.FRICTION_CAP_TOTAL] > caps[K.FRICTION_CAP_ELASTIC] * (1 + 1e-6)
