"""The Coulomb slider converges in dt (docs/model.md sec. 2).

Two quartz grains (R 1 mm) meet at 78 m/s, 30 degrees off the line of centres, e = 0.9,
mu = 0.5: the contact slides, then sticks (chi = (7/2) mu (1 + e) v_n / u_t = 5.8 > 1), so the
grains' tangential velocity after the collision depends on where slip stops.  At 13 and 52
steps a contact it must agree with 416 steps a contact to 3 % and 0.5 % of its change, for both
friction caps.  A slider that tests spring + dashpot against the limit (and resets the spring to
hold it) stops slip at a dt-dependent moment: 37 % and 30 % off at these step counts.
"""
import pytest

from cratersim.verify.workprecision import oblique_collision

R = 1e-3
DT = 1.7845e-7  # 13 steps in this contact (the peers' dt)


def _after(div, cap, v=78.0, angle=30.0):
    o = oblique_collision(v, angle, 0.9, 0.5, cap, dt=DT / div, r=R, gap=0.2 * R)
    return o["vel"][1], o["vel_before"][1]


@pytest.mark.parametrize("cap", ["elastic", "normal"])
def test_oblique_collision_converges_in_dt(cap):
    ref, v0 = _after(32, cap)
    change = v0 - ref
    assert 0.2 * v0 < change < 0.8 * v0  # friction took a good share, not all of it
    for div, tol in ((1, 0.03), (4, 0.005)):
        v, _ = _after(div, cap)
        assert abs(v - ref) < tol * change, (div, v, ref)
