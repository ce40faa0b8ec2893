"""Head-on elastic collision of two identical Hertz spheres against Hertz theory (docs/model.md sec. 2).

Theory (helpers.scenes.hertz_theory) is derived from energy conservation of the Hertz
spring, not taken from the simulator; the closed forms in cratersim.physics.contact are
checked against it as well.
"""

import numpy as np
import pytest

from cratersim.physics import contact as C
from helpers.scenes import (GLASS, LIMESTONE, crossing_time, e_star, head_on_pair, hertz_theory,
                            make_deck, pair_overlap, record, sphere_mass)

R = 0.01          # grain radius (m)
V_EACH = 10.0     # each sphere moves at 10 m/s towards the other: closing speed 20 m/s
CASES = {"glass": GLASS, "limestone": LIMESTONE}


def _pair_theory(mat):
    m = sphere_mass(R, mat["density"])
    E = mat["youngs_modulus"]
    nu = mat["poisson_ratio"]
    return m, hertz_theory(m / 2.0, R / 2.0, e_star(E, nu, E, nu), 2.0 * V_EACH)


@pytest.mark.parametrize("name", CASES)
def test_closed_forms_match_hertz_theory(name):
    """contact.py's t_c, d_max, F_max and E* equal the independently derived Hertz values."""
    mat = CASES[name]
    E, nu = mat["youngs_modulus"], mat["poisson_ratio"]
    m, th = _pair_theory(mat)
    es = C.effective_modulus(E, nu, E, nu)
    assert es == pytest.approx(E / (2.0 * (1.0 - nu ** 2)), rel=1e-12)
    assert C.hertz_peak_overlap(m / 2, R / 2, es, 2 * V_EACH) == pytest.approx(th["d_max"], rel=1e-9)
    assert C.hertz_peak_force(m / 2, R / 2, es, 2 * V_EACH) == pytest.approx(th["f_max"], rel=1e-9)
    assert C.hertz_contact_time(m / 2, R / 2, es, 2 * V_EACH) == pytest.approx(th["t_c"], rel=1e-6)


@pytest.mark.parametrize("name", CASES)
def test_head_on_elastic_collision(name):
    mat = CASES[name]
    m, th = _pair_theory(mat)
    deck = make_deck(material=mat, radius=R, restitution=1.0, friction=0.0)
    n_per_contact = 500
    dt = th["t_c"] / n_per_contact
    # start with a gap that is not a whole number of steps, so that onset lies between steps
    gap = 2.0 * V_EACH * dt * 37.3
    sim = head_on_pair(deck, R, 2.0 * V_EACH, gap)
    sim.set_dt(dt)
    nsteps = int(37.3 + 1.4 * n_per_contact)

    def force(s):  # the contact force on grain 0 (no gravity, no walls: frc is the contact force)
        return float(np.linalg.norm(s.by_id("frc")[0]))

    t, (ovl, f) = record(sim, nsteps, lambda s: pair_overlap(s, R), force)

    t_on = crossing_time(t, ovl, rising=True)
    t_off = crossing_time(t, ovl, rising=False)
    t_c = t_off - t_on
    assert t_on == pytest.approx(gap / (2.0 * V_EACH), rel=0.01)
    assert ovl.max() == pytest.approx(th["d_max"], rel=0.02), "peak overlap"
    assert f.max() == pytest.approx(th["f_max"], rel=0.02), "peak force"
    assert t_c == pytest.approx(th["t_c"], rel=0.02), "contact duration"
    # the force on the pair is action = -reaction and the collision is elastic (e = 1)
    frc = sim.by_id("frc")
    assert np.all(frc == 0.0), "no force after separation"
    vel = sim.by_id("vel")
    assert vel[0, 0] == pytest.approx(-V_EACH, rel=1e-3)
    assert vel[1, 0] == pytest.approx(V_EACH, rel=1e-3)
    assert vel[0, 0] + vel[1, 0] == pytest.approx(0.0, abs=1e-12 * V_EACH)


def test_head_on_collision_of_two_materials():
    """Glass on limestone: the pair pass takes each pair's constants from the material table
    when the grains are not all of one material (kernels._gather; one material: the batch's
    constant lanes).  Peak overlap, force and contact time against Hertz theory with
    E* = 1 / ((1 - nu1^2) / E1 + (1 - nu2^2) / E2) and m* = m1 m2 / (m1 + m2); momentum."""
    from cratersim.deck import validate
    from cratersim.physics.tables import build_tables
    deck = validate({
        "box": {"size": [0.1, 0.1, 0.1]},
        "particles": {"radius": R, "count": 2, "material": "glass"},
        "materials": {"glass": dict(GLASS), "limestone": dict(LIMESTONE)},
        "contact": {"restitution": 1.0, "friction": 0.0},
        "walls": {"enabled": False},
        "gravity": {"g": 0.0},
    })
    tables = build_tables(deck, ["glass", "limestone"])
    m1, m2 = sphere_mass(R, GLASS["density"]), sphere_mass(R, LIMESTONE["density"])
    es = e_star(GLASS["youngs_modulus"], GLASS["poisson_ratio"], LIMESTONE["youngs_modulus"],
                LIMESTONE["poisson_ratio"])
    th = hertz_theory(m1 * m2 / (m1 + m2), R / 2.0, es, 2.0 * V_EACH)
    dt = th["t_c"] / 500
    gap = 2.0 * V_EACH * dt * 37.3
    sim = head_on_pair(deck, R, 2.0 * V_EACH, gap, mat=np.array([0, 1]), tables=tables)
    sim.set_dt(dt)
    t, (ovl, f) = record(sim, int(37.3 + 1.4 * 500), lambda s: pair_overlap(s, R),
                         lambda s: float(np.linalg.norm(s.by_id("frc")[0])))
    assert sim.fp[11] == 0.0, "two grain materials: the general path"
    assert ovl.max() == pytest.approx(th["d_max"], rel=0.02), "peak overlap"
    assert f.max() == pytest.approx(th["f_max"], rel=0.02), "peak force"
    t_c = crossing_time(t, ovl, rising=False) - crossing_time(t, ovl, rising=True)
    assert t_c == pytest.approx(th["t_c"], rel=0.02), "contact duration"
    v = sim.by_id("vel")
    assert m1 * v[0, 0] + m2 * v[1, 0] == pytest.approx(m1 * V_EACH - m2 * V_EACH, abs=1e-9 * m1 * V_EACH)
    assert v[1, 0] - v[0, 0] == pytest.approx(2.0 * V_EACH, rel=1e-3), "elastic: the closing speed returns"
