"""A spinning grain hitting a large body head-on (the projectile's contact path,
kernels.body_forces), its surface sliding over the body's, against rigid-body impact theory (cratersim.verify.chung_ooi.rigid_impact:
Walton; Maw, Barber & Fawcett): the normal impulse (1 + e) m* v_n, the tangential one kappa mu
times it, and both bodies' velocities and spins from them.  kappa = 1 with the Coulomb limit on
the total normal force (contact.friction_cap = "normal"), kappa(e) of the damped Hertz contact
with the limit on its elastic part (the default); e is the calibrated dashpot's realised one.
The slip comes from the spin, as in Chung & Ooi's tests 6-8, so the centres barely move sideways
and the line of centres stays put (a grain sliding past at 5 m/s turned it enough to change
the normal rebound by 7 %).  Tolerance 0.5 % of the tangential change: with the elastic limit
kappa is realised as 0.953 at 200 steps a contact (0.957 in the limit; verify/chung_ooi.py).
"""
import math

import numpy as np
import pytest

from cratersim.deck import validate
from cratersim.physics.contact import effective_modulus
from cratersim.scene import make_simulation
from cratersim.physics.tables import build_tables
from cratersim.verify import chung_ooi as C

QUARTZ = dict(density=2650.0, youngs_modulus=9.4e10, poisson_ratio=0.17)
ALU = dict(density=2700.0, youngs_modulus=7.0e10, poisson_ratio=0.33)
R, RB = 1e-3, 3e-3
E, MU = 0.5, 0.3
VN, SLIP = 1.0, 5.0  # grain speed, spin x radius: chi = (7/2) mu (1 + e) v_n / u_t = 0.32 (gross sliding)
W = (0.0, 0.0, SLIP / R)  # the contact point (at +x) slides along +y


def _collide(cap):
    deck = validate({
        "box": {"size": [0.04, 0.04, 0.04]},
        "particles": {"radius": R, "count": 1, "material": "quartz"},
        "materials": {"quartz": QUARTZ, "projectile": ALU},
        "contact": {"restitution": E, "friction": MU, "friction_cap": cap},
        "walls": {"enabled": False},
        "gravity": {"g": 0.0},
    })
    tables = build_tables(deck, ["quartz", "projectile"])
    c = 0.02
    pos = np.array([[c - R - RB, c, c]])  # touching the body, approaching along +x
    sim = make_simulation(deck, pos, np.array([R]), vel=np.array([[VN, 0.0, 0.0]]), omg=np.array([W]), tables=tables,
                          bodies=[dict(pos=[c, c, c], vel=[0.0, 0.0, 0.0], radius=RB, material=1)])
    m1 = 4.0 / 3.0 * math.pi * R ** 3 * QUARTZ["density"]
    m2 = 4.0 / 3.0 * math.pi * RB ** 3 * ALU["density"]
    Es = effective_modulus(QUARTZ["youngs_modulus"], QUARTZ["poisson_ratio"], ALU["youngs_modulus"],
                           ALU["poisson_ratio"])
    t_c = C.hertz_impact(m1 * m2 / (m1 + m2), R * RB / (R + RB), Es, VN)["t_c"]
    sim.set_dt(t_c / 200)
    sim.prime()
    touched = False
    for _ in range(2000):
        sim.advance(5)
        gap = float(np.linalg.norm(sim.state.bpos[0] - sim.by_id("pos")[0])) - R - RB
        touched = touched or gap < 0
        if touched and gap > 0:
            break
    else:
        raise AssertionError("the grain did not leave the body")
    return sim, m1, m2


@pytest.mark.parametrize("cap", ["normal", "elastic"])
def test_grain_slides_off_a_body_as_rigid_body_theory(cap):
    sim, m1, m2 = _collide(cap)
    e_m, kappa = C._model_coefficients(E, "calibrated", cap)
    n = np.array([1.0, 0.0, 0.0])
    v1, w1, v2, w2, sliding = C.rigid_impact(m1, R, [VN, 0.0, 0.0], W, m2, RB, None, None, n, e_m, MU, kappa)
    assert sliding
    jt = -v1[1]  # the tangential velocity friction gave the grain (along -y)
    assert jt > 0.05 * SLIP
    got_v1, got_w1 = sim.by_id("vel")[0], sim.by_id("omg")[0]
    assert np.allclose(got_v1, v1, atol=5e-3 * jt), (got_v1, v1)
    assert np.allclose(got_w1 * R, w1 * R, atol=5e-3 * 2.5 * jt), (got_w1, w1)
    assert np.allclose(sim.state.bvel[0], v2, atol=5e-3 * jt * m1 / m2), (sim.state.bvel[0], v2)
    assert np.allclose(sim.state.bomg[0] * RB, w2 * RB, atol=5e-3 * 2.5 * jt * m1 / m2), (sim.state.bomg[0], w2)
    if cap == "elastic":  # kappa < 1 is resolved: the plain theory (kappa = 1) is further off than that
        plain = C.rigid_impact(m1, R, [VN, 0.0, 0.0], W, m2, RB, None, None, n, e_m, MU, 1.0)[0]
        assert abs(got_v1[1] - plain[1]) > 0.02 * jt
