"""The contact law of one pair: Hertz spring-dashpot with a Coulomb slider (docs/model.md sec. 2),
the rolling spring, and JKR adhesion (contact.surface_energy)."""
from __future__ import annotations

import math

from numba import njit

from .jit import FRICTION_CAP, FRICTION_CAP_TOTAL, JIT, JITF


# wall planes: index -> (axis, side) ; side 0: plane at 0 with normal +axis; side 1: plane at L, normal -axis


@njit(inline="always", **JIT)
def _hertz(nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, est, ktr, alpha, alpha_t, mu, dt,
           hx, hy, hz, fric):
    """Hertz spring-dashpot + Coulomb slider for one contact (docs/model.md eqs. 1-8).

    n points from i to j, dn > 0 the overlap.  v: contact-point velocity of j relative to i
    at the half step (it integrates the tangential displacement, as positions are, and drives
    the dashpots: stable for strong damping); u: the same at the full step, predicted as
    v + dt/2 a_(n-1): the work of a force F_n over a velocity-Verlet step is F_n . v_n dt, so
    booking dissipation with u makes the energy budget second order in dt like the integrator.
    alpha: normal dashpot multiplier (eta_n = alpha sqrt(m* k_n)); alpha_t: the tangential one
    times sqrt(k_s / k_n) (tables slot 2), so that eta_s = alpha_t sqrt(m* k_n) = alpha_paper
    sqrt(m* k_s) reuses the normal square root; see physics/contact.py.  h: the tangential
    spring (the pair's history) before this step.  fric: the friction code (jit.FRICTION_*): 0, no
    tangential force; else the Coulomb limit on the elastic or the total normal force.
    Returns the force on i, the tangential force g on i (for torques), the energy dissipated by
    the normal dashpot this step, the work done on the tangential spring-slider this step
    (dissipation = that work minus the change of the stored spring energy, see solver) and the
    spring after this step.
    Written without branches (every case computed, then selected) so that the batched pair pass
    (_batch) vectorises; a select takes exactly the value the branch would have.
    """
    sq = math.sqrt(reff * dn)
    kn = 4.0 / 3.0 * est * sq
    fel = kn * dn
    vdot = vx * nx + vy * ny + vz * nz
    udot = ux * nx + uy * ny + uz * nz
    un = -udot  # closing speed (> 0 approaching), full step
    smk = math.sqrt(meff * kn)
    fn = fel - alpha * smk * vdot
    fn = 0.0 if fn < 0.0 else fn  # no attraction at the end of a contact
    dis_n = (fn - fel) * un * dt
    fx = -fn * nx
    fy = -fn * ny
    fz = -fn * nz
    if not fric:
        return fx, fy, fz, 0.0, 0.0, 0.0, dis_n, 0.0, hx, hy, hz
    tx = vx - vdot * nx
    ty = vy - vdot * ny
    tz = vz - vdot * nz
    wx = ux - udot * nx
    wy = uy - udot * ny
    wz = uz - udot * nz
    # keep the spring in the current tangent plane, with its length
    hm2 = hx * hx + hy * hy + hz * hz
    live = hm2 > 0.0
    hn = hx * nx + hy * ny + hz * nz
    px = hx - hn * nx
    py = hy - hn * ny
    pz = hz - hn * nz
    # rescale to the old length: sqrt(hm2 / hp2) = 1 / sqrt(1 - x), x = hn^2 / hm2, the
    # square of the normal's turn in a step; its series to x^3 (error < 3e-13 for x < 1e-3)
    # is taken on nearly every contact
    x = hn * hn / hm2
    hp2 = px * px + py * py + pz * pz
    sc = math.sqrt(hm2 / hp2)
    sc = sc if hp2 > 0.0 else 1.0
    sc = 1.0 + x * (0.5 + x * (0.375 + x * 0.3125)) if x < 1e-3 else sc
    hx = px * sc if live else hx
    hy = py * sc if live else hy
    hz = pz * sc if live else hz
    # loading: k_s grows with the overlap; keep the spring's force, not its displacement
    # (h *= k_s(old) / k_s(new)), so the secant stiffness creates no energy (Mindlin-
    # Deresiewicz / Thornton style).  The overlap a step ago is dn + v.n dt (v.n < 0 closing).
    dold = dn + vdot * dt
    sl = math.sqrt(dold / dn)
    sl = sl if dold > 0.0 else 0.0
    load = vdot < 0.0 and live
    hx = hx * sl if load else hx
    hy = hy * sl if load else hy
    hz = hz * sl if load else hz
    hx += tx * dt
    hy += ty * dt
    hz += tz * dt
    ks = ktr * kn
    eta = alpha_t * smk  # alpha_t arrives times sqrt(k_s / k_n): eta_s = alpha_t sqrt(m* k_s)
    sx = ks * hx
    sy = ks * hy
    sz = ks * hz
    s2 = sx * sx + sy * sy + sz * sz
    # FRICTION_CAP_TOTAL (contact.friction_cap = "normal"): the limit is mu times the total
    # normal force, dashpot included, as LIGGGHTS and LAMMPS take it; else mu times the elastic
    # part (the paper, docs/model.md sec. 2)
    cap = mu * (fn if (fric & FRICTION_CAP) == FRICTION_CAP_TOTAL else fel)
    # the slider: when the spring's force exceeds the limit (the paper's rule: the tangential
    # ELASTIC force against it; LIGGGHTS' too), the spring is rescaled to hold exactly the
    # limit and the force is the limit, no dashpot.  Else the force is spring + dashpot, cut
    # to the limit along itself (Coulomb holds for the whole force; the spring keeps its
    # length).  Testing spring + dashpot against the limit to decide slip, and resetting the
    # spring to hold it, made slip depend on dt (the dashpot's share is O(1), the growth of
    # spring and limit in a step O(dt)): an oblique collision at 13 steps a contact came out
    # 3.5 m/s off (bench/oblique_dt.py; 0.15 m/s now).  A zero limit (mu = 0, or no normal
    # force) leaves no force.  One square root: r scales the spring (slide) or the force (cut);
    # where neither, r is not used (and may be inf or NaN: q = 0).
    fsx = sx + eta * tx  # spring + dashpot
    fsy = sy + eta * ty
    fsz = sz + eta * tz
    g2 = fsx * fsx + fsy * fsy + fsz * fsz
    c2 = cap * cap
    slide = s2 > c2
    cut = g2 > c2
    q = s2 if slide else g2
    r = cap / math.sqrt(q)
    gx = sx * r if slide else (fsx * r if cut else fsx)
    gy = sy * r if slide else (fsy * r if cut else fsy)
    gz = sz * r if slide else (fsz * r if cut else fsz)
    hx = hx * r if slide else hx
    hy = hy * r if slide else hy
    hz = hz * r if slide else hz
    work_t = (gx * wx + gy * wy + gz * wz) * dt
    return fx + gx, fy + gy, fz + gz, gx, gy, gz, dis_n, work_t, hx, hy, hz


@njit(inline="always", **JIT)
def _tangent(nx, ny, nz, vx, vy, vz, ux, uy, uz, vdot, udot, kn, smk, ktr, alpha_t, mu, fcap, sl, dt, hx, hy, hz):
    """The tangential spring-dashpot and Coulomb slider of a JKR contact (_jkr), as _hertz has
    them: k_s = ktr k_n, eta_s = alpha_t sqrt(m* k_n) (smk = sqrt(m* k_n)), the limit mu fcap;
    sl = k_s(old) / k_s(new), applied while the contact loads.  Returns the tangential force g
    on i, the work on the spring-slider this step and the spring after it.  (_hertz keeps its
    own copy of this code: calling this from it changed the compiled arithmetic of the contact
    without adhesion, its fused multiply-adds, and so its results in the last bits.)"""
    tx = vx - vdot * nx
    ty = vy - vdot * ny
    tz = vz - vdot * nz
    wx = ux - udot * nx
    wy = uy - udot * ny
    wz = uz - udot * nz
    # keep the spring in the current tangent plane, with its length
    hm2 = hx * hx + hy * hy + hz * hz
    live = hm2 > 0.0
    hn = hx * nx + hy * ny + hz * nz
    px = hx - hn * nx
    py = hy - hn * ny
    pz = hz - hn * nz
    # rescale to the old length: sqrt(hm2 / hp2) = 1 / sqrt(1 - x), x = hn^2 / hm2, the
    # square of the normal's turn in a step; its series to x^3 (error < 3e-13 for x < 1e-3)
    # is taken on nearly every contact
    x = hn * hn / hm2
    hp2 = px * px + py * py + pz * pz
    sc = math.sqrt(hm2 / hp2)
    sc = sc if hp2 > 0.0 else 1.0
    sc = 1.0 + x * (0.5 + x * (0.375 + x * 0.3125)) if x < 1e-3 else sc
    hx = px * sc if live else hx
    hy = py * sc if live else hy
    hz = pz * sc if live else hz
    # loading: k_s grows with the overlap; keep the spring's force, not its displacement
    # (h *= k_s(old) / k_s(new)), so the secant stiffness creates no energy (Mindlin-
    # Deresiewicz / Thornton style): sl = k_s(old) / k_s(new), from the caller.
    load = vdot < 0.0 and live
    hx = hx * sl if load else hx
    hy = hy * sl if load else hy
    hz = hz * sl if load else hz
    hx += tx * dt
    hy += ty * dt
    hz += tz * dt
    ks = ktr * kn
    eta = alpha_t * smk  # alpha_t arrives times sqrt(k_s / k_n): eta_s = alpha_t sqrt(m* k_s)
    sx = ks * hx
    sy = ks * hy
    sz = ks * hz
    s2 = sx * sx + sy * sy + sz * sz
    cap = mu * fcap
    # the slider: when the spring's force exceeds the limit (the paper's rule: the tangential
    # ELASTIC force against it; LIGGGHTS' too), the spring is rescaled to hold exactly the
    # limit and the force is the limit, no dashpot.  Else the force is spring + dashpot, cut
    # to the limit along itself (Coulomb holds for the whole force; the spring keeps its
    # length).  Testing spring + dashpot against the limit to decide slip, and resetting the
    # spring to hold it, made slip depend on dt (the dashpot's share is O(1), the growth of
    # spring and limit in a step O(dt)): an oblique collision at 13 steps a contact came out
    # 3.5 m/s off (bench/oblique_dt.py; 0.15 m/s now).  A zero limit (mu = 0, or no normal
    # force) leaves no force.  One square root: r scales the spring (slide) or the force (cut);
    # where neither, r is not used (and may be inf or NaN: q = 0).
    fsx = sx + eta * tx  # spring + dashpot
    fsy = sy + eta * ty
    fsz = sz + eta * tz
    g2 = fsx * fsx + fsy * fsy + fsz * fsz
    c2 = cap * cap
    slide = s2 > c2
    cut = g2 > c2
    q = s2 if slide else g2
    r = cap / math.sqrt(q)
    gx = sx * r if slide else (fsx * r if cut else fsx)
    gy = sy * r if slide else (fsy * r if cut else fsy)
    gz = sz * r if slide else (fsz * r if cut else fsz)
    hx = hx * r if slide else hx
    hy = hy * r if slide else hy
    hz = hz * r if slide else hz
    work_t = (gx * wx + gy * wy + gz * wz) * dt
    return gx, gy, gz, work_t, hx, hy, hz


@njit(inline="always", **JIT)
def _rolling(nx, ny, nz, dn, reff, meff, vdot, est, alpha, mur, dt, wrx, wry, wrz, urx, ury, urz, rx, ry, rz, fric):
    """The rolling resistance of one contact (docs/model.md sec. 2, rolling): an elastic-plastic
    rolling spring as LIGGGHTS' epsd2, M = k_r theta, k_r = 2.25 k_n mu_r^2 R*^2, |M| capped at
    mu_r R* F_n (F_n the normal force the friction cap takes: elastic or total, fric).

    n, dn, reff, meff, vdot (the relative velocity's normal part), est, alpha: as _hertz has them.
    wr: the angular velocity of i less that of j at the half step (it integrates the rolling
    rotation theta, as v the tangential spring); ur: the same at the full step (the work).
    r: theta before this step (the history, rad).  theta is kept in the tangent plane and, as
    the tangential spring, keeps its torque while k_r grows with the overlap.  Returns the
    torque M (on j; -M on i), the work done on the rolling spring this step (dissipation =
    that work minus the change of its energy k_r theta^2 / 2, see solver) and theta after it.
    mu_r = 0: no torque, theta kept at zero.  Written with selects, as _hertz."""
    sq = math.sqrt(reff * dn)
    kn = 4.0 / 3.0 * est * sq
    fel = kn * dn
    fn = fel - alpha * math.sqrt(meff * kn) * vdot
    fn = 0.0 if fn < 0.0 else fn
    fcap = fn if (fric & FRICTION_CAP) == FRICTION_CAP_TOTAL else fel
    kr = 2.25 * kn * (mur * reff) ** 2
    rn = rx * nx + ry * ny + rz * nz
    rx -= rn * nx
    ry -= rn * ny
    rz -= rn * nz
    dold = dn + vdot * dt
    sl = math.sqrt(dold / dn)
    sl = sl if dold > 0.0 else 0.0
    load = vdot < 0.0
    rx = rx * sl if load else rx
    ry = ry * sl if load else ry
    rz = rz * sl if load else rz
    wn = wrx * nx + wry * ny + wrz * nz
    rx += (wrx - wn * nx) * dt
    ry += (wry - wn * ny) * dt
    rz += (wrz - wn * nz) * dt
    mx = kr * rx
    my = kr * ry
    mz = kr * rz
    cap = mur * reff * fcap
    m2 = mx * mx + my * my + mz * mz
    slide = m2 > cap * cap
    f = cap / math.sqrt(m2) if slide else 1.0
    mx *= f
    my *= f
    mz *= f
    live = kr > 0.0
    rx = rx * f if live else 0.0
    ry = ry * f if live else 0.0
    rz = rz * f if live else 0.0
    work = (mx * urx + my * ury + mz * urz) * dt
    return mx, my, mz, work, rx, ry, rz


@njit(inline="always", **JIT)
def _rolling_spring(nx, ny, nz, kn, fcap, sl, vdot, reff, mur, dt, wrx, wry, wrz, urx, ury, urz, rx, ry, rz):
    """The rolling spring of _rolling for a JKR contact of normal stiffness kn (k_r = 2.25 kn
    mu_r^2 R*^2), its torque capped at mu_r R* fcap; sl = k_r(old) / k_r(new), applied while it
    loads.  (_rolling keeps its own copy, as _hertz of _tangent.)"""
    kr = 2.25 * kn * (mur * reff) ** 2
    rn = rx * nx + ry * ny + rz * nz
    rx -= rn * nx
    ry -= rn * ny
    rz -= rn * nz
    load = vdot < 0.0
    rx = rx * sl if load else rx
    ry = ry * sl if load else ry
    rz = rz * sl if load else rz
    wn = wrx * nx + wry * ny + wrz * nz
    rx += (wrx - wn * nx) * dt
    ry += (wry - wn * ny) * dt
    rz += (wrz - wn * nz) * dt
    mx = kr * rx
    my = kr * ry
    mz = kr * rz
    cap = mur * reff * fcap
    m2 = mx * mx + my * my + mz * mz
    slide = m2 > cap * cap
    f = cap / math.sqrt(m2) if slide else 1.0
    mx *= f
    my *= f
    mz *= f
    live = kr > 0.0
    rx = rx * f if live else 0.0
    ry = ry * f if live else 0.0
    rz = rz * f if live else 0.0
    work = (mx * urx + my * ury + mz * urz) * dt
    return mx, my, mz, work, rx, ry, rz


@njit(inline="always", **JIT)
def _jkr_radius(dn, reff, est, gam):
    """The JKR contact radius a at overlap dn (not below the break overlap -3 a_c^2 / R*), on the
    stable branch: the largest root of dn = a^2 / R* - sqrt(2 pi gam a / E*) (gam > 0).  With
    x = sqrt(a) it is the quartic x^4 - C R* x - dn R* = 0, C = sqrt(2 pi gam / E*), solved by
    Ferrari: m, the positive root of the resolvent cubic m^3 + dn R* m - (C R*)^2 / 8 = 0, by
    Cardano where the overlap is small (its discriminant is >= 0 down to the break, where it
    vanishes), by the sinh form where Cardano would cancel (dn R* / 3 > (a_c^3)^(2/3)); then
    x = (sqrt(2m) + sqrt(2 C R* / sqrt(2m) - 2m)) / 2.  Both forms are computed and one selected."""
    c2 = 2.0 * math.pi * gam / est
    s = c2 * reff * reff / 16.0  # a_c^3 = pi gam R*^2 / (8 E*): -Q/2 of the cubic
    p3 = dn * reff / 3.0
    p33 = p3 * p3 * p3
    s2 = s * s
    big = p33 > s2
    pb = p3 if big else 1.0  # (the unselected form gets harmless numbers)
    rp = math.sqrt(pb)
    mh = 2.0 * rp * math.sinh(math.asinh(s / (pb * rp)) / 3.0)
    d = s2 + p33
    u = (s + math.sqrt(d if d > 0.0 else 0.0)) ** (1.0 / 3.0)
    mc = u - p3 / u
    m = mh if big else mc
    q = math.sqrt(2.0 * m)
    r = 2.0 * math.sqrt(c2) * reff / q - 2.0 * m
    x = 0.5 * (q + math.sqrt(r if r > 0.0 else 0.0))
    return x * x


@njit(inline="always", **JIT)
def _jkr_break(reff, est, gam):
    """The overlap at which a JKR contact breaks, -3 a_c^2 / R* = -a_0^2 / (2 6^(1/3) R*) (the end
    of the stable branch under displacement control, force -5/9 of the pull-off force), as a
    positive distance; 0 for gam = 0."""
    ac3 = math.pi * gam * reff * reff / (8.0 * est)
    return 3.0 * ac3 ** (2.0 / 3.0) / reff


@njit(inline="always", **JIT)
def _jkr(nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, est, ktr, alpha, alpha_t, mu, gam, flag, dt,
         hx, hy, hz, fric):
    """A JKR contact (docs/model.md sec. 7, cohesion): _hertz's contact with the JKR elastic force

        F = 4 E* a^3 / (3 R*) - sqrt(8 pi gam E* a^3),    dn = a^2 / R* - sqrt(2 pi gam a / E*)

    (gam the work of adhesion; pull-off force F_c = 3/2 pi gam R*), a from dn in closed form
    (_jkr_radius).  The contact forms where the spheres touch (dn > 0) and holds while flag (the
    history's flag, nonzero while it holds) down to the break overlap -_jkr_break, where it
    snaps off.  The normal stiffness is 4/3 E* a (Hertz's secant stiffness at a = sqrt(R* dn)):
    the dashpot alpha sqrt(m* k_n) and the tangential spring k_s = ktr k_n take it; the force
    may be attractive, the dashpot's part never (the force is kept >= min(F, 0)).  The Coulomb limit is mu |F + 2 F_c| (F elastic or total as fric says), as
    LAMMPS' jkr.  gam = 0: the Hertz contact.  Returns _hertz's values (the normal one: the
    dashpot's dissipation plus the work of the force's adhesive part, F - Hertz(dn), which the
    energy budget balances against the adhesive energy stored; solver.energies), then whether the
    contact holds after this step (the new flag), k_n, the limit's normal force and
    k_n(old) / k_n(new) (for the rolling spring).  Everything is zero where it does not hold."""
    coh = gam > 0.0
    dbrk = _jkr_break(reff, est, gam)
    live = dn > 0.0 or (flag != 0.0 and dn > -dbrk)
    de = dn if dn > -dbrk else -dbrk
    a = _jkr_radius(de, reff, est, gam) if coh else math.sqrt(reff * (dn if dn > 0.0 else 0.0))
    kn = 4.0 / 3.0 * est * a
    fel = kn * (a * a / reff) - math.sqrt(8.0 * math.pi * gam * est * a) * a
    fh = 4.0 / 3.0 * est * math.sqrt(reff * dn) * dn if dn > 0.0 else 0.0  # Hertz at dn
    vdot = vx * nx + vy * ny + vz * nz
    udot = ux * nx + uy * ny + uz * nz
    un = -udot
    smk = math.sqrt(meff * kn)
    fn = fel - alpha * smk * vdot
    # the dashpot never pulls: the force stays at or above min(F, 0), which without adhesion is
    # _hertz's "no attraction" and with it lets the dashpot resist approach and repulsive
    # unloading, not the separation of a contact held by adhesion
    flo = fel if fel < 0.0 else 0.0
    fn = flo if fn < flo else fn
    dis_n = (fn - fh) * un * dt
    fcap = abs((fn if (fric & FRICTION_CAP) == FRICTION_CAP_TOTAL else fel) + 3.0 * math.pi * gam * reff)
    dold = dn + vdot * dt
    dold = dold if dold > -dbrk else -dbrk
    aold = _jkr_radius(dold, reff, est, gam) if coh else math.sqrt(reff * (dold if dold > 0.0 else 0.0))
    sl = aold / a if a > 0.0 else 0.0
    gx, gy, gz, work_t, hx, hy, hz = _tangent(nx, ny, nz, vx, vy, vz, ux, uy, uz, vdot, udot, kn, smk, ktr, alpha_t,
                                              mu, fcap, sl, dt, hx, hy, hz)
    z = 0.0
    fx = -fn * nx + gx if live else z
    fy = -fn * ny + gy if live else z
    fz = -fn * nz + gz if live else z
    return (fx, fy, fz, gx if live else z, gy if live else z, gz if live else z, dis_n if live else z,
            work_t if live else z, hx if live else z, hy if live else z, hz if live else z, live,
            kn if live else z, fcap, sl)


@njit(inline="always", **JIT)
def _jkr_energy(dn, reff, est, gam):
    """The elastic energy stored in a JKR contact that holds at overlap dn, zero where it forms
    (dn = 0, a_1^3 = 2 pi gam R*^2 / E*): U = Phi(a) - Phi(a_1), the integral of F over dn,

        Phi(a) = 8 E* a^5 / (15 R*^2) - 4 sqrt(2 pi gam E*) a^(7/2) / (3 R*) + pi gam a^2;

    and its Hertz part, (8/15) E* sqrt(R*) dn^(5/2) (0 for dn <= 0).  gam = 0: both Hertz."""
    h = 8.0 / 15.0 * est * math.sqrt(reff) * dn ** 2.5 if dn > 0.0 else 0.0
    if gam <= 0.0:
        return h, h
    dbrk = _jkr_break(reff, est, gam)
    a = _jkr_radius(dn if dn > -dbrk else -dbrk, reff, est, gam)
    a1 = (2.0 * math.pi * gam * reff * reff / est) ** (1.0 / 3.0)
    b = 4.0 * math.sqrt(2.0 * math.pi * gam * est) / (3.0 * reff)
    c = 8.0 * est / (15.0 * reff * reff)
    u = (c * a ** 5 - b * a ** 3.5 + math.pi * gam * a * a) - (c * a1 ** 5 - b * a1 ** 3.5 + math.pi * gam * a1 * a1)
    return u, h


def _jkr_contact_py(nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, est, ktr, alpha, alpha_t, mu, gam, dt,
                    h, k, fcol, fric):
    """_jkr with the history in row k of h (walls, bodies; the flag in column fcol): the force on
    i, g, the normal and tangential work, whether the contact holds, k_n, the limit's normal
    force and k_n(old) / k_n(new)."""
    fx, fy, fz, gx, gy, gz, dis_n, work_t, hx, hy, hz, live, kn, fcap, sl = _jkr(
        nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, est, ktr, alpha, alpha_t, mu, gam, h[k, fcol], dt,
        h[k, 0], h[k, 1], h[k, 2], fric)
    h[k, 0] = hx
    h[k, 1] = hy
    h[k, 2] = hz
    h[k, fcol] = 1.0 if live else 0.0
    return fx, fy, fz, gx, gy, gz, dis_n, work_t, live, kn, fcap, sl


def _contact_py(nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, est, ktr, alpha, alpha_t, mu, dt,
                h, k, fric):
    """_hertz with the spring kept in row k of h (walls, bodies): the force on i, g, the
    normal dissipation and the tangential work."""
    if fric:
        hx, hy, hz = h[k, 0], h[k, 1], h[k, 2]
    else:
        hx, hy, hz = 0.0, 0.0, 0.0
    fx, fy, fz, gx, gy, gz, dis_n, work_t, hx, hy, hz = _hertz(
        nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, est, ktr, alpha, alpha_t, mu, dt, hx, hy, hz, fric)
    if fric:
        h[k, 0] = hx
        h[k, 1] = hy
        h[k, 2] = hz
    return fx, fy, fz, gx, gy, gz, dis_n, work_t


# The wall pass inlines it (in _wall_slots: a call per contact made the pass markedly slower);
# the body pass calls it (a handful of contacts, where inlining would only lengthen the cold
# compile, in numba's IR inliner).
_contact_inline = njit(inline="always", **JIT)(_contact_py)
_contact = njit(**JITF)(_contact_py)
_jkr_contact_inline = njit(inline="always", **JIT)(_jkr_contact_py)
_jkr_contact = njit(**JITF)(_jkr_contact_py)
