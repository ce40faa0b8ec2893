"""JKR adhesion (contact.surface_energy = gamma, docs/model.md sec. 7) against the closed forms of
JKR theory (Johnson, Kendall & Roberts 1971), computed here from the analytic relations alone:

    F(a) = 4 E* a^3 / (3 R*) - sqrt(8 pi gamma E* a^3),   d(a) = a^2 / R* - sqrt(2 pi gamma a / E*)

* the pull-off force of a pair pulled apart at a fixed speed (displacement control) is the
  largest tension, F_c = 3/2 pi gamma R*, and the contact breaks at the end of the stable branch,
  d_c = -3 a_c^2 / R* (a_c^3 = pi gamma R*^2 / (8 E*)), at -5/9 F_c; on the way F(d) is JKR's;
* the energy a contact loses in a collision without dashpot is the work of the tension between
  d = 0 and d_c, W = -int_(a_c)^(a_1) F(a) d'(a) da (Gauss-Legendre quadrature here), so a
  head-on pair sticks below v_s = sqrt(2 W / m*) and rebounds above it at sqrt(v^2 - v_s^2);
* the energy budget closes to the integrator's second order with the adhesive energy stored
  and the hysteresis booked as dissipation; a cohesive column stands steeper than a dry one.
"""
import math

import numpy as np
import pytest

from helpers.scenes import make_deck, make_simulation, sphere_mass

SOFT = dict(density=2500.0, youngs_modulus=1.0e7, poisson_ratio=0.2)
R = 1.0e-3            # grain radius: R* = R / 2 for a pair
GAMMA = 0.5           # J/m^2


def _estar(mat=SOFT):
    return 1.0 / (2.0 * (1.0 - mat["poisson_ratio"] ** 2) / mat["youngs_modulus"])


def jkr_closed_forms(reff, est, gam):
    """Pull-off force, break overlap, contact radii (break, zero overlap) and the hysteresis W."""
    ac = (math.pi * gam * reff ** 2 / (8.0 * est)) ** (1.0 / 3.0)
    a1 = (2.0 * math.pi * gam * reff ** 2 / est) ** (1.0 / 3.0)
    C = math.sqrt(2.0 * math.pi * gam / est)
    force = lambda a: 4.0 * est * a ** 3 / (3.0 * reff) - np.sqrt(8.0 * math.pi * gam * est * a ** 3)
    dd = lambda a: 2.0 * a / reff - 0.5 * C / np.sqrt(a)
    x, w = np.polynomial.legendre.leggauss(200)
    a = 0.5 * (a1 - ac) * x + 0.5 * (a1 + ac)
    W = -float(np.sum(w * force(a) * dd(a))) * 0.5 * (a1 - ac)
    d_c = ac * ac / reff - C * math.sqrt(ac)
    return dict(Fc=1.5 * math.pi * gam * reff, d_c=d_c, ac=ac, a1=a1, W=W, force=force, C=C)


def jkr_force_at(d, reff, est, gam):
    """F at overlap d on the stable branch, by bisection on d(a) (independent of the kernels)."""
    cf = jkr_closed_forms(reff, est, gam)
    lo = np.full(np.shape(d), cf["ac"])
    hi = np.full(np.shape(d), 1e3 * cf["a1"] + np.sqrt(reff * np.abs(d)) * 10)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        f = mid * mid / reff - cf["C"] * np.sqrt(mid) - d
        lo = np.where(f < 0, mid, lo)
        hi = np.where(f < 0, hi, mid)
    return cf["force"](0.5 * (lo + hi))


def _pair(v_close, gap, gam=GAMMA, fixed=False, friction=0.0, restitution=1.0):
    """Two equal soft grains on the x axis, surfaces gap apart (negative: overlapping), closing at
    v_close (fixed: both of infinite mass, moved at their speeds: displacement control)."""
    deck = make_deck(material=SOFT, radius=R, count=2, box=(0.1, 0.1, 0.1), restitution=restitution,
                     friction=friction, surface_energy=gam, skin=0.5)
    c = 0.05
    pos = np.array([[c - R - 0.5 * gap, c, c], [c + R + 0.5 * gap, c, c]])
    vel = np.array([[0.5 * v_close, 0.0, 0.0], [-0.5 * v_close, 0.0, 0.0]])
    sim = make_simulation(deck, pos, np.full(2, R), vel=vel)
    if fixed:
        sim.state.invm[:] = 0.0
        sim.state.invI[:] = 0.0
    return sim


def _overlap(sim):
    p = sim.by_id("pos")
    return 2.0 * R - float(p[1, 0] - p[0, 0])


def test_jkr_radius_closed_form_matches_the_root_of_the_jkr_relation():
    """contact._jkr_radius (Ferrari + Cardano / sinh) against bisection, from the break to deep overlaps."""
    from cratersim.kernels.contact import _jkr_radius
    reff, est = 0.5 * R, _estar()
    cf = jkr_closed_forms(reff, est, GAMMA)
    for d in [cf["d_c"] * 0.999999, 0.5 * cf["d_c"], 0.0, 1e-9, -0.1 * cf["d_c"], -10 * cf["d_c"], 1e-5, 1e-4]:
        a = _jkr_radius(d, reff, est, GAMMA)
        assert a * a / reff - cf["C"] * math.sqrt(a) == pytest.approx(d, abs=1e-9 * abs(cf["d_c"]) + 1e-12 * abs(d))
        assert a >= cf["ac"] * (1 - 1e-6), "the stable branch"


def test_pull_off_force_and_break_separation():
    """A pair pulled apart at a fixed speed: the largest tension is 3/2 pi gamma R*, it breaks at
    d_c = -3 a_c^2 / R* at -5/9 of it, and F(d) on the way is JKR's."""
    reff, est = 0.5 * R, _estar()
    cf = jkr_closed_forms(reff, est, GAMMA)
    dc = abs(cf["d_c"])
    dt = 1e-6
    v = dc / (2000 * dt)                                     # 2000 steps per |d_c|
    sim = _pair(-v, -dc, fixed=True)                         # overlapping by |d_c|, receding
    sim.set_dt(dt)
    ds, fs = [], []
    for _ in range(4200):
        sim.advance(1)
        ds.append(_overlap(sim))
        fs.append(float(sim.by_id("frc")[1, 0]))            # the force on j along +x: the normal force
    ds, fs = np.array(ds), np.array(fs)
    held = np.flatnonzero(fs != 0.0)
    assert held[-1] < len(fs) - 100, "it broke"
    last = held[-1]
    assert np.all(fs[last + 1:] == 0.0), "and stays apart"
    assert -fs.min() == pytest.approx(cf["Fc"], rel=1e-6), "pull-off force 3/2 pi gamma R*"
    assert ds[last] >= cf["d_c"] and ds[last + 1] < cf["d_c"], "breaks where the overlap passes d_c"
    assert fs[last] == pytest.approx(float(jkr_force_at(ds[last], reff, est, GAMMA)), rel=1e-5)
    assert abs(fs[last] / cf["Fc"] + 5.0 / 9.0) < 0.05, "at -5/9 F_c (the branch is vertical there)"
    sel = slice(0, last - 50)
    assert np.allclose(fs[sel], jkr_force_at(ds[sel], reff, est, GAMMA), rtol=1e-7, atol=1e-9 * cf["Fc"])
    # hysteresis: once apart, the adhesive energy it held at the break is dissipated; the budget closes
    e = sim.energies()
    assert e["elastic_normal"] == 0.0 and e["contacts"] == 0


@pytest.mark.parametrize("support", ["wall", "body"])
def test_pull_off_from_the_floor_and_from_the_projectile(support):
    """The same at the floor (R* = r, E* = E / (1 - nu^2) on the rigid wall; walls.surface_energy
    follows contact's) and on a fixed large body of radius 4 r (R* = 0.8 r): the largest tension
    is 3/2 pi gamma R*, the break at d_c."""
    nu = SOFT["poisson_ratio"]
    rb = 4.0 * R
    if support == "wall":
        reff, est = R, SOFT["youngs_modulus"] / (1.0 - nu * nu)
    else:
        reff, est = R * rb / (R + rb), _estar()
    cf = jkr_closed_forms(reff, est, GAMMA)
    dc = abs(cf["d_c"])
    dt = 1e-6
    v = dc / (2000 * dt)
    deck = make_deck(material=SOFT, radius=R, count=1, box=(0.1, 0.1, 0.1), restitution=1.0, friction=0.0,
                     surface_energy=GAMMA, skin=0.5, walls=(support == "wall"), wall_restitution=1.0)
    if support == "wall":
        sim = make_simulation(deck, np.array([[0.05, 0.05, R - dc]]), np.array([R]), vel=np.array([[0.0, 0.0, v]]))
        gap = lambda s: R - s.state.pos[0, 2]
    else:
        c = np.array([0.05, 0.05, 0.05])
        p = c + [0.0, 0.0, rb + R - dc]
        sim = make_simulation(deck, np.array([p]), np.array([R]), vel=np.array([[0.0, 0.0, v]]),
                              bodies=[dict(pos=c, vel=np.zeros(3), radius=rb, material=0)])
        sim.state.binvm[0] = 0.0
        sim.state.binvI[0] = 0.0
        gap = lambda s: rb + R - float(np.linalg.norm(s.state.pos[0] - s.state.bpos[0]))
    sim.state.invm[0] = 0.0
    sim.state.invI[0] = 0.0
    sim.set_dt(dt)
    ds, fs = [], []
    for _ in range(4200):
        sim.advance(1)
        ds.append(gap(sim))
        fs.append(float(sim.state.frc[0, 2]))                # the force on the grain, up: repulsive
    ds, fs = np.array(ds), np.array(fs)
    last = np.flatnonzero(fs != 0.0)[-1]
    assert last < len(fs) - 100 and np.all(fs[last + 1:] == 0.0), "it broke"
    assert -fs.min() == pytest.approx(cf["Fc"], rel=1e-6), "pull-off force 3/2 pi gamma R*"
    assert ds[last] >= cf["d_c"] and ds[last + 1] < cf["d_c"], "breaks where the overlap passes d_c"
    sel = slice(0, last - 50)
    assert np.allclose(fs[sel], jkr_force_at(ds[sel], reff, est, GAMMA), rtol=1e-7, atol=1e-9 * cf["Fc"])


def _collide(v, dt_steps=10000, t_max_contacts=20.0):
    """A free head-on pair closing at v (no dashpot, no friction): the final relative speed and
    the energies; sticks: whether the contact held to the end."""
    reff, est = 0.5 * R, _estar()
    m = sphere_mass(R, SOFT["density"])
    ms = 0.5 * m
    # the Hertz contact time at v: the step resolves it with dt_steps steps
    tc = 2.87 * (ms ** 2 / (reff * est ** 2 * v)) ** 0.2
    sim = _pair(v, 1e-3 * R)
    sim.set_dt(tc / dt_steps)
    e0 = sim.energies()
    n_total = int(t_max_contacts * dt_steps)
    done = 0
    while done < n_total:
        sim.advance(200)
        done += 200
        vel = sim.by_id("vel")
        if _overlap(sim) < -0.05 * R and vel[1, 0] - vel[0, 0] > 0:
            break
    vel = sim.by_id("vel")
    return sim, vel[1, 0] - vel[0, 0], e0, sim.energies(), ms


def test_critical_sticking_speed_of_a_head_on_collision():
    reff, est = 0.5 * R, _estar()
    cf = jkr_closed_forms(reff, est, GAMMA)
    m = sphere_mass(R, SOFT["density"])
    vs = math.sqrt(2.0 * cf["W"] / (0.5 * m))
    # below: it sticks (no dashpot: the pair oscillates in contact for ever)
    sim, vout, e0, e1, ms = _collide(0.9 * vs)
    assert e1["contacts"] == 1 and _overlap(sim) > cf["d_c"], "sticks below v_s"
    assert abs(e1["total"] - e0["total"]) < 1e-3 * e0["kinetic"]
    # above: it rebounds at sqrt(v^2 - v_s^2), the hysteresis W dissipated
    for f in (1.1, 1.5, 3.0):
        v = f * vs
        sim, vout, e0, e1, ms = _collide(v)
        assert e1["contacts"] == 0, f"separates at {f} v_s"
        assert vout == pytest.approx(math.sqrt(v * v - vs * vs), rel=5e-3), f"rebound speed at {f} v_s"
        assert e1["dissipated_normal"] == pytest.approx(cf["W"], rel=1e-2), "the hysteresis is the dissipation"
        assert abs(e1["total"] - e0["total"]) < 2e-3 * e0["kinetic"]


def _cohesive_cloud(div=1, gam=GAMMA, seed=3, restitution=0.5, friction=0.5):
    """A soft frictional cloud with dashpots, slow enough to stick, in a walled box under gravity."""
    from helpers.scenes import cloud
    n_side, spacing = 5, 1.01
    a = spacing * 2.0 * R * 1.2
    L = (n_side - 1) * a + 2.0 * R * 1.2 * 1.01
    pos, rad, vel, omg = cloud(n_side, R, 0.2, spacing, 0.05, seed, centre=(L / 2, L / 2, L / 2))
    deck = make_deck(material=SOFT, radius=R, count=len(rad), box=(L, L, 2 * L), restitution=restitution,
                     friction=friction, walls=True, wall_restitution=restitution, wall_friction=friction, g=9.8,
                     radius_spread=0.2,
                     surface_energy=gam, skin=0.5)
    sim = make_simulation(deck, pos, rad, vel=vel, omg=0.1 * omg)
    m = sphere_mass(R, SOFT["density"])
    est = _estar()
    tc = 2.87 * ((0.5 * m) ** 2 / (0.5 * R * est ** 2 * 0.1)) ** 0.2
    sim.set_dt(tc / 40 / div)
    return sim


def test_energy_budget_of_an_adhesive_collision_closes_at_second_order():
    """A head-on pair that rebounds (1.5 v_s, no dashpot): the contact forms with a jump of the
    force to -8/9 F_c and snaps off at -5/9 F_c, yet kinetic + JKR stored + dissipated (the
    hysteresis) is constant to the integrator's second order."""
    reff, est = 0.5 * R, _estar()
    vs = math.sqrt(2.0 * jkr_closed_forms(reff, est, GAMMA)["W"] / (0.5 * sphere_mass(R, SOFT["density"])))
    errs = []
    for steps in (500, 1000, 2000):
        sim, vout, e0, e1, ms = _collide(1.5 * vs, dt_steps=steps)
        assert e1["contacts"] == 0 and e1["dissipated_normal"] > 0.0
        errs.append(abs(e1["total"] - e0["total"]) / e0["kinetic"])
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[0] < 1e-3
    assert np.all(orders > 1.8), f"errors {errs}, observed orders {orders}"


def test_energy_budget_of_a_cohesive_cloud_closes_as_without_adhesion():
    """A soft frictional cloud with dashpots, walls and gravity, its grains sticking: the budget's
    error with adhesion is that of the same scene without it (whose dashpots, booked with the
    predicted full-step velocity, converge here at order 1.4-1.6), at every dt: the adhesion's
    work and stored energy are booked."""
    errs = {}
    for gam in (0.0, GAMMA):
        errs[gam] = []
        for div in (1, 2, 4):
            sim = _cohesive_cloud(div, gam=gam)
            e0 = sim.energies()
            sim.advance(1500 * div)
            e1 = sim.energies()
            if gam:
                s = sim.state
                assert np.count_nonzero(s.hist[: int(s.nstart[s.n]), -1]) > 50, "JKR contacts"
            scale = e0["kinetic"] + e0["rotational"] + abs(e0["potential"] - e1["potential"])
            errs[gam].append(abs(e1["total"] - e0["total"]) / scale)
    dry, coh = np.array(errs[0.0]), np.array(errs[GAMMA])
    assert np.all(coh < 1.5 * dry), f"with adhesion {coh}, without {dry}"
    assert coh[0] < 1e-3 and coh[2] < coh[0] / 5.0, f"errors {coh}"


def test_held_contacts_reach_below_zero_overlap_and_break_beyond():
    """Every contact flagged after a pass holds at an overlap above its break overlap; every pair
    beyond contact that is not flagged carries no history."""
    sim = _cohesive_cloud()
    sim.advance(3000)
    s = sim.state
    reff_c = jkr_closed_forms(0.5 * R * 1.2, _estar(), GAMMA)["d_c"]  # the largest R* breaks the deepest
    npair = int(s.nstart[s.n])
    rows = np.repeat(np.arange(s.n), np.diff(s.nstart[: s.n + 1]))
    cols = s.nj[:npair]
    d = s.rad[rows] + s.rad[cols] - np.linalg.norm(s.pos[cols] - s.pos[rows], axis=1)
    fl = s.hist[:npair, -1] != 0.0
    assert np.any(fl & (d < 0.0)), "some held contacts stretched past zero overlap"
    assert np.all(d[fl] > reff_c * 1.0001)
    assert np.all(s.hist[:npair][~fl] == 0.0)


def _column(gam, n_side=5, n_high=12, t_end=0.35):
    """A lattice column of soft frictional grains on the floor of a wide box, released under
    gravity: a dry column collapses into a low heap, a cohesive one (Bond number F_c / (m g) ~ 10)
    stands.  Returns the final height and the radius holding 90 % of the grains."""
    rng = np.random.default_rng(1)
    a = 2.1 * R
    idx = np.stack(np.meshgrid(np.arange(n_side), np.arange(n_side), np.arange(n_high), indexing="ij"),
                   axis=-1).reshape(-1, 3)
    L = 0.08
    pos = (idx - [0.5 * (n_side - 1), 0.5 * (n_side - 1), 0.0]) * a + [0.5 * L, 0.5 * L, 1.05 * R]
    pos[:, :2] += 0.04 * R * (2.0 * rng.random((len(pos), 2)) - 1.0)
    deck = make_deck(material=SOFT, radius=R, count=len(pos), box=(L, L, 0.05), restitution=0.3, friction=0.5,
                     walls=True, wall_restitution=0.3, wall_friction=0.5, g=9.8, surface_energy=gam, skin=0.5)
    sim = make_simulation(deck, pos, np.full(len(pos), R))
    from cratersim.physics.timestep import time_step
    sim.set_dt(time_step(deck, sim.tables, 0, R, 0.5).dt)
    sim.advance(int(t_end / sim.dt))
    p = sim.state.pos
    rr = np.hypot(p[:, 0] - 0.5 * L, p[:, 1] - 0.5 * L)
    return float(p[:, 2].max() + R), float(np.quantile(rr, 0.9)), sim


def test_cohesive_column_stands_steeper_than_a_dry_one():
    m = sphere_mass(R, SOFT["density"])
    assert 1.5 * math.pi * GAMMA * 0.5 * R / (m * 9.8) > 5, "Bond number"
    h_dry, r_dry, _ = _column(0.0)
    h_coh, r_coh, sim = _column(GAMMA)
    assert h_coh > 1.5 * h_dry, f"height {h_coh:.4f} m cohesive vs {h_dry:.4f} m dry"
    assert h_coh / r_coh > 2.0 * h_dry / r_dry, "steeper"
