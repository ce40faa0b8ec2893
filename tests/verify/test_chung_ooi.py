"""Chung & Ooi (2011) particle-level benchmarks (cratersim.verify.chung_ooi), with tolerances.

Each benchmark runs the real solver on one binary impact per sample point (200 steps per Hertz
contact time) and compares with closed forms derived in chung_ooi from first principles:
Hertz theory (tests 1-2), the restitution of the calibrated / 'paper' dashpot (test 3) and
rigid-body impact with Coulomb friction (tests 4-8).  In the gross-sliding regime (chi < 0.75,
chi = (7/2) mu (1+e) v_n / u_t) the rigid-body result is exact for any contact law with a
Coulomb slider; there the DEM must agree with it to 1 %, once the cap on mu times the ELASTIC
normal force is accounted for (kappa, see the module docstring); without that correction the
agreement is only |1 - kappa| (4.3 % at e = 0.5), which the tests check as well (it shows the
model choice).  In the sticking regime (chi > 1) only physically necessary bounds are asserted.

Found (see test5_sticking_no_energy_gain): the tangential spring k_s(d) * d_s with the
stiffness of the current overlap and the displacement of the whole contact creates energy
when the contact sticks (e = 1: kinetic energy gain up to 0.25 % for steel, 0.9 % for
polyethylene; beta = -u'/u up to 1.06 / 1.08 > 1).
"""
import math

import numpy as np
import pytest

from cratersim.physics import contact as PC
from cratersim.verify import chung_ooi as C

SLIDE = 0.75   # chi below this: gross sliding throughout (theory: chi < 1)
STICK = 1.0    # chi above this: the rigid sphere would stick


@pytest.fixture(autouse=True)
def _one_thread():
    import numba
    k = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(k)


# ---- closed forms used by the benchmarks ------------------------------------------------

def test_closed_forms():
    """Hertz impact, damped-contact ODE, stick limit and rigid-body impact sanity."""
    th = C.hertz_impact(1.0, 1.0, 1.0, 1.0)
    assert 0.4 * th["K"] * th["d_max"] ** 2.5 == pytest.approx(0.5)            # energy
    assert th["t_c"] == pytest.approx(2.94328 * th["d_max"], rel=1e-5)         # 2 * 1.47164 d/v
    # the independent RK4 of the damped contact agrees with the package's integrator
    for e in (0.2, 0.5, 0.8):
        a = PC.alpha_calibrated(e)
        e_ode, kappa = C.damped_hertz(a)
        assert e_ode == pytest.approx(e, abs=2e-4)
        assert e_ode == pytest.approx(PC.restitution_of_alpha(a), abs=2e-4)
        assert 0.8 < kappa < 1.0
    assert C.damped_hertz(0.0) == pytest.approx((1.0, 1.0), abs=1e-6)
    # stick limit: a spring with no stiffness passes the slip through unchanged (beta = -1)
    assert C.stick_limit_beta(1e-9) == pytest.approx(-1.0, abs=1e-6)
    # rigid body: a frictionless impact keeps the tangential velocity; a gross slide on a plane
    # changes it by mu (1+e) v_n and omega r by (5/2) mu (1+e) v_n
    n = np.array([0.0, 0.0, -1.0])
    v1, w1, *_ = C.rigid_impact(2.0, 0.5, [3.0, 0, -1.0], np.zeros(3), math.inf, 0, None, None, n, 0.5, 0.1)
    assert v1 == pytest.approx([3.0 - 0.15, 0.0, 0.5])
    assert w1[1] * 0.5 == pytest.approx(2.5 * 0.15)
    # a sticking impact ends rolling: v_t' = 5/7 v_t
    v1, w1, _, _, sl = C.rigid_impact(2.0, 0.5, [0.1, 0, -1.0], np.zeros(3), math.inf, 0, None, None, n, 1.0, 0.5)
    assert not sl and v1[0] == pytest.approx(0.1 * 5 / 7) and w1[1] * 0.5 == pytest.approx(v1[0])


# ---- tests 1-2: elastic normal impacts --------------------------------------------------

@pytest.mark.parametrize("material", C.TEST1["materials"])
def test1_two_spheres_hertz(material):
    """Two identical spheres, 10 m/s each: force = (4/3) E* sqrt(R*) d^1.5 at every step,
    peak force, peak overlap, contact time within 0.1 % of Hertz theory, restitution 1."""
    r = C.normal_impact_spheres(material)
    assert r["curve_error"] < 1e-9
    assert r["peak_force"] == pytest.approx(r["peak_force_theory"], rel=1e-3)
    assert r["peak_overlap"] == pytest.approx(r["peak_overlap_theory"], rel=1e-3)
    assert r["contact_time"] == pytest.approx(r["contact_time_theory"], rel=1e-3)
    assert r["restitution"] == pytest.approx(1.0, abs=1e-4)
    assert r["energy_ratio"] == pytest.approx(1.0, abs=1e-4)
    # loading and unloading follow the same curve: no hysteresis
    d, f = r["overlap"], r["force"]
    k = int(np.argmax(d))
    load = np.interp(0.5 * d[k], d[:k + 1], f[:k + 1])
    unload = np.interp(0.5 * d[k], d[k:][::-1], f[k:][::-1])
    assert load == pytest.approx(unload, rel=1e-6)


@pytest.mark.parametrize("material", C.TEST2["materials"])
def test2_sphere_rigid_plane_hertz(material):
    """Sphere (r = 0.1 m, 0.2 m/s) on a rigid plane: E* = E/(1-nu^2), R* = r, m* = m."""
    r = C.normal_impact_plane(material)
    p = C.MATERIALS[material]
    m = C.sphere_mass(0.1, p["density"])
    th = C.hertz_impact(m, 0.1, p["youngs_modulus"] / (1 - p["poisson_ratio"] ** 2), 0.2)
    assert r["peak_force_theory"] == pytest.approx(th["f_max"])
    assert r["curve_error"] < 1e-9
    assert r["peak_force"] == pytest.approx(th["f_max"], rel=1e-3)
    assert r["peak_overlap"] == pytest.approx(th["d_max"], rel=1e-3)
    assert r["contact_time"] == pytest.approx(th["t_c"], rel=1e-3)
    assert r["restitution"] == pytest.approx(1.0, abs=1e-4)


# ---- test 3: restitution ----------------------------------------------------------------

@pytest.mark.parametrize("material", C.TEST3["materials"])
def test3_restitution(material):
    """Realised vs set restitution, 0.2 ... 1.0, on a rigid plane at 3.9 m/s.

    calibrated: the set e within 0.005; paper: restitution_of_alpha(alpha_paper(e)) within
    0.005, which is NOT the set e for a Hertz contact (shows the model choice: eq. 8 is exact
    for a linear spring only; 0.358 for e = 0.2).
    """
    cal = C.restitution_sweep(material, "calibrated")
    assert np.allclose(cal["realised"], cal["restitution"], atol=5e-3)
    pap = C.restitution_sweep(material, "paper")
    assert np.allclose(pap["realised"], pap["expected"], atol=5e-3)
    lt1 = pap["restitution"] < 1.0
    assert np.all(pap["realised"][lt1] - pap["restitution"][lt1] > 0.02)
    # the expected values are the linear-oscillator alpha: eq. 8 checked independently
    for e in (0.2, 0.6):
        a = PC.alpha_paper(e)
        assert a == pytest.approx(2.0 / math.sqrt(1.0 + (math.pi / math.log(e)) ** 2))


# ---- test 4: oblique impact, constant speed, incidence varied ---------------------------

@pytest.fixture(scope="module", params=C.TEST4["materials"])
def res4(request):
    return C.oblique_incidence(request.param)


def test4_sliding_regime(res4):
    """Gross sliding (incidence >= 45 deg for mu = 0.092, e = 0.98): e_t = 1 - mu (1+e)/tan(theta),
    omega r = (5/2) mu (1+e) v_n, contact-patch rebound angle atan((u_t - 7/2 mu (1+e) v_n)/(e v_n)):
    within 1 % (angle 0.5 deg) of the rigid-body theory (kappa(0.98) = 0.99996 makes the model
    and the plain theory indistinguishable here)."""
    r = res4
    s = r["chi"] < SLIDE
    assert s.sum() >= 3 and np.all(r["sliding"][s])
    for key in ("theory", "model"):
        assert np.allclose(r["e_t"][s], r[f"e_t_{key}"][s], rtol=1e-2)
        assert np.allclose(r["spin"][s], r[f"spin_{key}"][s], rtol=1e-2)
        assert np.allclose(r["rebound_angle"][s], r[f"rebound_angle_{key}"][s], atol=0.5)
    # the e_t of a gross slide, written out
    a = np.radians(r["incidence"][s])
    assert np.allclose(r["e_t"][s], 1 - 0.092 * 1.98 / np.tan(a), rtol=1e-3)
    assert np.allclose(r["normal_restitution"], 0.98, atol=2e-3)


def test4_sticking_bounds(res4):
    """Small incidence (chi > 1): the rigid sphere would end rolling (e_t = 5/7); a compliant
    contact need not.  Necessary: -1 <= e_t <= 1, omega' r <= (5/2) mu (1+e) v_n (Coulomb bounds
    the tangential impulse), no energy gain."""
    r = res4
    st = r["chi"] > STICK
    assert st.sum() >= 3 and not np.any(r["sliding"][st])
    assert np.all(np.abs(r["e_t"][st]) <= 1.0)
    vn_over_v = np.cos(np.radians(r["incidence"]))
    assert np.all(np.abs(r["spin"]) <= 2.5 * 0.092 * 1.98 * vn_over_v * (1 + 1e-9))
    assert np.all(r["energy_ratio"] <= 1.0)
    # in the rigid theory the sticking sphere rolls off with its contact patch at rest
    assert np.allclose(r["rebound_angle_theory"][st], 0.0, atol=1e-9)


def test4_rigid_and_elastic_plane_agree():
    """Only k_s/k_n, mu and e enter the dimensionless contact: rigid plane (E* = E/(1-nu^2)) and
    elastic plane of the same material (E* halved) give the same e_t, spin, rebound angle, up to
    the finite overlap (d/r = 0.3 %)."""
    inc = (15.0, 65.0)
    a = C.oblique_incidence("alumina", incidence=inc, plane="elastic")
    b = C.oblique_incidence("alumina", incidence=inc, plane="rigid")
    for k in ("e_t", "spin", "rebound_angle"):
        assert np.allclose(a[k], b[k], rtol=5e-3, atol=0.05)


# ---- test 5: constant normal speed, tangential speed varied -----------------------------

@pytest.fixture(scope="module", params=C.TEST5["materials"])
def res5(request):
    return C.oblique_tangential_speed(request.param)


def test5_sliding_regime(res5):
    """psi = V_t/(mu V_n) >= 10 (e = 1, mu = 0.3): u_t'/(mu V_n') = psi - 7, omega' r/(mu V_n) = 5,
    e_t = 1 - 2/psi.  e_t within 0.1 %, the slip change within 1 %, the spin within 1 % + d/r
    (the contact point lies on the plane, r - d from the centre; d_max/r = 2.7 % for
    polyethylene)."""
    r = res5
    s = r["chi"] < SLIDE
    assert s.sum() >= 2 and np.all(r["sliding"][s])
    assert np.allclose(r["e_t"][s], 1 - 2.0 / r["psi"][s], rtol=1e-3)
    assert np.allclose(r["psi_out"][s] - r["psi"][s], -7.0, atol=0.07 + 7 * r["d_over_r"][s])
    assert np.allclose(r["spin"][s], 5.0, rtol=1e-2 + r["d_over_r"][s])
    assert np.all(r["spin"][s] <= 5.0)
    assert np.allclose(r["normal_restitution"], 1.0, atol=1e-4)


def test5_sticking_bounds(res5):
    """Sticking regime: -1 <= e_t <= 1 and |omega' r| <= (5/2) mu (1+e) V_n."""
    r = res5
    st = r["chi"] > STICK
    assert st.sum() >= 3
    assert np.all(np.abs(r["e_t"]) <= 1.0)
    assert np.all(np.abs(r["spin"]) <= 2.5 * 2.0 * (1 + 1e-9))


def test5_sticking_no_energy_gain(res5):
    """e = 1: no kinetic-energy gain and -1 <= beta <= 1 (an elastic contact can at most reverse
    the slip).  This failed while the tangential spring was displacement-based with the secant
    k_s of the current overlap (k_s h created energy while the overlap grew: beta 1.06 steel,
    1.08 polyethylene); the spring now keeps its force as k_s grows (kernels._contact)."""
    r = res5
    assert np.all(r["energy_ratio"] <= 1.0 + 1e-6)
    assert np.all(np.abs(r["beta"]) <= 1.0 + 1e-6)


@pytest.mark.parametrize("material", C.TEST5["materials"])
def test5_stick_limit_shows_shear_ratio(material):
    """At vanishing tangential speed (psi = 0.02) and small overlap (V_n = 0.05 m/s) the contact
    sticks: the slip reverses (beta > 0) with less than its incoming energy (beta < 1: the
    spring keeps its force while k_s grows, so k_s/k_n = 1/(2(1+nu)) loaded incrementally
    stores less than it received).  The displacement-based secant spring gave the linear
    no-slip limit stick_limit_beta > 1 here (1.042 steel, 1.051 polyethylene): energy created."""
    r = C.oblique_tangential_speed(material, psi=(0.02,), v_n=0.05)
    assert 0.0 < r["beta"][0] < 1.0
    assert r["beta_stick"] > 1.0  # what the displacement-based spring would give
    nu = C.MATERIALS[material]["poisson_ratio"]
    assert C.shear_ratio_model(nu) == pytest.approx(PC.shear_ratio(nu))


# ---- tests 6-8: constant normal speed, spin varied --------------------------------------

def _check_spin_sliding(r, e=0.5, damping="calibrated"):
    """Gross sliding: beta = kappa chi - 1, tangential velocity and spin changes kappa mu P_n."""
    s = r["chi"] < SLIDE
    assert s.sum() >= 3 and np.all(r["sliding"][s])
    _, kappa = C.damped_hertz(PC.damping_alpha(e, damping))
    # the model (rigid body with the elastic-force cap): within 1 %
    assert np.allclose(r["beta"][s], r["beta_model"][s], atol=0.01)
    assert np.allclose(r["tan_out"][s], r["tan_out_model"][s], rtol=1e-2)
    assert np.allclose(r["vt_out"][s], r["vt_out_model"][s], rtol=1e-2)
    assert np.allclose(r["spin_change"][s], r["spin_change_model"][s], rtol=1e-2 + r["d_over_r"][s])
    # the plain rigid-body theory only to |1 - kappa| + 1 %: the measured tangential impulse
    # is kappa mu P_n, not mu P_n (the Coulomb cap acts on the elastic normal force)
    ratio = r["vt_out"][s] / r["vt_out_theory"][s]
    assert np.allclose(ratio, kappa, atol=5e-3)
    assert np.all(np.abs(ratio - 1.0) > 0.5 * (1.0 - kappa))
    assert np.allclose(r["normal_restitution"], e, atol=2e-3)


def _check_spin_sticking(r):
    st = r["chi"] > STICK
    assert st.sum() >= 2 and not np.any(r["sliding"][st])
    assert np.all(np.abs(r["beta"]) <= 1.0)
    assert np.all(np.abs(r["spin_change"]) <= r["spin_change_bound"] * (1 + 1e-9))
    assert np.all(r["energy_ratio"] <= 1.0)
    # the rigid sphere would roll off (beta = 0); compliance leaves it reversing (beta > 0)
    assert np.allclose(r["beta_theory"][st], 0.0, atol=1e-9)


@pytest.fixture(scope="module", params=C.TEST6["materials"])
def res6(request):
    return C.plane_spin(request.param)


def test6_plane_spin_sliding(res6):
    """Sphere (r = 0.1 m) with spin omega on a rigid plane at 0.2 m/s, e = 0.5, mu = 0.4:
    gross sliding for omega > 4.2 rad/s."""
    _check_spin_sliding(res6)


def test6_plane_spin_sticking(res6):
    _check_spin_sticking(res6)


@pytest.fixture(scope="module", params=C.TEST7["materials"])
def res7(request):
    return C.pair_spin(request.param)


def test7_pair_spin_sliding(res7):
    """Two identical spheres, 0.2 m/s each, both spinning at omega (slip 2 omega r)."""
    _check_spin_sliding(res7)


def test7_pair_spin_sticking(res7):
    _check_spin_sticking(res7)


def test7_symmetry():
    """Sphere 2 ends with minus sphere 1's tangential velocity and the same spin (momentum and
    angular momentum: equal and opposite impulses at the contact point in the middle)."""
    o = C.pair_impact("al_alloy", 0.1, 0.1, 0.2, -0.2, 6.0, 6.0, e=0.5, mu=0.4)
    v, w = o["vel"], o["omg"]
    assert v[1, 2] == pytest.approx(-v[0, 2], rel=1e-9)
    assert v[1, 0] == pytest.approx(-v[0, 0], rel=1e-9)
    assert w[1, 1] == pytest.approx(w[0, 1], rel=1e-9)


@pytest.fixture(scope="module", params=C.TEST8["materials"])
def res8(request):
    return C.unequal_pair_spin(request.param)


def test8_unequal_pair_spin_sliding(res8):
    """Sphere 1 (r = 0.1 m, 0.2 m/s, spin omega) on sphere 2 (r = 0.5 m) at rest."""
    _check_spin_sliding(res8)


def test8_unequal_pair_spin_sticking(res8):
    _check_spin_sticking(res8)


def test8_mass_ratio_matters():
    """With r2 = 2 r1 (m2 = 8 m1) the rigid-body theory (both spheres' masses and inertias) still
    holds in gross sliding, and differs from the sphere-on-plane answer by m*/m1 = 8/9."""
    r = C.unequal_pair_spin("al_alloy", spin=(6.0, 10.0, 21.0), radius2=0.2)
    _check_spin_sliding(r)
    p = C.plane_spin("al_alloy", spin=(6.0, 10.0, 21.0))
    assert np.allclose(r["vt_out"] / p["vt_out"], 8.0 / 9.0, rtol=2e-3)


# ---- run_all and the plots ----------------------------------------------------------------

def test_run_all_and_plots(tmp_path):
    pytest.importorskip("matplotlib")
    res = C.run_all(plots_dir=tmp_path)
    assert set(res) == {f"test{k}" for k in range(1, 9)}
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == [f"chung_ooi_test{k}.png" for k in range(1, 9)]
    assert all((tmp_path / p).stat().st_size > 10_000 for p in pngs)


@pytest.mark.parametrize("kind", ["plane", "pair"])
def test_total_normal_force_cap_is_plain_rigid_body_theory(kind):
    """contact.friction_cap = "normal" (LIGGGHTS, LAMMPS): in gross sliding the tangential
    impulse is mu P_n itself, so tests 6 and 7 meet the plain rigid-body theory (kappa = 1)
    to the offset of the normal law alone; with the elastic cap the same runs stay kappa below."""
    run = C.plane_spin if kind == "plane" else C.pair_spin
    spin = (10.0, 21.0)  # chi 0.34 and 0.16 (plane), lower for the pair: gross sliding
    r = run("al_alloy", spin=spin, cap="normal")
    assert np.all(r["chi"] < SLIDE) and np.all(r["sliding"])
    assert np.allclose(r["vt_out"] / r["vt_out_theory"], 1.0, atol=3e-3)
    assert np.allclose(r["beta"], r["beta_theory"], atol=0.01)
    assert np.allclose(r["beta"], r["beta_model"], atol=0.01)  # the model is the theory here
    _, kappa = C.damped_hertz(PC.damping_alpha(0.5, "calibrated"))
    el = run("al_alloy", spin=spin)
    assert np.allclose(el["vt_out"] / el["vt_out_theory"], kappa, atol=5e-3)
