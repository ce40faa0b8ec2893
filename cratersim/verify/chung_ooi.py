"""Chung & Ooi (Granular Matter 13, 643-656, 2011): the eight particle-level DEM benchmarks.

Each benchmark is one or a few binary impacts (sphere-sphere or sphere-plane) run with the real
solver (cratersim.scene.make_simulation, the compiled kernels) and compared with closed forms
derived here from first principles, never with numbers the simulator printed:

1. elastic normal impact of two identical spheres (r = 10 mm, 10 m/s each; glass, limestone):
   force-overlap curve, peak force, peak overlap and contact time against Hertz theory;
2. elastic normal impact of a sphere on a rigid plane (r = 0.1 m, 0.2 m/s; Al alloy, Mg alloy);
3. normal impact on a rigid plane with restitution 0.2 ... 1.0 (r = 2.5 mm, 3.9 m/s; alumina,
   cast iron), for both dashpot calibrations;
4. oblique impact on a plane at constant speed 3.9 m/s, incidence 5-85 deg (alumina, Al alloy;
   r = 2.5 mm, e = 0.98, mu = 0.092): tangential restitution, rebound spin, rebound angle;
5. oblique impact on a rigid plane at constant normal speed 5 m/s, varying tangential speed
   (steel, polyethylene; r = 10 um, e = 1, mu = 0.3);
6. impact on a rigid plane at constant normal speed 0.2 m/s with varying initial spin
   (Al alloy, nylon; r = 0.1 m, e = 0.5, mu = 0.4);
7. two identical spheres (r = 0.1 m, 0.2 m/s each) with varying spin (Al alloy, copper;
   e = 0.5, mu = 0.4), spun so that their surfaces slide against each other at 2 omega r;
8. a spinning sphere (r1 = 0.1 m, 0.2 m/s) on a larger sphere at rest (r2 = 0.5 m, as in the
   public PySPH reproduction; the paper's r2 was not available to check), Al alloy and nylon.

Definitions follow the paper and the Yade / Kratos suites (contact-patch quantities): with n the
unit normal from sphere 1 to the other body and u the velocity of sphere 1's contact point
relative to the other body's,
    tangential restitution  e_t   = v_t' / v_t        (centre velocity along the slip)
    rebound angle           theta' = atan(u_t' / v_n') (contact patch; "centre": atan(v_t'/v_n'))
    beta                    = -u_t' / u_t              (tests 6, 8; -1: unchanged, 0: rolling)
    chi                     = (7/2) mu (1 + e) v_n / u_t  (chi < 1: gross sliding in theory)
Spins are reported in the "rolling sense" omega . (e_slip x n): friction always raises it.

Theory (rigid-body impact with Coulomb friction; Walton; Maw, Barber & Fawcett 1976; Wu, Thornton
& Li 2009).  For spheres the inverse tangential effective mass of the contact is
B = 1/m1 + 1/m2 + r1^2/I1 + r2^2/I2 = (7/2) A with A = 1/m1 + 1/m2, so gross sliding holds for
chi < 1 for every pair of spheres and for a sphere on a plane alike.  Then the slip changes by
(7/2) mu (1 + e) v_n and each sphere's centre by mu P_n / m (P_n the normal impulse), e.g. on a
plane  v_t' = v_t - mu (1+e) v_n  and  omega' r = omega r + (5/2) mu (1+e) v_n.  For chi > 1 a
rigid sphere ends rolling (beta = 0, e_t = 5/7 without initial spin); a compliant contact does not
(Maw et al.), so there only bounds that any correct contact law obeys are asserted: no energy gain,
-1 <= beta <= 1, -1 <= e_t <= 1, |Delta(omega r)| <= (5/2) mu (1+e) v_n (Coulomb bounds the
tangential impulse by mu times the normal impulse).

What the benchmarks show about this model (cratersim.kernels._contact):

* Normal contact (tests 1-3): Hertz force-overlap to round-off, peak force, peak overlap and
  contact time within 2e-5 of theory at 200 steps per contact; the calibrated dashpot realises
  the set restitution within 5e-4, the 'paper' one (eq. 8, exact for a linear spring only)
  realises restitution_of_alpha(alpha_paper(e)), e.g. 0.358 for e = 0.2, 0.826 for e = 0.8.
* Coulomb cap on mu times the ELASTIC normal force, not the total one.  In gross sliding the
  tangential impulse is therefore mu * integral(f_el dt) = kappa(e) mu P_n, with
  kappa = integral(f_el) / integral(f_n) of the damped Hertz contact (damped_hertz, from the
  dimensionless contact ODE): kappa = 1 for e = 1, 0.99996 for e = 0.98, 0.957 (calibrated) or
  0.973 (paper) for e = 0.5, 0.82 for e = 0.2 (calibrated).  Tests 4-8 agree with the rigid-body
  theory with kappa to better than 1 % and with the plain rigid-body theory (kappa = 1) only to
  |1 - kappa| (4.3 % of the slip change at e = 0.5, tests 6-8).  Part of the elastic impulse is
  delivered after the clamped total normal force has dropped to zero (the sphere is already
  separating with d > 0): friction then acts with no normal force.  The dashpot is driven by
  the half-step velocity, so the elastic/viscous split of the normal impulse converges only to
  first order in dt: at 200 steps per contact kappa(0.5) is realised as 0.953 (0.957 in the
  limit), which is the 0.35 % offset of tests 6-8 against the kappa theory.  With
  contact.friction_cap = "normal" (mu times the total normal force, LIGGGHTS' and LAMMPS'
  limit; plane_impact / pair_impact / plane_spin / pair_spin take cap=) kappa = 1: tests 6 and 7
  then meet the plain rigid-body theory within 0.3 % (tests/verify/test_chung_ooi.py).
* Slip is decided on the spring's force alone (the paper's rule); the spring + dashpot force
  of a sticking contact is cut to the limit along itself, so Coulomb bounds the whole force.
* No tangential dashpot while sliding: the gross-sliding results carry no trace of the
  tangential damping (they are the kappa theory above for e = 0.5 as for e = 1).
* k_s / k_n = 1 / (2 (1 + nu)) (the shear-to-Young's ratio, secant k_n) instead of Mindlin's
  no-slip tangent ratio 2 (1 - nu) / (2 - nu) (in secant terms 8 G* a / (4/3 E* a) =
  3 (1-nu)/(2-nu)): the tangential spring is about 3x softer than Mindlin's.  The sliding regime
  does not depend on it, the sticking regime does: with no slip the slip displacement obeys
  x'' = -lambda d^(1/2) x against the normal d'' = -d^(3/2), lambda = (7/2) k_s/k_n, and the
  rebound ratio beta_inf = -u'/u at vanishing tangential speed follows from that ODE
  (stick_limit_beta): 1.042 for steel (nu = 0.30), 1.051 for polyethylene (0.40) with this
  model; -0.95 and -0.81 with the Mindlin-equivalent secant ratio (the spring would go through
  a further half oscillation).  Test 5 at small v_t / (mu v_n) reproduces beta_inf of the model
  (at small overlaps; the contact point sits on the plane, at r - d from the centre, which at
  test 5's own d_max/r = 0.65 % (steel) and 2.7 % (polyethylene) lowers the spin change by
  about d/r and raises beta to 1.051 and 1.082).
* With a purely displacement-based spring (f_s = k_s(d) d_s, k_s at the current overlap, d_s
  integrated over the contact, docs/model.md eq. 2 read literally) beta_inf > 1: the contact
  returns more tangential energy than it received, since dE_s/dt = f_s . v_s + (dk_s/dt)
  d_s^2 / 2 and k_s stiffens a stretched spring while the overlap grows (test 5 at e = 1
  measured a kinetic-energy GAIN of 0.25 % steel, 0.9 % polyethylene).  cratersim therefore
  keeps the spring's force, not its displacement, while the overlap grows (d_s *=
  k_s(old)/k_s(new) on loading, Mindlin-Deresiewicz / Thornton style; kernels._contact):
  sticking impacts now rebound with beta = 0.83 (steel) and never gain energy (tested).
* Because only k_s/k_n, mu and e enter the dimensionless contact, a sphere on a rigid plane and
  on an elastic plane of its own material (E* halved) give the same tangential restitution,
  spin and rebound angle up to the finite-overlap lever arm (test 4 checks it).

Every function returns plain dicts of numpy arrays (and floats) for a `cratersim verify`
command to tabulate and plot; run_all() runs everything (a few seconds once compiled).
"""
from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np

# ---- materials of the paper (E in Pa, density in kg/m^3) ---------------------------------

MATERIALS = {
    "glass": dict(youngs_modulus=4.8e10, poisson_ratio=0.20, density=2800.0),
    "limestone": dict(youngs_modulus=2.0e10, poisson_ratio=0.25, density=2500.0),
    "al_alloy_t2": dict(youngs_modulus=7.0e10, poisson_ratio=0.30, density=2699.0),  # test 2
    "mg_alloy": dict(youngs_modulus=4.0e10, poisson_ratio=0.35, density=1800.0),
    "alumina": dict(youngs_modulus=3.8e11, poisson_ratio=0.23, density=4000.0),
    "cast_iron": dict(youngs_modulus=1.0e11, poisson_ratio=0.25, density=7000.0),
    "al_alloy": dict(youngs_modulus=7.0e10, poisson_ratio=0.33, density=2700.0),  # tests 4, 6-8
    "steel": dict(youngs_modulus=2.08e11, poisson_ratio=0.30, density=7850.0),
    "polyethylene": dict(youngs_modulus=1.0e9, poisson_ratio=0.40, density=1400.0),
    "nylon": dict(youngs_modulus=2.5e9, poisson_ratio=0.40, density=1000.0),
    "copper": dict(youngs_modulus=1.2e11, poisson_ratio=0.35, density=8900.0),
}

STEPS_PER_CONTACT = 200  # dt = elastic Hertz contact time / this

# the test definitions: materials, sizes, speeds, coefficients, sample points
TEST1 = dict(materials=("glass", "limestone"), radius=0.010, speed=10.0)
TEST2 = dict(materials=("al_alloy_t2", "mg_alloy"), radius=0.10, speed=0.2)
TEST3 = dict(materials=("alumina", "cast_iron"), radius=0.0025, speed=3.9,
             restitution=(0.2, 0.4, 0.6, 0.8, 1.0))
TEST4 = dict(materials=("alumina", "al_alloy"), radius=0.0025, speed=3.9, restitution=0.98,
             friction=0.092, incidence=(5.0, 15.0, 25.0, 45.0, 65.0, 85.0))
TEST5 = dict(materials=("steel", "polyethylene"), radius=1.0e-5, normal_speed=5.0, restitution=1.0,
             friction=0.3, psi=(0.2, 1.0, 3.0, 6.0, 10.0, 14.0, 20.0))  # psi = v_t / (mu v_n)
TEST6 = dict(materials=("al_alloy", "nylon"), radius=0.10, normal_speed=0.2, restitution=0.5,
             friction=0.4, spin=(0.5, 1.5, 3.0, 6.0, 10.0, 21.0))
TEST7 = dict(materials=("al_alloy", "copper"), radius=0.10, speed=0.2, restitution=0.5,
             friction=0.4, spin=(0.5, 1.5, 3.0, 6.0, 10.0, 21.0))
TEST8 = dict(materials=("al_alloy", "nylon"), radius=0.10, radius2=0.50, speed=0.2, restitution=0.5,
             friction=0.4, spin=(0.5, 1.5, 3.0, 6.0, 10.0, 21.0))


# ---- closed forms --------------------------------------------------------------------------

def sphere_mass(r: float, rho: float) -> float:
    return 4.0 / 3.0 * math.pi * r ** 3 * rho


def e_star(E1: float, nu1: float, E2: float | None = None, nu2: float | None = None) -> float:
    """Hertz effective modulus 1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2 (E2 None: rigid partner)."""
    s = (1.0 - nu1 ** 2) / E1
    if E2 is not None:
        s += (1.0 - nu2 ** 2) / E2
    return 1.0 / s


#: int_0^1 du / sqrt(1 - u^(5/2)) = Gamma(2/5) sqrt(pi) / (5/2 Gamma(9/10))
HERTZ_TIME_INTEGRAL = math.gamma(0.4) * math.sqrt(math.pi) / (2.5 * math.gamma(0.9))


def hertz_impact(m_eff: float, R_eff: float, E_eff: float, v: float) -> dict:
    """Elastic Hertz impact at closing speed v, from energy conservation.

    F = K d^(3/2), K = (4/3) E* sqrt(R*);  (1/2) m* v^2 = (2/5) K d_max^(5/2);
    t_c = 2 (d_max / v) int_0^1 du / sqrt(1 - u^(5/2)).
    """
    K = 4.0 / 3.0 * E_eff * math.sqrt(R_eff)
    d_max = (5.0 * m_eff * v * v / (4.0 * K)) ** 0.4
    return dict(K=K, d_max=d_max, f_max=K * d_max ** 1.5, t_c=2.0 * d_max / v * HERTZ_TIME_INTEGRAL)


def _rk4(f, y, h):
    k1 = f(y)
    k2 = f([a + 0.5 * h * b for a, b in zip(y, k1)])
    k3 = f([a + 0.5 * h * b for a, b in zip(y, k2)])
    k4 = f([a + h * b for a, b in zip(y, k3)])
    return [a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(y, k1, k2, k3, k4)]


@lru_cache(maxsize=64)
def damped_hertz(alpha: float, h: float = 1e-3) -> tuple[float, float]:
    """(restitution, kappa) of the damped Hertz contact s'' = -max(0, s^1.5 + alpha s^0.25 s').

    The dimensionless form of the kernels' normal law (secant Hertz spring, dashpot
    alpha sqrt(m* k_n), no attraction), s(0) = 0, s'(0) = 1, integrated here independently of
    cratersim.physics.contact (plain RK4).  kappa = int s^1.5 dt / (1 + e): the elastic normal
    impulse, on which the Coulomb cap acts, over the total normal impulse; the elastic part
    keeps acting after the clamped total force is zero, until s returns to 0.
    """
    def f(y):
        s, v, _ = y
        sp = max(s, 0.0)
        return [v, -max(0.0, sp ** 1.5 + alpha * sp ** 0.25 * v), sp ** 1.5]

    y = [0.0, 1.0, 0.0]
    for _ in range(int(100.0 / h)):
        yn = _rk4(f, y, h)
        if yn[0] <= 0.0 and yn[1] < 0.0:
            w = y[0] / (y[0] - yn[0])
            e = -(y[1] + w * (yn[1] - y[1]))
            J = y[2] + w * (yn[2] - y[2])
            return e, J / (1.0 + e)
        y = yn
    return 0.0, 1.0


@lru_cache(maxsize=64)
def stick_limit_beta(ratio: float, h: float = 1e-3) -> float:
    """beta = -u'/u of an elastic contact that never slips, for k_s = ratio * k_n (secant).

    Normal: d'' = -d^1.5; slip displacement: x'' = -lambda d^0.5 x with lambda = (7/2) ratio
    (B / A = 7/2 for spheres); d(0) = x(0) = 0, d'(0) = x'(0) = 1; beta = -x'(end).
    """
    lam = 3.5 * ratio

    def f(y):
        d, dv, x, xv = y
        dp = max(d, 0.0)
        return [dv, -dp ** 1.5, xv, -lam * math.sqrt(dp) * x]

    y = [0.0, 1.0, 0.0, 1.0]
    for _ in range(int(100.0 / h)):
        yn = _rk4(f, y, h)
        if yn[0] <= 0.0 and yn[1] < 0.0:
            w = y[0] / (y[0] - yn[0])
            return -(y[3] + w * (yn[3] - y[3]))
        y = yn
    return float("nan")


def shear_ratio_model(nu: float) -> float:
    """k_s / k_n of cratersim: 1 / (2 (1 + nu))."""
    return 1.0 / (2.0 * (1.0 + nu))


def shear_ratio_mindlin_secant(nu: float) -> float:
    """Mindlin's no-slip k_t = 8 G* a over the secant Hertz k_n = (4/3) E* a (like materials)."""
    return 3.0 * (1.0 - nu) / (2.0 - nu)


def rigid_impact(m1, r1, v1, w1, m2, r2, v2, w2, n, e, mu, kappa=1.0):
    """Rigid-body impact of sphere 1 on sphere 2 (m2 = inf: a fixed plane) with Coulomb friction.

    n: unit normal from 1 to 2.  Normal impulse P_n = (1 + e) m* v_n; tangential impulse
    opposing the contact-point slip, |J_t| = min(|u_t| / B, kappa mu P_n) (stick or gross slide;
    kappa < 1 models a cap on a fraction kappa of the normal impulse).  I = (2/5) m r^2.
    Returns v1', w1', v2', w2', sliding.
    """
    n = np.asarray(n, float)
    v1 = np.asarray(v1, float); w1 = np.asarray(w1, float)
    v2 = np.zeros(3) if v2 is None else np.asarray(v2, float)
    w2 = np.zeros(3) if w2 is None else np.asarray(w2, float)
    wall = not math.isfinite(m2)
    I1 = 0.4 * m1 * r1 * r1
    A = 1.0 / m1 + (0.0 if wall else 1.0 / m2)
    B = A + r1 * r1 / I1
    if not wall:
        I2 = 0.4 * m2 * r2 * r2
        B += r2 * r2 / I2
    u = v1 + np.cross(w1, r1 * n) - (v2 + (np.zeros(3) if wall else np.cross(w2, -r2 * n)))
    un = float(u @ n)  # > 0: approaching
    ut = u - un * n
    Pn = (1.0 + e) * un / A
    s = float(np.linalg.norm(ut))
    sliding = s > kappa * mu * Pn * B
    Jt = ut / B if not sliding else kappa * mu * Pn * ut / s
    J1 = -Pn * n - Jt  # impulse on sphere 1
    v1n = v1 + J1 / m1
    w1n = w1 + np.cross(r1 * n, J1) / I1
    if wall:
        return v1n, w1n, v2, w2, bool(sliding)
    v2n = v2 - J1 / m2
    w2n = w2 + np.cross(-r2 * n, -J1) / I2
    return v1n, w1n, v2n, w2n, bool(sliding)


# ---- simulations -------------------------------------------------------------------------

def _props(material):
    return dict(MATERIALS[material]) if isinstance(material, str) else dict(material)


def _deck(props, r_max, box, *, e, mu, damping, walls, plane_material=False, cap="elastic"):
    from cratersim.deck import validate
    return validate({
        "box": {"size": [box, box, box]},
        "particles": {"radius": r_max, "count": 1, "material": "m"},
        "materials": {"m": props},
        "contact": {"restitution": e, "friction": mu, "damping": damping, "friction_cap": cap},
        "walls": {"enabled": walls, "restitution": e, "friction": mu,
                  "material": "m" if plane_material else None},
        "gravity": {"g": 0.0},
    })


def _kinetic(m, I, v, w):
    return float(0.5 * np.dot(m, np.einsum("ij,ij->i", v, v)) + 0.5 * np.dot(I, np.einsum("ij,ij->i", w, w)))


def _run(deck, pos, radii, vel, omg, t_c, steps, gap, record, normal):
    """Advance from first touch until the bodies separate; optionally record force-overlap."""
    from cratersim.scene import make_simulation
    sim = make_simulation(deck, pos, radii, vel=vel, omg=omg)
    dt = t_c / steps
    sim.set_dt(dt)
    m = sim.by_id("mass")
    I = 0.4 * m * radii ** 2
    ke0 = _kinetic(m, I, vel, omg)
    t, d, f = [0.0], [0.0], [0.0]
    chunk = 1 if record else max(1, steps // 20)
    n_max = 50 * steps
    done = 0
    while done < n_max:
        sim.advance(chunk)
        done += chunk
        g = gap(sim)
        if record:
            t.append(sim.time)
            d.append(-g)
            f.append(float(np.dot(sim.by_id("frc")[0], normal)))
        if g > 0.0:
            break
    else:
        raise RuntimeError("the bodies did not separate")
    v, w = sim.by_id("vel"), sim.by_id("omg")
    out = dict(vel=v, omg=w, mass=m, dt=dt, t_c=t_c, steps=done,
               energy_ratio=_kinetic(m, I, v, w) / ke0)
    if record:
        out.update(t=np.array(t), overlap=np.array(d), force=np.array(f))
    return out


def plane_impact(material, r, v_n, v_t=0.0, spin=0.0, *, e=1.0, mu=0.0, damping="calibrated",
                 plane="rigid", steps=STEPS_PER_CONTACT, record=False, cap="elastic") -> dict:
    """One sphere hitting the floor (z = 0), touching at the start.

    Centre velocity (v_t, 0, -v_n), spin (0, spin, 0) (spin < 0 moves the contact point along +x).
    plane: "rigid" (no wall material) or "elastic" (a wall of the sphere's own material).
    cap: contact.friction_cap.  dt = t_c / steps with t_c the elastic Hertz contact time at v_n.
    """
    p = _props(material)
    E, nu = p["youngs_modulus"], p["poisson_ratio"]
    Es = e_star(E, nu) if plane == "rigid" else e_star(E, nu, E, nu)
    m = sphere_mass(r, p["density"])
    th = hertz_impact(m, r, Es, v_n)
    box = 40.0 * r
    deck = _deck(p, r, box, e=e, mu=mu, damping=damping, walls=True, plane_material=(plane != "rigid"), cap=cap)
    pos = np.array([[0.5 * box, 0.5 * box, r]])
    vel = np.array([[v_t, 0.0, -v_n]])
    omg = np.array([[0.0, spin, 0.0]])
    out = _run(deck, pos, np.array([r]), vel, omg, th["t_c"], steps,
               lambda s: s.by_id("pos")[0, 2] - r, record, np.array([0.0, 0.0, 1.0]))
    out.update(theory=th, E_eff=Es, radius=r, n=np.array([0.0, 0.0, -1.0]), v0=vel[0], w0=omg[0])
    return out


def pair_impact(material, r1, r2, v1, v2, w1=0.0, w2=0.0, *, e=1.0, mu=0.0, damping="calibrated",
                steps=STEPS_PER_CONTACT, record=False, cap="elastic") -> dict:
    """Sphere 1 (left) and sphere 2 (right) on the x axis, touching, no walls.

    Centre velocities (v1, 0, 0) and (v2, 0, 0); spins (0, w1, 0), (0, w2, 0): equal w1 = w2
    make the two surfaces slide against each other at (r1 w1 + r2 w2) at the contact.
    """
    p = _props(material)
    E, nu = p["youngs_modulus"], p["poisson_ratio"]
    Es = e_star(E, nu, E, nu)
    m1, m2 = sphere_mass(r1, p["density"]), sphere_mass(r2, p["density"])
    th = hertz_impact(m1 * m2 / (m1 + m2), r1 * r2 / (r1 + r2), Es, v1 - v2)
    rmax = max(r1, r2)
    box = 10.0 * (r1 + r2)
    c = 0.5 * box
    deck = _deck(p, rmax, box, e=e, mu=mu, damping=damping, walls=False, cap=cap)
    pos = np.array([[c - r1, c, c], [c + r2, c, c]])
    vel = np.array([[v1, 0.0, 0.0], [v2, 0.0, 0.0]])
    omg = np.array([[0.0, w1, 0.0], [0.0, w2, 0.0]])

    def gap(s):
        x = s.by_id("pos")
        return float(np.linalg.norm(x[1] - x[0])) - r1 - r2

    out = _run(deck, pos, np.array([r1, r2]), vel, omg, th["t_c"], steps, gap, record,
               np.array([-1.0, 0.0, 0.0]))
    out.update(theory=th, E_eff=Es, radius=(r1, r2), n=np.array([1.0, 0.0, 0.0]), v0=vel, w0=omg)
    return out


# ---- contact-patch quantities ------------------------------------------------------------

def _slip(v1, w1, r1, n, v2=None, w2=None, r2=0.0):
    u = np.asarray(v1) + np.cross(w1, r1 * n)
    if v2 is not None:
        u = u - (np.asarray(v2) + np.cross(w2, -r2 * n))
    return u


def _patch(n, r1, v1, w1, v1f, w1f, v2=None, w2=None, v2f=None, w2f=None, r2=0.0):
    """Contact-patch quantities before/after for sphere 1 (projected on the initial slip)."""
    u0 = _slip(v1, w1, r1, n, v2, w2, r2)
    u1 = _slip(v1f, w1f, r1, n, v2f, w2f, r2)
    un0 = float(u0 @ n)
    un1 = -float(u1 @ n)  # separation speed
    ut0v = u0 - un0 * n
    s0 = float(np.linalg.norm(ut0v))
    es = ut0v / s0 if s0 > 0 else np.array([1.0, 0.0, 0.0])
    ax = np.cross(es, n)  # rolling-sense spin axis
    return dict(vn=un0, vn_out=un1, ut=float(u0 @ es), ut_out=float(u1 @ es),
                vt=float(np.asarray(v1) @ es), vt_out=float(np.asarray(v1f) @ es),
                spin=float(np.asarray(w1) @ ax), spin_out=float(np.asarray(w1f) @ ax))


def _model_coefficients(e, damping, cap="elastic"):
    """(realised e, kappa) of the kernels' normal law for set restitution e (independent ODE);
    kappa = 1 where the cap is on the total normal force (contact.friction_cap = "normal")."""
    from cratersim.physics.contact import damping_alpha
    if e >= 1.0:
        return 1.0, 1.0
    e_m, kap = damped_hertz(float(damping_alpha(e, damping)))
    return e_m, (1.0 if cap == "normal" else kap)


def _oblique_record(quant, th, mo, extra=None):
    rec = dict(quant)
    rec.update({f"{k}_theory": v for k, v in th.items()})
    rec.update({f"{k}_model": v for k, v in mo.items()})
    if extra:
        rec.update(extra)
    return rec


def _stack(rows: list[dict]) -> dict:
    keys = rows[0].keys()
    return {k: np.array([r[k] for r in rows]) for k in keys}


# ---- the eight benchmarks ----------------------------------------------------------------

def normal_impact_spheres(material="glass", radius=TEST1["radius"], speed=TEST1["speed"],
                          steps=STEPS_PER_CONTACT) -> dict:
    """Test 1: two identical spheres, each at `speed`, elastic, frictionless."""
    o = pair_impact(material, radius, radius, speed, -speed, e=1.0, mu=0.0, steps=steps, record=True)
    return _normal_summary(o, 2.0 * speed, -o["vel"][0, 0] / speed)


def normal_impact_plane(material="al_alloy_t2", radius=TEST2["radius"], speed=TEST2["speed"],
                        steps=STEPS_PER_CONTACT) -> dict:
    """Test 2: a sphere on a rigid plane, elastic, frictionless."""
    o = plane_impact(material, radius, speed, e=1.0, mu=0.0, steps=steps, record=True)
    return _normal_summary(o, speed, o["vel"][0, 2] / speed)


def _normal_summary(o, v_close, e_real):
    th = o["theory"]
    t, d, f = o["t"], o["overlap"], o["force"]
    # contact starts at t = 0 (touching); it ends where the overlap crosses zero
    i = int(np.flatnonzero(d > 0.0)[-1])
    t_end = t[i] + d[i] * (t[i + 1] - t[i]) / (d[i] - d[i + 1])
    inside = d > 0.0
    f_hertz = th["K"] * np.clip(d, 0.0, None) ** 1.5
    sel = d > 0.01 * th["d_max"]
    return dict(t=t, overlap=d, force=f, force_hertz=f_hertz,
                curve_error=float(np.max(np.abs(f[sel] - f_hertz[sel])) / th["f_max"]),
                peak_force=float(f[inside].max()), peak_force_theory=th["f_max"],
                peak_overlap=float(d.max()), peak_overlap_theory=th["d_max"],
                contact_time=float(t_end), contact_time_theory=th["t_c"],
                restitution=float(e_real), closing_speed=v_close, dt=o["dt"],
                energy_ratio=o["energy_ratio"])


def restitution_sweep(material="alumina", damping="calibrated", restitution=TEST3["restitution"],
                      radius=TEST3["radius"], speed=TEST3["speed"], steps=STEPS_PER_CONTACT) -> dict:
    """Test 3: realised vs set restitution of a sphere on a rigid plane.

    expected: e itself for 'calibrated'; restitution_of_alpha(alpha_paper(e)) for 'paper' (the
    eq. 8 dashpot is exact only for a linear spring).
    """
    from cratersim.physics.contact import alpha_paper, restitution_of_alpha
    e_set = np.asarray(restitution, float)
    real, exp = [], []
    for e in e_set:
        o = plane_impact(material, radius, speed, e=float(e), mu=0.0, damping=damping, steps=steps)
        real.append(o["vel"][0, 2] / speed)
        exp.append(float(e) if damping == "calibrated" else restitution_of_alpha(alpha_paper(float(e))))
    return dict(restitution=e_set, realised=np.array(real), expected=np.array(exp), damping=damping)


def oblique_incidence(material="alumina", incidence=TEST4["incidence"], radius=TEST4["radius"],
                      speed=TEST4["speed"], e=TEST4["restitution"], mu=TEST4["friction"],
                      plane="elastic", damping="calibrated", steps=STEPS_PER_CONTACT) -> dict:
    """Test 4: constant impact speed, incidence (from the normal) varied, no initial spin.

    plane "elastic": a plane of the sphere's own material (as the paper's alumina-on-alumina-like
    plane); "rigid" gives the same dimensionless results.
    Returns per incidence (deg): e_t = v_t'/v_t, spin = omega' r / v, rebound_angle (contact
    patch, deg), rebound_angle_centre (deg), chi, sliding, with *_theory (rigid-body, set e,
    kappa = 1) and *_model (realised e, kappa of the elastic-force cap).
    """
    rows = []
    e_m, kap = _model_coefficients(e, damping)
    for ang in incidence:
        a = math.radians(ang)
        vn, vt = speed * math.cos(a), speed * math.sin(a)
        o = plane_impact(material, radius, vn, vt, 0.0, e=e, mu=mu, damping=damping, plane=plane, steps=steps)
        n, m = o["n"], o["mass"][0]
        q = _scale_spin(_patch(n, radius, o["v0"], o["w0"], o["vel"][0], o["omg"][0]), radius)
        th = _incidence_theory(m, radius, o["v0"], o["w0"], n, e, mu, 1.0, speed)
        mo = _incidence_theory(m, radius, o["v0"], o["w0"], n, e_m, mu, kap, speed)
        rows.append(_oblique_record(_incidence_quantities(q, speed), th, mo,
                                    dict(incidence=ang, chi=3.5 * mu * (1 + e) * vn / vt,
                                         energy_ratio=o["energy_ratio"],
                                         d_over_r=o["theory"]["d_max"] / radius)))
    out = _stack(rows)
    out["sliding"] = out.pop("sliding_theory")
    out.pop("sliding_model", None)
    return out


def _incidence_quantities(q, speed):
    return dict(e_t=q["vt_out"] / q["vt"], spin=q["spin_out"] / speed,
                rebound_angle=math.degrees(math.atan2(q["ut_out"], q["vn_out"])),
                rebound_angle_centre=math.degrees(math.atan2(q["vt_out"], q["vn_out"])),
                normal_restitution=q["vn_out"] / q["vn"])


def _incidence_theory(m, r, v0, w0, n, e, mu, kappa, speed):
    v1, w1, _, _, sl = rigid_impact(m, r, v0, w0, math.inf, 0.0, None, None, n, e, mu, kappa)
    d = _incidence_quantities(_scale_spin(_patch(n, r, v0, w0, v1, w1), r), speed)
    d["sliding"] = sl
    return d


def _scale_spin(q, r):
    q = dict(q)
    q["spin"] *= r
    q["spin_out"] *= r
    return q


def oblique_tangential_speed(material="steel", psi=TEST5["psi"], radius=TEST5["radius"],
                             v_n=TEST5["normal_speed"], e=TEST5["restitution"], mu=TEST5["friction"],
                             damping="calibrated", steps=STEPS_PER_CONTACT) -> dict:
    """Test 5: rigid plane, constant normal speed, tangential speed v_t = psi mu v_n, no spin.

    Returns psi (= V_t / (mu V_n), normalised incident angle), psi_out = u_t' / (mu v_n')
    (normalised contact-patch recoil angle), spin = omega' r / (mu v_n), beta = -u_t'/u_t,
    with *_theory / *_model, chi, sliding, energy_ratio, and beta_stick (no-slip limit of this
    model, stick_limit_beta) and beta_stick_mindlin (the same with the Mindlin secant ratio).
    """
    rows = []
    p = _props(material)
    e_m, kap = _model_coefficients(e, damping)
    for s in psi:
        vt = s * mu * v_n
        o = plane_impact(material, radius, v_n, vt, 0.0, e=e, mu=mu, damping=damping, steps=steps)
        n, m = o["n"], o["mass"][0]
        q = _scale_spin(_patch(n, radius, o["v0"], o["w0"], o["vel"][0], o["omg"][0]), radius)
        row = _psi_quantities(q, mu)
        for tag, (ee, kk) in (("theory", (e, 1.0)), ("model", (e_m, kap))):
            v1, w1, _, _, sl = rigid_impact(m, radius, o["v0"], o["w0"], math.inf, 0.0, None, None, n, ee, mu, kk)
            qt = _scale_spin(_patch(n, radius, o["v0"], o["w0"], v1, w1), radius)
            row.update({f"{k}_{tag}": v for k, v in _psi_quantities(qt, mu).items()})
            if tag == "theory":
                row["sliding"] = sl
        row.update(psi=s, chi=3.5 * (1 + e) / s, energy_ratio=o["energy_ratio"],
                   d_over_r=o["theory"]["d_max"] / radius)
        rows.append(row)
    out = _stack(rows)
    nu = p["poisson_ratio"]
    out["beta_stick"] = stick_limit_beta(shear_ratio_model(nu))
    out["beta_stick_mindlin"] = stick_limit_beta(shear_ratio_mindlin_secant(nu))
    return out


def _psi_quantities(q, mu):
    return dict(psi_out=q["ut_out"] / (mu * q["vn_out"]), spin=(q["spin_out"] - q["spin"]) / (mu * q["vn"]),
                beta=-q["ut_out"] / q["ut"], e_t=q["vt_out"] / q["vt"],
                normal_restitution=q["vn_out"] / q["vn"])


def _spin_quantities(q, mu, e):
    return dict(tan_in=q["ut"] / q["vn"], tan_out=q["ut_out"] / q["vn_out"], beta=-q["ut_out"] / q["ut"],
                chi=3.5 * mu * (1 + e) * q["vn"] / q["ut"], vt_out=q["vt_out"], spin_out=q["spin_out"],
                spin_change=(q["spin_out"] - q["spin"]) / (mu * (1 + e) * q["vn"]),
                normal_restitution=q["vn_out"] / q["vn"])


def _spin_rows(runs, mu, e, damping, pair, cap="elastic"):
    e_m, kap = _model_coefficients(e, damping, cap)
    rows = []
    for w0, o in runs:
        n = o["n"]
        if pair:
            (r1, r2), (m1, m2) = o["radius"], o["mass"]
            b0 = (o["v0"][1], o["w0"][1])  # body 2 before
            bf = (o["vel"][1], o["omg"][1])  # and after
        else:
            r1, r2, m1, m2 = o["radius"], 0.0, o["mass"][0], math.inf
            b0 = bf = (None, None)
        v0, w0v = o["v0"][0] if pair else o["v0"], o["w0"][0] if pair else o["w0"]
        q = _scale_spin(_patch(n, r1, v0, w0v, o["vel"][0], o["omg"][0], *b0, *bf, r2=r2), r1)
        row = _spin_quantities(q, mu, e)
        for tag, (ee, kk) in (("theory", (e, 1.0)), ("model", (e_m, kap))):
            v1, w1, v2, w2, sl = rigid_impact(m1, r1, v0, w0v, m2, r2, *b0, n, ee, mu, kk)
            qt = _scale_spin(_patch(n, r1, v0, w0v, v1, w1, *b0, *((v2, w2) if pair else (None, None)), r2=r2), r1)
            row.update({f"{k}_{tag}": v for k, v in _spin_quantities(qt, mu, e).items()
                        if k not in ("tan_in", "chi")})
            if tag == "theory":
                row["sliding"] = sl
        row.update(omega=w0, energy_ratio=o["energy_ratio"], d_over_r=o["theory"]["d_max"] / r1,
                   # Coulomb: |Delta(omega_1 r_1)| = (5/2) |J_t| / m1 <= (5/2) mu P_n / m1
                   spin_change_bound=2.5 * (1.0 if math.isinf(m2) else m2 / (m1 + m2)))
        rows.append(row)
    return _stack(rows)


def plane_spin(material="al_alloy", spin=TEST6["spin"], radius=TEST6["radius"], v_n=TEST6["normal_speed"],
               e=TEST6["restitution"], mu=TEST6["friction"], damping="calibrated",
               steps=STEPS_PER_CONTACT, cap="elastic") -> dict:
    """Test 6: rigid plane, normal speed v_n, no tangential centre velocity, spin omega.

    Returns per omega (rad/s): tan_in = u_t/v_n = omega r / v_n, tan_out = u_t'/v_n',
    beta = -u_t'/u_t, chi, vt_out (m/s), spin_out (omega' r, rolling sense, m/s), with
    *_theory / *_model, sliding, energy_ratio.
    """
    runs = [(w, plane_impact(material, radius, v_n, 0.0, -w, e=e, mu=mu, damping=damping, steps=steps, cap=cap))
            for w in spin]
    return _spin_rows(runs, mu, e, damping, pair=False, cap=cap)


def pair_spin(material="al_alloy", spin=TEST7["spin"], radius=TEST7["radius"], speed=TEST7["speed"],
              e=TEST7["restitution"], mu=TEST7["friction"], damping="calibrated",
              steps=STEPS_PER_CONTACT, cap="elastic") -> dict:
    """Test 7: two identical spheres, each at `speed`, both spinning at omega about the same axis
    (their surfaces slide against each other at 2 omega r).  Quantities of sphere 1: vt_out
    (centre tangential velocity along the slip, m/s), spin_out (omega' r, m/s), beta, tan_out, ...
    """
    runs = [(w, pair_impact(material, radius, radius, speed, -speed, w, w, e=e, mu=mu, damping=damping,
                            steps=steps, cap=cap)) for w in spin]
    return _spin_rows(runs, mu, e, damping, pair=True, cap=cap)


def unequal_pair_spin(material="al_alloy", spin=TEST8["spin"], radius=TEST8["radius"],
                      radius2=TEST8["radius2"], speed=TEST8["speed"], e=TEST8["restitution"],
                      mu=TEST8["friction"], damping="calibrated", steps=STEPS_PER_CONTACT) -> dict:
    """Test 8: sphere 1 (radius, speed, spin omega) on sphere 2 (radius2, at rest, no spin)."""
    runs = [(w, pair_impact(material, radius, radius2, speed, 0.0, w, 0.0, e=e, mu=mu, damping=damping,
                            steps=steps)) for w in spin]
    return _spin_rows(runs, mu, e, damping, pair=True)


# ---- everything, with plots ----------------------------------------------------------------

def run_all(plots_dir=None) -> dict:
    """All eight benchmarks for both materials of each; PNGs (one per test) if plots_dir."""
    res = {
        "test1": {m: normal_impact_spheres(m) for m in TEST1["materials"]},
        "test2": {m: normal_impact_plane(m) for m in TEST2["materials"]},
        "test3": {m: {d: restitution_sweep(m, d) for d in ("calibrated", "paper")} for m in TEST3["materials"]},
        "test4": {m: oblique_incidence(m) for m in TEST4["materials"]},
        "test5": {m: oblique_tangential_speed(m) for m in TEST5["materials"]},
        "test6": {m: plane_spin(m) for m in TEST6["materials"]},
        "test7": {m: pair_spin(m) for m in TEST7["materials"]},
        "test8": {m: unequal_pair_spin(m) for m in TEST8["materials"]},
    }
    if plots_dir is not None:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            return res
        write_plots(res, Path(plots_dir))
    return res


def _theory_curve(kind, x, material, e, mu):
    """Dense rigid-body theory lines (kappa = 1) for the plots."""
    p = _props(material)
    if kind == "test4":
        r, v = TEST4["radius"], TEST4["speed"]
        m = sphere_mass(r, p["density"])
        n = np.array([0.0, 0.0, -1.0])
        ys = [_incidence_theory(m, r, np.array([v * math.sin(math.radians(a)), 0, -v * math.cos(math.radians(a))]),
                                np.zeros(3), n, e, mu, 1.0, v) for a in x]
        return {k: np.array([y[k] for y in ys]) for k in ("e_t", "spin", "rebound_angle")}
    if kind == "test5":
        r, vn = TEST5["radius"], TEST5["normal_speed"]
        m = sphere_mass(r, p["density"])
        n = np.array([0.0, 0.0, -1.0])
        ys = []
        for s in x:
            v0 = np.array([s * mu * vn, 0.0, -vn])
            v1, w1, _, _, _ = rigid_impact(m, r, v0, np.zeros(3), math.inf, 0, None, None, n, e, mu)
            ys.append(_psi_quantities(_scale_spin(_patch(n, r, v0, np.zeros(3), v1, w1), r), mu))
        return {k: np.array([y[k] for y in ys]) for k in ("psi_out", "spin")}
    raise ValueError(kind)


def write_plots(res: dict, outdir: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []

    def save(fig, name):
        p = outdir / name
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        paths.append(p)

    for key, title in (("test1", "Test 1: two identical spheres, elastic"), ("test2", "Test 2: sphere on rigid plane, elastic")):
        fig = Figure(figsize=(10, 4))
        a1, a2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
        for m, r in res[key].items():
            a1.plot(r["overlap"] * 1e6, r["force"] / 1e3, "o", ms=2, label=f"{m} DEM")
            d = np.linspace(0, r["peak_overlap_theory"], 100)
            a1.plot(d * 1e6, r["peak_force_theory"] * (d / r["peak_overlap_theory"]) ** 1.5 / 1e3, "-", lw=1,
                    label=f"{m} Hertz")
            a2.plot(r["t"] * 1e6, r["force"] / 1e3, "-", label=f"{m} (t_c {r['contact_time']*1e6:.2f} us, "
                    f"theory {r['contact_time_theory']*1e6:.2f})")
        a1.set_xlabel("overlap (um)"); a1.set_ylabel("normal force (kN)"); a1.legend(fontsize=7)
        a2.set_xlabel("time (us)"); a2.set_ylabel("normal force (kN)"); a2.legend(fontsize=7)
        fig.suptitle(title)
        save(fig, f"chung_ooi_{key}.png")

    fig = Figure(figsize=(5, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    x = np.linspace(0, 1, 50)
    ax.plot(x, x, "k-", lw=1, label="e realised = e set")
    try:
        from cratersim.physics.contact import alpha_paper, restitution_of_alpha
        xx = np.linspace(0.05, 1, 30)
        ax.plot(xx, [restitution_of_alpha(alpha_paper(v)) for v in xx], "k--", lw=1, label="paper: e(alpha_paper)")
    except Exception:  # pragma: no cover
        pass
    for m, rd in res["test3"].items():
        for d, r in rd.items():
            ax.plot(r["restitution"], r["realised"], "o" if d == "calibrated" else "s", mfc="none",
                    label=f"{m}, {d}")
    ax.set_xlabel("set restitution"); ax.set_ylabel("realised restitution"); ax.legend(fontsize=7)
    ax.set_title("Test 3: restitution")
    save(fig, "chung_ooi_test3.png")

    fig = Figure(figsize=(13, 4))
    axs = [fig.add_subplot(1, 3, i + 1) for i in range(3)]
    x = np.linspace(1, 89, 120)
    for m, r in res["test4"].items():
        for a, k in zip(axs, ("e_t", "spin", "rebound_angle")):
            a.plot(r["incidence"], r[k], "o", label=f"{m} DEM")
        th = _theory_curve("test4", x, m, TEST4["restitution"], TEST4["friction"])
    for a, k, lab in zip(axs, ("e_t", "spin", "rebound_angle"),
                         ("tangential restitution v_t'/v_t", "omega' r / v", "rebound angle (deg, contact patch)")):
        a.plot(x, th[k], "k-", lw=1, label="rigid body (Coulomb)")
        a.set_xlabel("incidence (deg)"); a.set_ylabel(lab); a.legend(fontsize=7)
    fig.suptitle("Test 4: oblique impact, constant speed 3.9 m/s")
    save(fig, "chung_ooi_test4.png")

    fig = Figure(figsize=(10, 4))
    a1, a2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    x = np.linspace(0.05, max(TEST5["psi"]) * 1.05, 200)
    for m, r in res["test5"].items():
        a1.plot(r["psi"], r["psi_out"], "o", label=f"{m} DEM")
        a2.plot(r["psi"], r["spin"], "o", label=f"{m} DEM")
    th = _theory_curve("test5", x, TEST5["materials"][0], TEST5["restitution"], TEST5["friction"])
    a1.plot(x, th["psi_out"], "k-", lw=1, label="rigid body")
    a2.plot(x, th["spin"], "k-", lw=1, label="rigid body")
    a1.set_xlabel("V_t / (mu V_n)"); a1.set_ylabel("u_t' / (mu V_n')"); a1.legend(fontsize=7)
    a2.set_xlabel("V_t / (mu V_n)"); a2.set_ylabel("omega' r / (mu V_n)"); a2.legend(fontsize=7)
    fig.suptitle("Test 5: constant normal speed, varying tangential speed")
    save(fig, "chung_ooi_test5.png")

    for key, title in (("test6", "Test 6: sphere on plane, varying spin"),
                       ("test7", "Test 7: identical spheres, varying spin"),
                       ("test8", "Test 8: unequal spheres, varying spin")):
        fig = Figure(figsize=(10, 4))
        a1, a2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
        for m, r in res[key].items():
            o = np.argsort(r["chi"])
            a1.plot(r["chi"], r["beta"], "o", label=f"{m} DEM")
            a1.plot(r["chi"][o], r["beta_model"][o], ":", lw=1, label=f"{m} rigid body, kappa(e)")
            a2.plot(r["tan_in"], r["tan_out"], "o", label=f"{m} DEM")
        c = np.geomspace(0.02, max(res[key][m]["chi"].max(), 1.5), 200)
        a1.plot(c, np.where(c < 1, c - 1, 0.0), "k-", lw=1, label="rigid body (Coulomb)")
        e, mu = (TEST6 if key == "test6" else TEST7)["restitution"], (TEST6 if key == "test6" else TEST7)["friction"]
        ti = np.linspace(0.01, max(r["tan_in"].max() for r in res[key].values()) * 1.05, 200)
        k = 3.5 * mu * (1 + e)
        a2.plot(ti, np.where(ti > k, (ti - k) / e, 0.0), "k-", lw=1, label="rigid body (Coulomb)")
        a1.set_xlabel("chi = 7/2 mu (1+e) v_n / u_t"); a1.set_ylabel("beta = -u_t'/u_t"); a1.set_xscale("log")
        a2.set_xlabel("tan incidence u_t / v_n"); a2.set_ylabel("tan recoil u_t' / v_n'")
        a1.legend(fontsize=7); a2.legend(fontsize=7)
        fig.suptitle(title)
        save(fig, f"chung_ooi_{key}.png")
    return paths


__all__ = ["MATERIALS", "TEST1", "TEST2", "TEST3", "TEST4", "TEST5", "TEST6", "TEST7", "TEST8",
           "hertz_impact", "damped_hertz", "stick_limit_beta", "rigid_impact", "plane_impact", "pair_impact",
           "normal_impact_spheres", "normal_impact_plane", "restitution_sweep", "oblique_incidence",
           "oblique_tangential_speed", "plane_spin", "pair_spin", "unequal_pair_spin", "run_all", "write_plots"]
