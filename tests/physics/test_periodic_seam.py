"""Periodic sides (box.periodic) against mechanics: a collision across the seam is the collision in
the middle of the box, linear momentum is conserved through contacts across the seams, a grain
sliding on a frictionless floor crosses the seam many times at its own speed."""
import math

import numpy as np
import pytest

from cratersim import kernels as K
from helpers.scenes import make_deck, make_simulation

R = 1e-3
SOFT = dict(density=2500.0, youngs_modulus=1e7, poisson_ratio=0.25)
BOX = (0.0123, 0.0101, 0.0117)
DT = 2e-6


def _pair(shift, periodic, friction):
    """Two grains closing obliquely (spinning, with friction: the tangential spring and torques too),
    their centres shifted by `shift` and wrapped into the box."""
    L = np.array(BOX)
    c = 0.5 * L
    pos = np.array([c + [-1.1 * R, -0.3 * R, 0.2 * R], c + [1.1 * R, 0.3 * R, -0.1 * R]]) + shift
    for ax in periodic:
        k = "xy".index(ax)
        pos[:, k] %= L[k]
    vel = np.array([[0.4, 0.05, -0.02], [-0.3, -0.04, 0.03]])
    omg = np.array([[0.0, 30.0, -20.0], [10.0, 0.0, 5.0]])
    deck = make_deck(material=SOFT, radius=R, count=2, box=BOX, restitution=0.6, friction=friction, skin=0.3,
                     periodic=periodic)
    sim = make_simulation(deck, pos, np.full(2, R), vel=vel, omg=omg)
    sim.set_dt(DT)
    return sim


@pytest.mark.parametrize("periodic,shift", [(("x",), (0.5 * BOX[0], 0.0, 0.0)),
                                            (("y",), (0.0, 0.5 * BOX[1], 0.0)),
                                            (("x", "y"), (0.5 * BOX[0], 0.5 * BOX[1], 0.0))])
@pytest.mark.parametrize("friction", [0.0, 0.5])
def test_collision_across_the_seam_equals_the_collision_in_the_middle(periodic, shift, friction):
    mid = _pair(np.zeros(3), periodic, friction)
    seam = _pair(np.array(shift), periodic, friction)
    x0 = seam.by_id("pos")
    assert any(abs(x0[1, k] - x0[0, k]) > 0.5 * BOX[k] for k in range(2)), "the pair straddles a seam"
    e0 = mid.energies()["kinetic"]
    for sim in (mid, seam):
        sim.advance(2500)  # the contact (~1e-3 s) and beyond
    em = mid.energies()
    assert em["contacts"] == 0 and em["dissipated_normal"] > 1e-3 * e0, "the pair collided and parted"
    es = seam.energies()
    for k in ("kinetic", "rotational", "dissipated_normal", "dissipated_tangential"):
        assert es[k] == pytest.approx(em[k], rel=1e-9, abs=1e-12 * e0), k
    for name in ("vel", "omg") if friction else ("vel",):  # (without friction no spin is integrated)
        assert np.allclose(seam.by_id(name), mid.by_id(name), rtol=1e-9, atol=1e-12), name
    d = seam.by_id("pos") - mid.by_id("pos") - np.array(shift)
    for ax in periodic:
        k = "xy".index(ax)
        d[:, k] -= BOX[k] * np.round(d[:, k] / BOX[k])
    assert np.abs(d).max() < 1e-12


def test_momentum_is_conserved_through_contacts_across_the_seams():
    """A gas of grains in a box periodic in x and y, no gravity, no walls: the total momentum
    stays what it was (to round-off) while grains collide across the seams and cross them."""
    rng = np.random.default_rng(4)
    n = 80
    L = np.array(BOX)
    side = np.array([5, 4, 4])  # a lattice of 80 sites, a grain on each
    cube = L / side
    idx = np.array([(i, j, k) for i in range(side[0]) for j in range(side[1]) for k in range(side[2])])
    rad = R * (1.0 + 0.1 * (2 * rng.random(n) - 1))
    pos = (idx + 0.5) * cube + 0.05 * R * (2 * rng.random((n, 3)) - 1)
    vel = rng.standard_normal((n, 3))
    vel[:, 2] *= 0.2
    deck = make_deck(material=SOFT, radius=R, count=n, box=BOX, restitution=0.7, friction=0.5, skin=0.3,
                     radius_spread=0.1, periodic=("x", "y"), walls=False)
    sim = make_simulation(deck, pos, rad, vel=vel)
    sim.set_dt(DT)
    m = sim.by_id("mass")
    p0 = (m[:, None] * sim.by_id("vel")).sum(0)
    scale = (m[:, None] * np.abs(sim.by_id("vel"))).sum(0)
    crossings = 0
    seam_contacts = 0
    x_prev = sim.by_id("pos")
    for _ in range(60):
        sim.advance(100)
        s = sim.state
        x = sim.by_id("pos")
        crossings += int(np.sum(np.abs(x[:, :2] - x_prev[:, :2]) > 0.5 * L[:2]))
        x_prev = x
        rows = np.repeat(np.arange(s.n), np.diff(s.nstart[: s.n + 1]))
        cols = s.nj[: s.nstart[s.n]]
        d = s.pos[cols] - s.pos[rows]
        raw = np.sqrt((d ** 2).sum(1))
        d[:, :2] -= L[:2] * np.round(d[:, :2] / L[:2])
        touching = np.sqrt((d ** 2).sum(1)) < s.rad[rows] + s.rad[cols]
        seam_contacts += int(np.sum(touching & (raw > 0.5 * min(L[:2]))))
        assert np.all((s.pos[:, :2] >= 0) & (s.pos[:, :2] <= L[:2]))
    p1 = (m[:, None] * sim.by_id("vel")).sum(0)
    print(f"crossings {crossings}, contacts across a seam {seam_contacts}, |dp| / sum m|v| {np.abs(p1 - p0) / scale}")
    assert crossings > 20 and seam_contacts > 10
    assert sim.energies()["dissipated_normal"] > 0
    assert np.all(np.abs(p1 - p0) <= 1e-12 * scale), (p1 - p0) / scale


def test_a_grain_crosses_the_seam_many_times_at_its_speed():
    """A grain sliding along x on a frictionless floor in a box periodic in x: ten box lengths
    later it is in the box, where x0 + v t puts it (mod Lx), at the same speed."""
    v = 0.5
    deck = make_deck(material=SOFT, radius=R, count=1, box=BOX, restitution=0.5, friction=0.0, walls=True,
                     wall_friction=0.0, wall_restitution=0.5, g=9.8, periodic=("x",))
    x0 = 0.3 * BOX[0]
    sim = make_simulation(deck, np.array([[x0, 0.5 * BOX[1], R]]), np.array([R]), vel=np.array([[v, 0.0, 0.0]]))
    sim.set_dt(DT)
    assert int(sim.ip[K.IP_WALLS]) & 0b11 == 0, "no x walls"
    steps = int(math.ceil(10.2 * BOX[0] / v / DT))
    xs = []
    for _ in range(102):
        sim.advance(steps // 102)
        xs.append(float(sim.state.pos[0, 0]))
        assert 0.0 <= xs[-1] <= BOX[0]
    t = sim.step * DT
    assert v * t > 10 * BOX[0]
    assert float(sim.state.vel[0, 0]) == v, "no force along x: the speed is exactly kept"
    assert sim.energies()["wall_contacts"] == 1, "it slides on the floor"
    wraps = int(np.sum(np.diff(xs) < 0))
    assert wraps == int((x0 + v * t) // BOX[0])
    assert float(sim.state.pos[0, 0]) == pytest.approx((x0 + v * t) % BOX[0], abs=1e-9)


def _body_hit(shift, friction):
    """A large body (the projectile's code path) closing on a grain; both shifted by `shift`, the
    grain wrapped into the box (the body is not: it meets the grain's nearest image)."""
    L = np.array(BOX)
    c = 0.5 * L
    g = (c + [1.2 * R, 0.2 * R, 0.1 * R] + shift) % [L[0], L[1], np.inf]
    deck = make_deck(material=SOFT, radius=R, count=1, box=BOX, restitution=0.6, friction=friction,
                     periodic=("x", "y"))
    body = dict(pos=c + [-1.6 * R, 0.0, 0.0] + shift, vel=np.array([0.5, 0.0, 0.0]), radius=1.5 * R, material=0)
    sim = make_simulation(deck, g[None, :], np.array([R]), vel=np.array([[-0.2, 0.0, 0.0]]), bodies=[body])
    sim.set_dt(DT)
    return sim


@pytest.mark.parametrize("friction", [0.0, 0.5])
def test_a_body_meets_a_grain_across_the_seam_as_in_the_middle(friction):
    shift = np.array([0.5 * BOX[0] + 0.4 * R, 0.5 * BOX[1], 0.0])  # the seams between the body and the grain
    mid, seam = _body_hit(np.zeros(3), friction), _body_hit(shift, friction)
    assert seam.state.bpos[0, 0] > BOX[0] - 0.5 * R or seam.state.pos[0, 0] < 2 * R
    for sim in (mid, seam):
        sim.advance(2000)
    em, es = mid.energies(), seam.energies()
    assert em["dissipated_normal"] > 0 and em["body_contacts"] == 0, "they collided and parted"
    assert es["dissipated_normal"] == pytest.approx(em["dissipated_normal"], rel=1e-9)
    assert np.allclose(seam.state.vel, mid.state.vel, rtol=1e-9, atol=1e-12)
    assert np.allclose(seam.state.bvel, mid.state.bvel, rtol=1e-9, atol=1e-12)
    if friction:
        assert np.allclose(seam.state.bomg, mid.state.bomg, rtol=1e-9, atol=1e-9)
