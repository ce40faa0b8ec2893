"""The Coulomb slider converges in dt (model.md sec. 2).

Two quartz grains (R 1 mm) meet at 78 m/s, 30 degrees off the line of centres, e = 0.9,
mu = 0.5: the contact slides, then sticks (chi = (7/2) mu (1 + e) v_n / u_t = 5.8 > 1), so the
grains' tangential velocity after the collision depends on where slip stops.  At 13 and 52
steps a contact it must agree with 416 steps a contact to 3 % and 0.5 % of its change, for both
friction caps.  A slider that tests spring + dashpot against the limit (and resets the spring to
hold it) stops slip at a dt-dependent moment: 37 % and 30 % off at these step counts.
"""
import numpy as np
import pytest

from cratersim.deck import validate
from cratersim.scene import make_simulation

R = 1e-3
DT = 1.7845e-7  # 13 steps in this contact (the peers' dt)


def _after(div, cap, v=78.0, angle=30.0):
    deck = validate({
        "box": {"size": [0.02, 0.02, 0.02]},
        "particles": {"radius": R, "count": 2, "material": "quartz"},
        "materials": {"quartz": {"density": 2650.0, "youngs_modulus": 9.4e10, "poisson_ratio": 0.17}},
        "contact": {"restitution": 0.9, "friction": 0.5, "friction_cap": cap},
        "walls": {"enabled": False},
        "gravity": {"g": 0.0},
        "time": {"dt": DT},
    })
    a = np.radians(angle)
    c = np.full(3, 0.01)
    gap = 0.2 * R
    pos = np.array([c - [R + gap / 2, 0, 0], c + [R + gap / 2, 0, 0]])
    vrel = v * np.array([np.cos(a), np.sin(a), 0.0])
    sim = make_simulation(deck, pos, np.full(2, R), vel=np.array([0.5 * vrel, -0.5 * vrel]))
    sim.set_dt(DT / div)
    sim.prime()
    sim.advance(int(round(3 * gap / v / (DT / div))) + 40 * div)
    return sim.by_id("vel")[0, 1], 0.5 * v * np.sin(a)


@pytest.mark.parametrize("cap", ["elastic", "normal"])
def test_oblique_collision_converges_in_dt(cap):
    ref, v0 = _after(32, cap)
    change = v0 - ref
    assert 0.2 * v0 < change < 0.8 * v0  # friction took a good share, not all of it
    for div, tol in ((1, 0.03), (4, 0.005)):
        v, _ = _after(div, cap)
        assert abs(v - ref) < tol * change, (div, v, ref)
