"""Realised coefficient of restitution of the two dashpot calibrations (docs/model.md sec. 2).

* calibrated: the Hertz contact must rebound with exactly the epsilon asked for, at any speed;
* paper (eq. 8, exact only for a linear spring): the Hertz contact rebounds with
  restitution_of_alpha(alpha_paper(epsilon)), which is not epsilon (the digest asks to
  measure and report that difference);
* walls: epsilon = 0 (calibrated: realised as <= E_MIN_CALIBRATED = 0.01) and epsilon = 1.
"""
import math

import numpy as np
import pytest

from cratersim.physics import contact as C
from helpers.scenes import (GLASS, e_star, head_on_pair, hertz_theory, make_deck, make_simulation,
                            pair_overlap, sphere_mass)

R = 0.01
EPS = (0.1, 0.4, 0.8)
SPEEDS = (1.0, 10.0, 100.0)
STEPS_PER_CONTACT = 1000   # dt = t_c(elastic) / 1000; the dashpot makes the contact longer


def _rk4_rebound(alpha, h=1e-3):
    """Independent check of the dimensionless damped Hertz contact s'' = -max(0, s^1.5 + alpha s^0.25 s').

    Plain-Python RK4 (a different step from contact.py's), separation interpolated.
    """
    def acc(s, v):
        sp = max(s, 0.0)
        return -max(0.0, sp ** 1.5 + alpha * sp ** 0.25 * v)

    s, v = 0.0, 1.0
    for _ in range(int(100.0 / h)):
        k1s, k1v = v, acc(s, v)
        k2s, k2v = v + 0.5 * h * k1v, acc(s + 0.5 * h * k1s, v + 0.5 * h * k1v)
        k3s, k3v = v + 0.5 * h * k2v, acc(s + 0.5 * h * k2s, v + 0.5 * h * k2v)
        k4s, k4v = v + h * k3v, acc(s + h * k3s, v + h * k3v)
        sn = s + h / 6.0 * (k1s + 2 * k2s + 2 * k3s + k4s)
        vn = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if sn <= 0.0 and vn < 0.0:
            w = s / (s - sn)
            return -(v + w * (vn - v))
        s, v = sn, vn
    return 0.0


def test_alpha_paper_is_linear_oscillator_restitution():
    """eq. (8): for a linear spring-dashpot, epsilon = exp(-pi eta / sqrt(4 m k - eta^2))."""
    for e in (0.05, 0.1, 0.4, 0.8, 0.99):
        a = C.alpha_paper(e)   # eta = a sqrt(m k)
        assert math.exp(-math.pi * a / math.sqrt(4.0 - a * a)) == pytest.approx(e, rel=1e-12)
    assert C.alpha_paper(0.0) == 2.0   # critical damping, exactly
    assert C.alpha_paper(1.0) == 0.0


@pytest.mark.parametrize("alpha", [0.1417006003907361, 0.56, 1.18, 2.0, 2.78])
def test_restitution_of_alpha_independent_ode(alpha):
    assert C.restitution_of_alpha(alpha) == pytest.approx(_rk4_rebound(alpha), rel=1e-4)


@pytest.mark.parametrize("e", EPS)
def test_alpha_calibrated_inverts_restitution(e):
    assert _rk4_rebound(C.alpha_calibrated(e)) == pytest.approx(e, rel=1e-3)


def test_alpha_calibrated_root_to_1e13_in_few_rebounds(monkeypatch):
    """The calibration's root: the rebound at the returned alpha is e to 1e-13 (its own ODE), from
    e = 0.01 to 0.999, in at most 16 rebounds (regula falsi, Illinois: a bisection to the same
    width takes 51, 0.37 s of a 2-2.5 s warm start)."""
    calls = []
    rebound = C.restitution_of_alpha
    monkeypatch.setattr(C, "restitution_of_alpha", lambda a, h=2e-4: calls.append(a) or rebound(a, h))
    for e in (0.01, 0.1, 0.4, 0.8, 0.999):
        calls.clear()
        a = C.alpha_calibrated.__wrapped__(e)  # (not the lru_cache's copy)
        assert abs(rebound(a) - e) <= 1e-13
        assert len(calls) <= 16, (e, len(calls))


def _binary_restitution(damping, e, v):
    mat = GLASS
    m = sphere_mass(R, mat["density"])
    E, nu = mat["youngs_modulus"], mat["poisson_ratio"]
    th = hertz_theory(m / 2.0, R / 2.0, e_star(E, nu, E, nu), v)
    deck = make_deck(material=mat, radius=R, restitution=e, friction=0.0, damping=damping)
    dt = th["t_c"] / STEPS_PER_CONTACT
    sim = head_on_pair(deck, R, v, gap=v * dt * 10.5)
    sim.set_dt(dt)
    sim.advance(STEPS_PER_CONTACT)
    for _ in range(200):   # run on until the pair has separated
        if pair_overlap(sim, R) < 0.0 and np.all(sim.state.frc == 0.0):
            break
        sim.advance(STEPS_PER_CONTACT // 10)
    else:
        raise AssertionError("the pair did not separate")
    vel = sim.by_id("vel")
    return (vel[1, 0] - vel[0, 0]) / v


@pytest.mark.parametrize("v", SPEEDS)
@pytest.mark.parametrize("e", EPS)
def test_calibrated_restitution_realised(e, v):
    e_real = _binary_restitution("calibrated", e, v)
    assert e_real == pytest.approx(e, rel=0.01)


@pytest.mark.parametrize("v", SPEEDS)
@pytest.mark.parametrize("e", EPS)
def test_paper_restitution_realised(e, v):
    e_real = _binary_restitution("paper", e, v)
    expected = C.restitution_of_alpha(C.alpha_paper(e))
    assert e_real == pytest.approx(expected, rel=0.01)
    # ... and that is not the epsilon asked for (eq. 8 is exact only for a linear spring)
    assert abs(e_real / e - 1.0) > 0.02


# ---- walls ------------------------------------------------------------------------------

G = 9.8
DROP_HEIGHT = 0.05


def _wall_rebound(wall_e, damping="calibrated"):
    """Drop a glass sphere on the floor (released DROP_HEIGHT above it); impact and rebound speeds.

    The free fall is not integrated: the sphere starts just above the floor with the
    free-fall speed sqrt(2 g h); impact and rebound speeds are the velocities of the steps
    just before and just after the contact (g dt ~ 1e-6 of them).
    """
    mat = GLASS
    m = sphere_mass(R, mat["density"])
    v_in = math.sqrt(2.0 * G * DROP_HEIGHT)
    th = hertz_theory(m, R, e_star(mat["youngs_modulus"], mat["poisson_ratio"]), v_in)
    deck = make_deck(material=mat, radius=R, count=1, walls=True, wall_restitution=wall_e,
                     wall_friction=0.0, g=G, damping=damping)
    dt = th["t_c"] / STEPS_PER_CONTACT
    gap = 20.5 * v_in * dt
    sim = make_simulation(deck, np.array([[0.05, 0.05, R + gap]]), np.array([R]),
                          vel=np.array([[0.0, 0.0, -v_in]]))
    sim.set_dt(dt)
    z_prev, v_prev = sim.state.pos[0, 2], sim.state.vel[0, 2]
    v_hit = None
    for _ in range(50 * STEPS_PER_CONTACT):
        sim.advance(1)
        z, vz = sim.state.pos[0, 2], sim.state.vel[0, 2]
        if v_hit is None and z < R:
            v_hit = -v_prev          # the last velocity before the contact
        if v_hit is not None and z >= R:
            return v_hit, vz         # the first velocity after it (force-free but gravity)
        z_prev, v_prev = z, vz
    return v_hit, 0.0   # never left the floor: no rebound


def test_wall_restitution_zero_calibrated():
    v_in, v_out = _wall_rebound(0.0)
    assert v_in == pytest.approx(math.sqrt(2.0 * G * DROP_HEIGHT), rel=1e-3)
    assert v_out < 0.01 * v_in


def test_wall_restitution_zero_paper_is_critical_linear_damping():
    """paper variant, epsilon = 0: alpha = 2 (critical for a linear spring), which on a Hertz
    spring still rebounds with restitution_of_alpha(2)."""
    v_in, v_out = _wall_rebound(0.0, damping="paper")
    assert v_out / v_in == pytest.approx(C.restitution_of_alpha(2.0), rel=0.01)


def test_wall_restitution_one():
    v_in, v_out = _wall_rebound(1.0)
    assert v_out == pytest.approx(v_in, rel=0.01)
