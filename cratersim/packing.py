"""Geometric sequential deposition ("drop and roll", Visscher & Bolsterli 1972): a bed in seconds.

Grains are dropped one at a time, in id order, at a seeded random (x, y): each falls vertically
to the first grain (or the floor) it meets, rolls down over it until it touches a second, rolls
in the groove of the two until it touches a third, and stays where the three (or the floor, or a
side wall among them) hold it up against gravity: the upward vertical is a non-negative sum of
the contact normals.  Where the test fails, the support whose weight is negative is let go and
the grain rolls on.  The result is a mechanically stable packing without overlaps that the
deposit stage then relaxes under gravity at the contact law's own stiffness (stages/deposit.py).

Positions depend only on the radii, the box and the random numbers (keyed by seed and id), never
on threads: the kernel is serial (384,000 grains in a few seconds).

Periodic sides (box.periodic; `per`: bit 0 x, bit 1 y): there the grains are dropped anywhere
across the period, meet the nearest image of every grain (every difference of two positions is
taken the short way round), the side planes are not supports, the cells of that axis tile the
period and wrap, and a grain at rest is wrapped into [0, L).  Without them every step is the
walled one, to the bit.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

#: supports: sphere index >= 0, or a plane: FLOOR, X0, X1, Y0, Y1 (negative codes)
FLOOR, X0, X1, Y0, Y1 = -1, -2, -3, -4, -5
NONE = -100
#: moves a grain may take before it is left where it is (counted in the result)
MAX_MOVES = 400


@njit(cache=True)
def _plane(code, ri, Lx, Ly):
    """(w, h) of the plane of centres p.w = h that a grain of radius ri touches on that side."""
    if code == FLOOR:
        return 0.0, 0.0, 1.0, ri
    if code == X0:
        return 1.0, 0.0, 0.0, ri
    if code == X1:
        return -1.0, 0.0, 0.0, -(Lx - ri)
    if code == Y0:
        return 0.0, 1.0, 0.0, ri
    return 0.0, -1.0, 0.0, -(Ly - ri)


@njit(cache=True)
def _img(d, L, per):
    """A coordinate difference to its nearest image across the period L (per), for |d| < 3 L / 2."""
    if per:
        if d > 0.5 * L:
            return d - L
        if d < -0.5 * L:
            return d + L
    return d


@njit(cache=True)
def _normal(code, px, py, pz, pos, ri, rad, Lx, Ly, per=0):
    """Unit contact normal on the grain at p from support `code` (pointing into the grain)."""
    if code >= 0:
        dx = _img(px - pos[code, 0], Lx, per & 1)
        dy = _img(py - pos[code, 1], Ly, per & 2)
        dz = pz - pos[code, 2]
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        return dx / d, dy / d, dz / d
    wx, wy, wz, _ = _plane(code, ri, Lx, Ly)
    return wx, wy, wz


@njit(cache=True)
def _cell(x, cs, m):
    c = int(x / cs)
    if c < 0:
        return 0
    if c >= m:
        return m - 1
    return c


@njit(cache=True)
def _ccell(x, cs, m, L, per):
    """The cell of x along a horizontal axis: clamped (_cell), or on a periodic one the period's
    own cells (width L / m) modulo m."""
    if per:
        return int(math.floor(x / (L / m))) % m
    return _cell(x, cs, m)


@njit(cache=True)
def _span(c, w, m, per):
    """The cells within w of cell c (their indices q % m for q in the range returned): clipped,
    or wrapped on a periodic axis (all of them, once, where the axis has fewer than 2 w + 1)."""
    if not per:
        return max(c - w, 0), min(c + w + 1, m)
    if m < 2 * w + 1:
        return 0, m
    return c - w, c + w + 1


@njit(cache=True)
def _insert(i, pos, cs, nx, ny, nz, head, nxt, Lx=0.0, Ly=0.0, per=0):
    c = (_ccell(pos[i, 0], cs, nx, Lx, per & 1)
         + nx * (_ccell(pos[i, 1], cs, ny, Ly, per & 2) + ny * _cell(pos[i, 2], cs, nz)))
    nxt[i] = head[c]
    head[c] = i


@njit(cache=True)
def _fall(px, py, pz, ri, pos, rad, cs, nx, ny, nz, head, nxt, rmax, Lx=0.0, Ly=0.0, per=0):
    """Height to which a grain at (px, py, pz) falls, and what it lands on (index or FLOOR)."""
    top = pz + 1e-9 * ri  # (what touches it from above now does not stop a fall)
    best = ri
    what = FLOOR
    cx = _ccell(px, cs, nx, Lx, per & 1)
    cy = _ccell(py, cs, ny, Ly, per & 2)
    y0, y1 = _span(cy, 1, ny, per & 2)
    x0, x1 = _span(cx, 1, nx, per & 1)
    for cz in range(nz - 1, -1, -1):
        # nothing in this layer or below can hold the grain higher than best
        if what != FLOOR and (cz + 1) * cs + ri + rmax < best:
            break
        for qy in range(y0, y1):
            yy = qy % ny
            for qx in range(x0, x1):
                xx = qx % nx
                j = head[xx + nx * (yy + ny * cz)]
                while j >= 0:
                    dx = _img(px - pos[j, 0], Lx, per & 1)
                    dy = _img(py - pos[j, 1], Ly, per & 2)
                    D = ri + rad[j]
                    h2 = dx * dx + dy * dy
                    if h2 < D * D:
                        z = pos[j, 2] + math.sqrt(D * D - h2)
                        if z > best and z <= top:
                            best = z
                            what = j
                    j = nxt[j]
    return best, what


@njit(cache=True)
def _first_contact(c0, e1, e2, rho, psi0, psi_end, ri, pos, rad, cs, nx, ny, nz, head, nxt,
                   s0, s1, leaving, Lx, Ly, tol, per=0):
    """Along p(psi) = c0 + rho (cos psi e1 + sin psi e2), psi falling from psi0 to psi_end: the
    first psi at which the grain touches a sphere or a plane other than s0, s1 (psi, code).
    `leaving`, a support just let go, does not count where it touches at psi0 (the grain leaves it
    there), only if the path comes back into it."""
    best = psi_end
    what = NONE
    cx = _ccell(c0[0], cs, nx, Lx, per & 1)
    cy = _ccell(c0[1], cs, ny, Ly, per & 2)
    cz = _cell(c0[2], cs, nz)
    for code in range(FLOOR, Y1 - 1, -1):  # the planes FLOOR .. Y1
        if code == s0 or code == s1:
            continue
        if ((code == X0 or code == X1) and (per & 1) != 0) or ((code == Y0 or code == Y1) and (per & 2) != 0):
            continue  # no side plane on a periodic axis
        wx, wy, wz, hh = _plane(code, ri, Lx, Ly)
        a = rho * (e1[0] * wx + e1[1] * wy + e1[2] * wz)
        b = rho * (e2[0] * wx + e2[1] * wy + e2[2] * wz)
        c = hh - (c0[0] * wx + c0[1] * wy + c0[2] * wz)
        r = _entry(a, b, c, psi0, best, tol * rho, code != leaving)
        if r > best:
            best = r
            what = code
    y0, y1 = _span(cy, 2, ny, per & 2)
    x0, x1 = _span(cx, 2, nx, per & 1)
    for zz in range(max(cz - 2, 0), min(cz + 3, nz)):
        for qy in range(y0, y1):
            yy = qy % ny
            for qx in range(x0, x1):
                xx = qx % nx
                k = head[xx + nx * (yy + ny * zz)]
                while k >= 0:
                    if k != s0 and k != s1:
                        dx = _img(c0[0] - pos[k, 0], Lx, per & 1)
                        dy = _img(c0[1] - pos[k, 1], Ly, per & 2)
                        dz = c0[2] - pos[k, 2]
                        D = ri + rad[k]
                        d2 = dx * dx + dy * dy + dz * dz
                        reach = rho + D
                        if d2 < reach * reach:
                            # |p - c_k|^2 - D^2 = d2 + rho^2 + 2 rho (cos psi d.e1 + sin psi d.e2) - D^2
                            a = 2.0 * rho * (dx * e1[0] + dy * e1[1] + dz * e1[2])
                            b = 2.0 * rho * (dx * e2[0] + dy * e2[1] + dz * e2[2])
                            c = D * D - d2 - rho * rho
                            r = _entry(a, b, c, psi0, best, tol * D * D, k != leaving)
                            if r > best:
                                best = r
                                what = k
                    k = nxt[k]
    return best, what


@njit(cache=True)
def _entry(a, b, c, psi0, lo, tol, immediate):
    """The largest psi in (lo, psi0] where g = a cos psi + b sin psi - c turns negative as psi
    falls (g > 0: apart), or -inf.  A contact already touching at psi0 and closing counts at psi0
    (if immediate)."""
    g0 = a * math.cos(psi0) + b * math.sin(psi0) - c
    dg0 = -a * math.sin(psi0) + b * math.cos(psi0)  # dg/dpsi: closing as psi falls when > 0
    if abs(g0) <= tol:
        if dg0 > 0.0 and immediate:
            return psi0
    elif g0 < 0.0:
        return -np.inf  # already overlapping (round-off): leave it to the relaxation
    A = math.hypot(a, b)
    if A == 0.0 or abs(c) > A:
        return -np.inf
    phi = math.atan2(b, a)
    t = math.acos(c / A)
    out = -np.inf
    for s in (phi + t, phi - t):
        # bring into (psi0 - 2 pi, psi0]
        while s > psi0:
            s -= 2.0 * math.pi
        while s <= psi0 - 2.0 * math.pi:
            s += 2.0 * math.pi
        if s > lo and s < psi0 - 1e-9 and (-a * math.sin(s) + b * math.cos(s)) > 0.0 and s > out:
            out = s
    return out


@njit(cache=True)
def _circle(pos, j, ax, ay, az, D, off, c0):
    """The circle of centres at distance D from grain j's centre in the plane a distance off from
    it along the unit axis a: its centre into c0, its radius returned (-1: no such circle)."""
    r2 = D * D - off * off
    if r2 <= 0.0:
        return -1.0
    c0[0] = pos[j, 0] + off * ax
    c0[1] = pos[j, 1] + off * ay
    c0[2] = pos[j, 2] + off * az
    return math.sqrt(r2)


@njit(cache=True)
def _weights2(n1x, n1y, n1z, n2x, n2y, n2z):
    """Up-vector's components on two normals (least squares on their span)."""
    g11 = n1x * n1x + n1y * n1y + n1z * n1z
    g22 = n2x * n2x + n2y * n2y + n2z * n2z
    g12 = n1x * n2x + n1y * n2y + n1z * n2z
    det = g11 * g22 - g12 * g12
    if det < 1e-14:
        return -1.0, -1.0
    return (g22 * n1z - g12 * n2z) / det, (g11 * n2z - g12 * n1z) / det


@njit(cache=True)
def _weights3(N):
    """w with N^T w = e_z (N's rows the three normals); all -1 if the normals are coplanar."""
    a, b, c = N[0], N[1], N[2]
    det = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
           + a[2] * (b[0] * c[1] - b[1] * c[0]))
    if abs(det) < 1e-10:
        return -1.0, -1.0, -1.0
    # Cramer on [a b c]^T-columns: w0 a + w1 b + w2 c = e_z
    w0 = (b[0] * c[1] - b[1] * c[0]) / det
    w1 = (c[0] * a[1] - c[1] * a[0]) / det
    w2 = (a[0] * b[1] - a[1] * b[0]) / det
    return w0, w1, w2


@njit(cache=True)
def sequential_pack(rad, Lx, Ly, ux, uy, ua, cs, nz, pos, stats, per=0):
    """Drop grains 0..n-1 at (r + ux (Lx - 2r), r + uy (Ly - 2r)) (on a periodic axis: ux Lx, uy Ly)
    and let each roll to rest.

    ua: a random angle per grain, for the direction off a grain it lands on dead centre.
    cs, nz: the cell grid (cs >= the largest diameter; the top layer takes what is above).
    pos: out (n x 3).  stats: out [grains left after MAX_MOVES, largest top, moves in all].
    """
    n = rad.shape[0]
    nx = max(1, int(Lx / cs))
    ny = max(1, int(Ly / cs))
    cs_x = Lx / nx
    cs_y = Ly / ny
    cs = max(cs, max(cs_x, cs_y))
    head = np.full(nx * ny * nz, -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    rmax = 0.0
    for i in range(n):
        rmax = max(rmax, rad[i])
    c0 = np.zeros(3)
    e1 = np.zeros(3)
    e2 = np.zeros(3)
    N = np.zeros((3, 3))
    sup = np.full(3, NONE, np.int64)
    tol = 1e-9
    stuck = 0
    moves = 0
    top = 0.0
    for i in range(n):
        ri = rad[i]
        px = ux[i] * Lx if per & 1 else ri + ux[i] * (Lx - 2.0 * ri)
        py = uy[i] * Ly if per & 2 else ri + uy[i] * (Ly - 2.0 * ri)
        pz = np.inf  # dropped from above everything
        ns = 0  # supports held
        leaving = NONE  # the support just let go
        falling = True
        done = False
        for it in range(MAX_MOVES):
            moves += 1
            if falling:
                pz, what = _fall(px, py, pz, ri, pos, rad, cs, nx, ny, nz, head, nxt, rmax, Lx, Ly, per)
                if what == FLOOR:
                    done = True
                    break
                # the side walls it may touch are picked up by the roll as contacts at psi0
                sup[0] = what
                ns = 1
                falling = False
                leaving = NONE
                continue
            if ns == 3:
                for a in range(3):
                    nx_, ny_, nz_ = _normal(sup[a], px, py, pz, pos, ri, rad, Lx, Ly, per)
                    N[a, 0] = nx_
                    N[a, 1] = ny_
                    N[a, 2] = nz_
                w0, w1, w2 = _weights3(N)
                if w0 >= 0.0 and w1 >= 0.0 and w2 >= 0.0:
                    done = True
                    break
                # let go of the most negative (a coplanar set: of the highest support)
                drop = 0
                if w1 < w0 and w1 <= w2:
                    drop = 1
                elif w2 < w0 and w2 < w1:
                    drop = 2
                if w0 == -1.0 and w1 == -1.0 and w2 == -1.0:
                    hz = -np.inf
                    for a in range(3):
                        za = pos[sup[a], 2] if sup[a] >= 0 else (0.0 if sup[a] == FLOOR else pz)
                        if za > hz:
                            hz = za
                            drop = a
                leaving = sup[drop]
                sup[drop] = sup[2]
                sup[2] = NONE
                ns = 2
                continue
            if ns == 2:
                s0, s1 = sup[0], sup[1]
                if s0 < 0 and s1 < 0:
                    # two walls (a corner): slide down it
                    falling = True
                    continue
                n1x, n1y, n1z = _normal(s0, px, py, pz, pos, ri, rad, Lx, Ly, per)
                n2x, n2y, n2z = _normal(s1, px, py, pz, pos, ri, rad, Lx, Ly, per)
                wa, wb = _weights2(n1x, n1y, n1z, n2x, n2y, n2z)
                if wa < 0.0 or wb < 0.0:
                    # one contact pulls: keep the other (the one with the larger weight)
                    keep = s0 if wa >= wb else s1
                    leaving = s1 if wa >= wb else s0
                    sup[0] = keep
                    sup[1] = NONE
                    ns = 1
                    continue
                # the circle of centres touching both
                if s0 < 0 or s1 < 0:
                    sp = s1 if s0 < 0 else s0
                    pl = s0 if s0 < 0 else s1
                    ax, ay, az, hh = _plane(pl, ri, Lx, Ly)
                    off = hh - (pos[sp, 0] * ax + pos[sp, 1] * ay + pos[sp, 2] * az)
                    rho = _circle(pos, sp, ax, ay, az, ri + rad[sp], off, c0)
                    if rho < 0.0:
                        falling = True
                        continue
                    # a side wall pushes horizontally: the grain stays on the sphere while its
                    # normal points up (beta = e_z . e_r >= 0), then slides down the wall
                    bmin = 0.0
                    lose = -1
                else:
                    Dj = ri + rad[s0]
                    Dk = ri + rad[s1]
                    ax = _img(pos[s1, 0] - pos[s0, 0], Lx, per & 1)
                    ay = _img(pos[s1, 1] - pos[s0, 1], Ly, per & 2)
                    az = pos[s1, 2] - pos[s0, 2]
                    L = math.sqrt(ax * ax + ay * ay + az * az)
                    ax /= L
                    ay /= L
                    az /= L
                    t = (Dj * Dj - Dk * Dk + L * L) / (2.0 * L)
                    rho = _circle(pos, s0, ax, ay, az, Dj, t, c0)
                    if rho < 0.0:
                        falling = True
                        continue
                    # e_z = A (p - c_j) + B (p - c_k) + (along the path): A, B >= 0 while
                    # beta = e_z . e_r is at least beta_A = -a_z rho / (L - t) and beta_B = a_z rho / t
                    bA = -az * rho / (L - t) if L - t > 1e-12 * L else -np.inf
                    bB = az * rho / t if t > 1e-12 * L else -np.inf
                    bmin = max(bA, bB)
                    lose = 0 if bA >= bB else 1
                # e1: toward the circle's lowest point
                gx = az * ax
                gy = az * ay
                gz = -1.0 + az * az
                gl = math.sqrt(gx * gx + gy * gy + gz * gz)
                if gl < 1e-9:
                    # axis vertical: no way down along the circle; let go of the upper support
                    za = pos[s0, 2] if s0 >= 0 else -np.inf
                    zb = pos[s1, 2] if s1 >= 0 else -np.inf
                    leaving = s0 if za >= zb else s1
                    sup[0] = s1 if za >= zb else s0
                    sup[1] = NONE
                    ns = 1
                    continue
                e1[0] = gx / gl
                e1[1] = gy / gl
                e1[2] = gz / gl
                qx = _img(px - c0[0], Lx, per & 1)
                qy = _img(py - c0[1], Ly, per & 2)
                qz = pz - c0[2]
                q1 = qx * e1[0] + qy * e1[1] + qz * e1[2]
                rx = qx - q1 * e1[0]
                ry = qy - q1 * e1[1]
                rz = qz - q1 * e1[2]
                rl = math.sqrt(rx * rx + ry * ry + rz * rz)
                if rl < 1e-12 * rho:
                    if q1 > 0.0:
                        done = True  # at the bottom of the groove
                        break
                    e2[0] = ay * e1[2] - az * e1[1]
                    e2[1] = az * e1[0] - ax * e1[2]
                    e2[2] = ax * e1[1] - ay * e1[0]
                else:
                    e2[0] = rx / rl
                    e2[1] = ry / rl
                    e2[2] = rz / rl
                psi0 = math.atan2(rl, q1)
                # beta = cos psi e1_z falls with psi: the roll ends where a contact stops pushing
                psi_end = math.acos(min(1.0, max(-1.0, bmin / e1[2]))) if bmin > -np.inf else 0.0
                if psi_end < psi0:
                    psi, what = _first_contact(c0, e1, e2, rho, psi0, psi_end, ri, pos, rad, cs, nx, ny, nz,
                                               head, nxt, s0, s1, leaving, Lx, Ly, tol, per)
                else:
                    psi, what = psi0, NONE
                px = c0[0] + rho * (math.cos(psi) * e1[0] + math.sin(psi) * e2[0])
                py = c0[1] + rho * (math.cos(psi) * e1[1] + math.sin(psi) * e2[1])
                pz = c0[2] + rho * (math.cos(psi) * e1[2] + math.sin(psi) * e2[2])
                if what == NONE:
                    if psi_end <= 0.0:
                        done = True  # wedged at the bottom of the groove, both pushing
                        break
                    if lose < 0:
                        falling = True  # off the sphere, down the wall
                        leaving = NONE
                        continue
                    leaving = s0 if lose == 0 else s1
                    sup[0] = s1 if lose == 0 else s0
                    sup[1] = NONE
                    ns = 1
                    continue
                if what == FLOOR:
                    done = True
                    break
                sup[2] = what
                ns = 3
                leaving = NONE
                continue
            # ns == 1
            s0 = sup[0]
            if s0 < 0:
                falling = True  # a side wall alone holds nothing up
                continue
            D = ri + rad[s0]
            qx = _img(px - pos[s0, 0], Lx, per & 1)
            qy = _img(py - pos[s0, 1], Ly, per & 2)
            qz = pz - pos[s0, 2]
            hl = math.sqrt(qx * qx + qy * qy)
            if qz <= 0.0:
                falling = True  # at or below the equator: it falls off
                continue
            c0[0] = pos[s0, 0]
            c0[1] = pos[s0, 1]
            c0[2] = pos[s0, 2]
            e1[0] = 0.0
            e1[1] = 0.0
            e1[2] = -1.0
            if hl < 1e-12 * D:
                e2[0] = math.cos(ua[i])
                e2[1] = math.sin(ua[i])
            else:
                e2[0] = qx / hl
                e2[1] = qy / hl
            e2[2] = 0.0
            psi0 = math.atan2(hl, -qz)
            psi, what = _first_contact(c0, e1, e2, D, psi0, 0.5 * math.pi, ri, pos, rad, cs, nx, ny, nz,
                                       head, nxt, s0, NONE, leaving, Lx, Ly, tol, per)
            px = c0[0] + D * (math.cos(psi) * e1[0] + math.sin(psi) * e2[0])
            py = c0[1] + D * (math.cos(psi) * e1[1] + math.sin(psi) * e2[1])
            pz = c0[2] + D * (math.cos(psi) * e1[2] + math.sin(psi) * e2[2])
            if what == NONE:
                # off the equator: a small push outward so the fall does not land on it again
                px += 1e-9 * D * e2[0]
                py += 1e-9 * D * e2[1]
                falling = True
                continue
            if what == FLOOR:
                done = True
                break
            sup[1] = what
            ns = 2
            leaving = NONE
        if not done:
            stuck += 1
        # keep it inside the box (round-off at the walls; across a periodic side: wrapped)
        px = px % Lx if per & 1 else min(max(px, ri), Lx - ri)
        py = py % Ly if per & 2 else min(max(py, ri), Ly - ri)
        pos[i, 0] = px
        pos[i, 1] = py
        pos[i, 2] = max(pz, ri)
        _insert(i, pos, cs, nx, ny, nz, head, nxt, Lx, Ly, per)
        top = max(top, pos[i, 2] + ri)
    stats[0] = stuck
    stats[1] = top
    stats[2] = moves


def sequential_positions(deck, n: int, radii: np.ndarray) -> tuple[np.ndarray, dict]:
    """The deck's grains dropped and rolled to rest in its box (random numbers keyed by seed and id);
    and the count of grains left after MAX_MOVES without a three-point rest (the relaxation settles them)."""
    from .errors import DeckError
    from .rng import uniform
    L = deck.box.size
    rmax = float(radii.max())
    if L[0] < 2 * rmax or L[1] < 2 * rmax:
        raise DeckError(f"box.size {L}: narrower than one grain of radius {rmax:g} m")
    ids = np.arange(n)
    seed = deck.particles.seed
    ux, uy = uniform(seed, ids, 11), uniform(seed, ids, 12)
    ua = 2.0 * math.pi * uniform(seed, ids, 13)
    cs = 2.0 * rmax
    # a grid up to twice the height of a bed at a solid fraction of 0.5 (the top layer takes the rest)
    height = 2.0 * float(np.sum(4.0 / 3.0 * math.pi * radii ** 3)) / (0.5 * L[0] * L[1]) + 4 * cs
    nz = max(1, int(height / cs))
    pos = np.zeros((n, 3))
    stats = np.zeros(3)
    per = (1 if "x" in deck.box.periodic else 0) | (2 if "y" in deck.box.periodic else 0)
    sequential_pack(np.ascontiguousarray(radii, dtype=np.float64), float(L[0]), float(L[1]), ux, uy, ua, cs, nz,
                    pos, stats, per)
    top = float(stats[1])
    if deck.box.lid and top > L[2]:
        raise DeckError(f"box.size {L}: the {n} grains, stacked by deposit.method = \"sequential\", reach "
                        f"z = {top:.4g} m above the lid at {L[2]:g} m: enlarge box.size[2] or lower "
                        f"particles.count (or particles.fill_height)")
    return pos, dict(unrested=int(stats[0]), top=top)
