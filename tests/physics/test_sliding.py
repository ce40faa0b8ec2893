"""A sphere sliding on the floor: Coulomb friction, then rolling (model.md sec. 2, slider).

Rigid-body theory for a sphere (I = 2/5 m r^2) launched with speed v0 and no spin on a
floor with friction mu: while it slides, dv/dt = -mu g and r domega/dt = (5/2) mu g; it
rolls (omega r = v) from t* = 2 v0 / (7 mu g) on, at v = 5/7 v0.
"""
import math

import numpy as np
import pytest

from physics_scenes import GLASS, e_star, make_deck, make_simulation, sphere_mass

R = 0.01
G = 9.8
MU = 0.3
V0 = 1.0
MAT = GLASS


def _floor_grain(vx):
    """A glass sphere resting on the floor at its static Hertz overlap, moving at vx along x."""
    m = sphere_mass(R, MAT["density"])
    K = 4.0 / 3.0 * e_star(MAT["youngs_modulus"], MAT["poisson_ratio"]) * math.sqrt(R)
    d_static = (m * G / K) ** (2.0 / 3.0)
    k_lin = 1.5 * K * math.sqrt(d_static)          # tangent stiffness at rest
    period = 2.0 * math.pi * math.sqrt(m / k_lin)  # normal oscillation period on the floor
    deck = make_deck(material=MAT, radius=R, count=1, box=(0.5, 0.1, 0.1), walls=True,
                     wall_restitution=0.0, wall_friction=MU, g=G)
    sim = make_simulation(deck, np.array([[0.05, 0.05, R - d_static]]), np.array([R]),
                          vel=np.array([[vx, 0.0, 0.0]]))
    sim.set_dt(period / 50.0)
    return sim, m


def _contact_force(sim, m):
    """Force of the floor on the grain: the total force minus gravity."""
    return sim.state.frc[0] + np.array([0.0, 0.0, m * G])


def _slide(sim, t_end, chunk=10):
    ts, vs, ws = [sim.time], [sim.state.vel[0, 0]], [sim.state.omg[0, 1]]
    while sim.time < t_end:
        sim.advance(chunk)
        ts.append(sim.time)
        vs.append(sim.state.vel[0, 0])
        ws.append(sim.state.omg[0, 1])
    return np.array(ts), np.array(vs), np.array(ws)


def _check_slide_then_roll(ts, vs, ws, t0):
    t_star = 2.0 * V0 / (7.0 * MU * G)
    sel = (ts > t0 + 0.1 * t_star) & (ts < t0 + 0.9 * t_star)
    decel = -np.polyfit(ts[sel] - t0, vs[sel], 1)[0]
    spin_up = np.polyfit(ts[sel] - t0, ws[sel] * R, 1)[0]
    assert decel == pytest.approx(MU * G, rel=0.03), "sliding deceleration mu g"
    assert spin_up == pytest.approx(2.5 * MU * G, rel=0.03), "spin-up (5/2) mu g / r"
    assert vs[-1] == pytest.approx(5.0 / 7.0 * V0, rel=0.02), "final rolling speed 5/7 v0"
    assert ws[-1] * R == pytest.approx(vs[-1], rel=0.01), "rolling: omega r = v"


def test_slide_from_static_overlap():
    """Started at the static overlap with v0 and no spin."""
    sim, m = _floor_grain(V0)
    t_star = 2.0 * V0 / (7.0 * MU * G)
    ts, vs, ws = _slide(sim, 1.5 * t_star)
    _check_slide_then_roll(ts, vs, ws, 0.0)


def test_slide_after_settling():
    """Settled at rest on the floor first, then launched with v0 (spin still zero)."""
    sim, m = _floor_grain(0.0)
    sim.advance(2000)                              # 40 normal periods: at rest
    assert abs(sim.state.vel[0, 2]) < 1e-6
    sim.state.vel[0, 0] = V0
    t0 = sim.time
    t_star = 2.0 * V0 / (7.0 * MU * G)
    ts, vs, ws = _slide(sim, t0 + 1.5 * t_star)
    _check_slide_then_roll(ts, vs, ws, t0)


@pytest.mark.parametrize("case", ["launched-at-start", "settled-then-nudged"])
def test_coulomb_bound(case):
    """|f_t| <= mu f_n for the floor contact at every step, the initial forces included.

    Coulomb's law bounds the whole tangential force of the contact (spring and dashpot);
    "settled-then-nudged" gives a resting grain 1 mm/s, slow enough that the contact sticks.
    """
    if case == "launched-at-start":
        sim, m = _floor_grain(V0)
        sim.prime()
    else:
        sim, m = _floor_grain(0.0)
        sim.advance(2000)
        sim.state.vel[0, 0] = 1e-3
    worst = 0.0
    for k in range(400):
        f = _contact_force(sim, m)
        ft = math.hypot(f[0], f[1])
        worst = max(worst, ft / (MU * f[2]))
        sim.advance(1)
    assert worst <= 1.0 + 1e-9, f"tangential force reached {worst:.4g} times mu f_n"
