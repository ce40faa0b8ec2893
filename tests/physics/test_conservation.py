"""Conservation laws of the closed system (no walls, no gravity): momentum, angular momentum,
Newton's third law, and energy (epsilon = 1, mu = 0) at the integrator's order."""

import numpy as np
import pytest

from helpers.scenes import (GLASS, cloud, e_star, hertz_theory, make_deck, make_simulation,
                            min_gap, momenta, sphere_mass)

R = 1e-3
BOX = (0.04, 0.04, 0.04)
CENTRE = (0.02, 0.02, 0.02)


def _tc(v):
    m = sphere_mass(R, GLASS["density"])
    E, nu = GLASS["youngs_modulus"], GLASS["poisson_ratio"]
    return hertz_theory(m / 2, R / 2, e_star(E, nu, E, nu), v)["t_c"]


def _frictional_cloud(seed=5, rolling=0.0):
    """216 polydisperse grains, touching and overlapping a little, random velocities and spins
    (rolling: contact.rolling_friction)."""
    pos, rad, vel, omg = cloud(6, R, 0.2, 0.96, 1.0, seed, centre=CENTRE)
    assert -0.15 * R < min_gap(pos, rad) < 0.0
    deck = make_deck(material=GLASS, radius=R, count=len(rad), box=BOX, restitution=0.5,
                     friction=0.5, rolling=rolling)
    sim = make_simulation(deck, pos, rad, vel=vel, omg=omg)
    sim.set_dt(_tc(1.0) / 50)
    return sim


def _rolling_at_work(sim):
    """Whether some contact's rolling spring is loaded (history columns 3..5)."""
    s = sim.state
    return s.roll and bool(np.any(s.hist[: int(s.nstart[s.n]), 3:] != 0.0))


def test_linear_momentum_conserved():
    sim = _frictional_cloud()
    about = np.array(CENTRE)
    P0, _, P_scale, _ = momenta(sim, about)
    contacts = 0
    for _ in range(20):
        sim.advance(50)
        contacts += sim.energies()["contacts"]
        P, _, _, _ = momenta(sim, about)
        assert np.abs(P - P0).max() <= 1e-12 * P_scale
    assert contacts > 20, "the cloud must collide"
    assert sim.energies()["dissipated_tangential"] > 0.0, "... with friction at work"


@pytest.mark.parametrize("rolling", [0.0, 0.3])
def test_angular_momentum_conserved(rolling):
    """L = sum m (x - c) x v + I omega, about a fixed point c, orbital and spin together (the
    rolling torques are equal and opposite)."""
    sim = _frictional_cloud(rolling=rolling)
    about = np.array(CENTRE)
    _, L0, _, L_scale = momenta(sim, about)
    worst = 0.0
    rolled = False
    for _ in range(20):
        sim.advance(50)
        rolled = rolled or _rolling_at_work(sim)
        _, L, _, _ = momenta(sim, about)
        worst = max(worst, float(np.abs(L - L0).max()) / L_scale)
    assert worst <= 1e-10, f"relative angular momentum error {worst:.3g}"
    assert rolled == (rolling > 0)


def _sample_forces(seed, nsteps, rolling=0.0):
    """Yield the state after priming and after each of nsteps steps of a frictional cloud."""
    sim = _frictional_cloud(seed=seed, rolling=rolling)
    sim.prime()
    for _ in range(nsteps):
        yield sim.state
        sim.advance(1)


def test_newton_third_law_every_step():
    """The contact forces of a closed system sum to zero (to round-off) at every step."""
    worst = 0.0
    active = 0
    for s in _sample_forces(7, 300):
        f = s.frc
        scale = float(np.abs(f).sum())
        if scale > 0.0:
            active += 1
            worst = max(worst, float(np.abs(f.sum(axis=0)).max()) / scale)
    assert active == 300
    assert worst <= 1e-13, f"sum of contact forces / sum |f| = {worst:.3g}"


@pytest.mark.parametrize("rolling", [0.0, 0.3])
def test_contact_torques_balance_every_step(rolling):
    """... and so do the moments about a fixed point c: sum (x - c) x f + tau = 0.

    This is what conserves angular momentum: the tangential force of a pair must act on
    both grains at one point (the lever arms must add up to the centre distance).
    """
    about = np.array(CENTRE)
    worst = 0.0
    for s in _sample_forces(7, 300, rolling):
        orb = np.cross(s.pos - about, s.frc)
        scale = float(np.linalg.norm(orb, axis=1).sum() + np.linalg.norm(s.trq, axis=1).sum())
        if scale > 0.0:
            worst = max(worst, float(np.abs(orb.sum(axis=0) + s.trq.sum(axis=0)).max()) / scale)
    assert worst <= 1e-12, f"sum of contact moments / scale = {worst:.3g}"


def _energy_error(dt_fraction, t_end_tc=20.0):
    pos, rad, vel, omg = cloud(6, R, 0.1, 0.93, 1.0, 3, centre=CENTRE, spin=False)
    deck = make_deck(material=GLASS, radius=R, count=len(rad), box=BOX, restitution=1.0,
                     friction=0.0)
    sim = make_simulation(deck, pos, rad, vel=vel, omg=omg)
    tc = _tc(1.0)
    dt = tc * dt_fraction
    sim.set_dt(dt)
    e0 = sim.energies()
    sim.advance(int(round(t_end_tc * tc / dt)))
    e1 = sim.energies()
    assert e1["dissipated_normal"] == 0.0 and e1["dissipated_tangential"] == 0.0
    return (e1["total"] - e0["total"]) / e0["total"], e0


def test_energy_error_second_order():
    """epsilon = 1, mu = 0: the relative energy error after a fixed time scales as dt^2."""
    errs = []
    for frac in (1 / 40, 1 / 80, 1 / 160):
        err, e0 = _energy_error(frac)
        errs.append(err)
    assert e0["contacts"] > 100, "a dense cloud: many contacts at the start"
    errs = np.abs(np.array(errs))
    orders = np.log2(errs[:-1] / errs[1:])
    assert errs[0] < 1e-2
    assert np.all((orders > 1.7) & (orders < 2.3)), f"observed orders {orders}"
