"""The contact law of one pair: Hertz spring-dashpot with a Coulomb slider (docs/model.md sec. 2)."""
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
