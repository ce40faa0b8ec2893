"""A sphere sliding on the floor: Coulomb friction, then rolling (docs/model.md sec. 2, slider).

Rigid-body theory for a sphere (I = 2/5 m r^2) launched with speed v0 and no spin on a
floor with friction mu: while it slides, dv/dt = -mu g and r domega/dt = (5/2) mu g; it
rolls (omega r = v) from t* = 2 v0 / (7 mu g) on, at v = 5/7 v0.
"""
import math

import numpy as np
import pytest

from cratersim.physics.timestep import time_step
from helpers.scenes import GLASS, e_star, make_deck, make_simulation, sphere_mass

R = 0.01
G = 9.8
MU = 0.3
V0 = 1.0
MAT = GLASS


def _static():
    m = sphere_mass(R, MAT["density"])
    K = 4.0 / 3.0 * e_star(MAT["youngs_modulus"], MAT["poisson_ratio"]) * math.sqrt(R)
    d_static = (m * G / K) ** (2.0 / 3.0)
    k_lin = 1.5 * K * math.sqrt(d_static)          # tangent stiffness at rest
    period = 2.0 * math.pi * math.sqrt(m / k_lin)  # normal oscillation period on the floor
    return m, K, d_static, period


def _floor_grain(vx, wall_e=0.0, dt="auto", overlap=1.0):
    """A glass sphere on the floor at `overlap` times its static Hertz overlap, moving at vx.

    dt "auto": the solver's own time step for closing speeds up to V0 (physics.timestep.time_step);
    a number: that fraction of the normal oscillation period on the floor.
    """
    m, K, d_static, period = _static()
    deck = make_deck(material=MAT, radius=R, count=1, box=(0.5, 0.1, 0.1), walls=True,
                     wall_restitution=wall_e, wall_friction=MU, g=G)
    sim = make_simulation(deck, np.array([[0.05, 0.05, R - overlap * d_static]]), np.array([R]),
                          vel=np.array([[vx, 0.0, 0.0]]))
    if dt == "auto":
        sim.set_dt(time_step(deck, sim.tables, 0, R, V0).dt)
    else:
        sim.set_dt(dt * period)
    return sim, m


def _settle(sim):
    """Advance 40 normal periods on the floor."""
    period = _static()[3]
    sim.advance(int(40 * period / sim.dt))


def _contact_force(sim, m):
    """Force of the floor on the grain: the total force minus gravity."""
    return sim.state.frc[0] + np.array([0.0, 0.0, m * G])


def _slide(sim, t_end, chunk=40):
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
    _settle(sim)
    assert abs(sim.state.vel[0, 2]) < 1e-6
    sim.state.vel[0, 0] = V0
    t0 = sim.time
    t_star = 2.0 * V0 / (7.0 * MU * G)
    ts, vs, ws = _slide(sim, t0 + 1.5 * t_star)
    _check_slide_then_roll(ts, vs, ws, t0)


@pytest.mark.parametrize("dt", ["auto", 1.0 / 50.0])
@pytest.mark.parametrize("wall_e", [0.0, 0.5])
def test_grain_rests_on_floor(wall_e, dt):
    """Static equilibrium: a grain released at 1.5 times the static Hertz overlap comes to rest
    at the static overlap, the floor carrying exactly its weight at every step.

    Run at the solver's own dt and at 50 steps per normal oscillation period on the floor.
    """
    sim, m = _floor_grain(0.0, wall_e=wall_e, dt=dt, overlap=1.5)
    d_static = _static()[2]
    _settle(sim)
    for _ in range(50):
        sim.advance(1)
        fn = _contact_force(sim, m)[2]
        assert fn == pytest.approx(m * G, rel=1e-3), "the floor carries the weight"
        assert R - sim.state.pos[0, 2] == pytest.approx(d_static, rel=1e-3)
        assert abs(sim.state.vel[0, 2]) < 1e-6


@pytest.mark.parametrize("case", ["launched-at-start", "settled-then-nudged"])
def test_coulomb_bound(case):
    """|f_t| <= mu f_n for the floor contact at every step, the initial forces included.

    The slider (docs/model.md sec. 2) bounds the tangential force the contact transmits.  f_n is
    taken as the larger of the total normal force and its elastic part (4/3) E* sqrt(r) d^1.5
    (the digest caps the elastic parts), so only a violation under either reading fails.
    "settled-then-nudged" gives a resting grain 1 mm/s, slow enough that the contact sticks.
    """
    K = _static()[1]
    if case == "launched-at-start":
        sim, m = _floor_grain(V0)
        sim.prime()
    else:
        sim, m = _floor_grain(0.0)
        _settle(sim)
        sim.state.vel[0, 0] = 1e-3
    worst = 0.0
    for k in range(400):
        f = _contact_force(sim, m)
        d = R - sim.state.pos[0, 2]
        f_el = K * max(d, 0.0) ** 1.5
        ft = math.hypot(f[0], f[1])
        if ft > 0.0:
            worst = max(worst, ft / (MU * max(f[2], f_el)))
        sim.advance(1)
    assert worst <= 1.0 + 1e-9, f"tangential force reached {worst:.4g} times mu f_n"
