"""Rolling resistance (contact.rolling_friction, docs/model.md sec. 2): the elastic-plastic
rolling spring's torque M, capped at mu_r R* F_n, against rigid-body closed forms.

* A sphere rolling without slip on the floor, its rolling spring saturated (|M| = mu_r R F_n,
  R* = R for a wall): I dw/dt = -M + R f, m dv/dt = -f, v = w R give dv/dt = -(5/7) mu_r g,
  and it stops after s = (7/10) v0^2 / (mu_r g), every joule dissipated by the rolling torque.
* A sphere at rest on a fixed support sphere, its contact normal at angle theta from the
  vertical (gravity is along -z and walls are axis planes, so the slope is a support sphere):
  friction carries m g sin(theta), the normal m g cos(theta); the moments about its centre
  balance when m g sin(theta) R = |M| <= mu_r R* m g cos(theta): it stays put for
  tan(theta) < mu_r R* / R and rolls off above (R* = R R_s / (R + R_s)).
"""
import math

import numpy as np
import pytest

from cratersim.physics.timestep import time_step
from helpers.scenes import GLASS, make_deck, make_simulation

G = 9.8
SOFT = dict(density=2500.0, youngs_modulus=1.0e8, poisson_ratio=0.2)


def _floor_roller(mur, v0, R=0.005, mu=0.5):
    """A sphere on the floor at its static overlap, rolling without slip at v0 along +x."""
    deck = make_deck(material=GLASS, radius=R, count=1, box=(2.0, 0.1, 0.1), walls=True,
                     wall_restitution=0.0, wall_friction=mu, g=G, rolling=mur)
    m = 4.0 / 3.0 * math.pi * R ** 3 * GLASS["density"]
    E, nu = GLASS["youngs_modulus"], GLASS["poisson_ratio"]
    K = 4.0 / 3.0 * (E / (1.0 - nu * nu)) * math.sqrt(R)  # a rigid wall: E* = E / (1 - nu^2)
    d = (m * G / K) ** (2.0 / 3.0)
    sim = make_simulation(deck, np.array([[0.05, 0.05, R - d]]), np.array([R]),
                          vel=np.array([[v0, 0.0, 0.0]]), omg=np.array([[0.0, v0 / R, 0.0]]))
    sim.set_dt(time_step(deck, sim.tables, 0, R, max(v0, 0.1)).dt)
    return sim, m


def _track(sim, t_end, chunk=200):
    ts, vs, ws, xs = [], [], [], []
    while sim.time < t_end:
        sim.advance(chunk)
        ts.append(sim.time)
        vs.append(sim.state.vel[0, 0])
        ws.append(sim.state.omg[0, 1])
        xs.append(sim.state.pos[0, 0])
    return np.array(ts), np.array(vs), np.array(ws), np.array(xs)


@pytest.mark.parametrize("mur", [0.05, 0.2])
def test_rolling_sphere_decelerates_at_five_sevenths_mu_r_g(mur):
    v0, R = 0.1, 0.005
    sim, m = _floor_roller(mur, v0, R)
    e0 = sim.energies()
    a = 5.0 / 7.0 * mur * G
    t_stop = v0 / a
    ts, vs, ws, xs = _track(sim, 0.9 * t_stop)
    sel = (ts > 0.1 * t_stop) & (ts < 0.85 * t_stop)
    decel = -np.polyfit(ts[sel], vs[sel], 1)[0]
    assert decel == pytest.approx(a, rel=0.01), "dv/dt = -(5/7) mu_r g"
    assert np.allclose(ws[sel] * R, vs[sel], rtol=1e-3, atol=1e-5), "it rolls without slip"
    # the energy: what the sphere lost went into the rolling torque's dissipation at the wall
    e1 = sim.energies()
    lost = (e0["kinetic"] + e0["rotational"]) - (e1["kinetic"] + e1["rotational"])
    assert lost == pytest.approx(0.7 * m * (v0 ** 2 - vs[-1] ** 2), rel=2e-3)
    assert e1["dissipated_wall"] - e0["dissipated_wall"] == pytest.approx(lost, rel=2e-3)
    assert abs(e1["total"] - e0["total"]) < 1e-4 * lost, "the energy budget closes"


def test_rolling_sphere_stops_after_the_closed_form_distance():
    mur, v0, R = 0.2, 0.1, 0.005
    sim, m = _floor_roller(mur, v0, R)
    x0 = sim.state.pos[0, 0]
    t_stop = v0 / (5.0 / 7.0 * mur * G)
    ts, vs, ws, xs = _track(sim, 1.3 * t_stop)
    s = 0.7 * v0 ** 2 / (mur * G)
    assert xs[-1] - x0 == pytest.approx(s, rel=0.01)
    assert abs(vs[-1]) < 1e-3 * v0, "at rest, held by the rolling spring"


def test_without_rolling_friction_it_rolls_on():
    sim, m = _floor_roller(0.0, 0.1)
    ts, vs, ws, xs = _track(sim, 0.02)
    assert vs[-1] == pytest.approx(0.1, rel=1e-4)


def _on_support(tan_theta, mur, support="grain", R=1e-3, Rs=None, mu=1.0):
    """A soft sphere of radius R touching a fixed support (a grain of radius Rs = R, or a large
    body of radius Rs) with its contact normal at angle theta from the vertical, at rest."""
    Rs = Rs or R
    th = math.atan(tan_theta)
    c = np.array([0.05, 0.05, 0.05])
    p = c + (R + Rs) * np.array([math.sin(th), 0.0, math.cos(th)])
    deck = make_deck(material=SOFT, radius=R, count=2, box=(0.1, 0.1, 0.1), restitution=0.3, friction=mu,
                     g=G, rolling=mur, skin=0.5)
    if support == "grain":
        sim = make_simulation(deck, np.array([c, p]), np.array([Rs, R]))
        sim.state.invm[0] = 0.0  # the support stays where it is
        sim.state.invI[0] = 0.0
    else:
        sim = make_simulation(deck, np.array([p]), np.array([R]),
                              bodies=[dict(pos=c, vel=np.zeros(3), radius=Rs, material=0)])
        sim.state.binvm[0] = 0.0
        sim.state.binvI[0] = 0.0
    sim.set_dt(time_step(deck, sim.tables, 0, R, 0.1).dt)
    return sim, p


def _moved(sim, p, t_end):
    sim.advance(int(t_end / sim.dt))
    i = int(np.flatnonzero(sim.state.invm > 0)[0])
    return float(np.linalg.norm(sim.state.pos[i] - p))


@pytest.mark.parametrize("support, Rs", [("grain", 1e-3), ("body", 4e-3)])
def test_sphere_on_a_slope_stays_below_the_critical_angle_and_rolls_above(support, Rs):
    mur, R = 0.4, 1e-3
    crit = mur * (R * Rs / (R + Rs)) / R  # tan(theta_c) = mu_r R* / R
    t = 0.04
    below, p = _on_support(0.9 * crit, mur, support, R, Rs)
    assert _moved(below, p, t) < 0.01 * R, "held by the rolling torque (its spring's elastic turn only)"
    above, p = _on_support(1.1 * crit, mur, support, R, Rs)
    assert _moved(above, p, t) > 0.1 * R, "rolls off"
    free, p = _on_support(0.9 * crit, 0.0, support, R, Rs)
    assert _moved(free, p, t) > 0.5 * R, "without rolling friction it rolls off at the lower angle"


def test_energy_budget_closes_at_second_order_with_rolling_springs():
    """A frictional cloud with rolling resistance, against the walls and the floor: the rolling
    springs' energy and dissipation are booked (elastic_tangential, dissipated_tangential and
    dissipated_wall), so the budget's error is the integrator's, O(dt^2)."""
    from helpers.scenes import walled_cloud
    errs = []
    for div in (1, 2, 4):
        sim = walled_cloud(7, 21, rolling=0.3)
        sim.set_dt(sim.dt / div)
        e0 = sim.energies()
        sim.advance(600 * div)
        e1 = sim.energies()
        assert np.any(sim.state.hist[:, 3:] != 0.0), "rolling springs at work"
        errs.append(abs(e1["total"] - e0["total"]) / (e0["kinetic"] + e0["rotational"] + e0["elastic_normal"]))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[0] < 1e-2
    assert np.all((orders > 1.7) & (orders < 2.3)), f"observed orders {orders}"
