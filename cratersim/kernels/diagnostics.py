"""What the Python side asks of a state: non-finite rows, elastic energy, contacts, voxels."""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .contact import _jkr_break, _jkr_energy, _jkr_radius
from .jit import (ALPHA_GAMMA, ALPHA_ROLLING, FP_LX, FP_LY, FP_LZ, FRICTION_COHESION, FRICTION_ROLLING, IP_FRICTION,
    IP_WALLS, JIT, PERIODIC_X, PERIODIC_Y, WALL_BITS, _without_nrt)
from .periodic import _image, _image_any


@njit(inline="always", **JIT)
def _pair_d2(pos, i, j, fp_, ip):
    """|x_j - x_i|^2, by the nearest image on periodic axes (box.periodic)."""
    dx = pos[j, 0] - pos[i, 0]
    dy = pos[j, 1] - pos[i, 1]
    dz = pos[j, 2] - pos[i, 2]
    if (ip[IP_WALLS] & PERIODIC_X) != 0:
        dx = _image(dx, fp_[FP_LX])
    if (ip[IP_WALLS] & PERIODIC_Y) != 0:
        dy = _image(dy, fp_[FP_LY])
    return dx ** 2 + dy ** 2 + dz ** 2


@njit(parallel=True, **JIT)
def _finite_rows(pos, vel, bad):
    for i in prange(pos.shape[0]):
        ok = True
        for d in range(3):
            if not (math.isfinite(pos[i, d]) and math.isfinite(vel[i, d])):
                ok = False
        bad[i] = 0 if ok else 1


def first_nonfinite(pos, vel):
    bad = np.empty(pos.shape[0], dtype=np.int8)
    _finite_rows(pos, vel, bad)
    idx = np.flatnonzero(bad)
    return int(idx[0]) if len(idx) else -1


@njit(inline="always", **JIT)
def _jkr_a(dn, reff, est, gam):
    """The contact radius of a JKR contact that holds at overlap dn (Hertz's sqrt(R* dn) for gam = 0)."""
    if gam <= 0.0:
        return math.sqrt(reff * dn) if dn > 0.0 else 0.0
    b = _jkr_break(reff, est, gam)
    return _jkr_radius(dn if dn > -b else -b, reff, est, gam)


@njit(**_without_nrt(), **JIT)
def elastic_energy(pos, rad, mat, nstart, nj, hist, wslot, whist, est, ktr, estw, ktrw, fp_, ip,
                   bpos, brad, bmat, bstart, bcand, bhist, alph, alphw):
    """Elastic energy: normal (Hertz, all contacts), tangential springs of grain pairs and bodies,
    tangential springs at walls; serial, deterministic.  With rolling resistance the rolling
    springs' energy k_r theta^2 / 2 (contact._rolling) counts with the tangential springs'.  With
    JKR adhesion a contact is one whose flag (the history's last column) is set, also at a
    negative overlap; its normal energy is the JKR contact's (contact._jkr_energy), and the
    stiffnesses take its contact radius.  Returns the normal, tangential and wall tangential
    energies, the contacts, wall contacts and body contacts, and the adhesive parts of the
    normal energy (the JKR energy less the Hertz energy at the same overlap) of the pair and
    body contacts and of the wall contacts (0 without adhesion)."""
    n = pos.shape[0]
    en = 0.0
    et = 0.0
    etw = 0.0
    ea = 0.0
    eaw = 0.0
    fric = ip[IP_FRICTION] != 0
    roll = (ip[IP_FRICTION] & FRICTION_ROLLING) != 0
    coh = (ip[IP_FRICTION] & FRICTION_COHESION) != 0
    fcol = hist.shape[1] - 1
    cnt = 0
    for i in range(n):
        for k in range(nstart[i], nstart[i + 1]):
            j = nj[k]
            d = math.sqrt(_pair_d2(pos, i, j, fp_, ip))
            dn = rad[i] + rad[j] - d
            if coh:
                if hist[k, fcol] != 0.0:
                    cnt += 1
                    reff = rad[i] * rad[j] / (rad[i] + rad[j])
                    e = est[mat[i], mat[j]]
                    u, h = _jkr_energy(dn, reff, e, alph[mat[i], mat[j], ALPHA_GAMMA])
                    en += u
                    ea += u - h
                    kn = 4.0 / 3.0 * e * _jkr_a(dn, reff, e, alph[mat[i], mat[j], ALPHA_GAMMA])
                    ks = ktr[mat[i], mat[j]] * kn
                    et += 0.5 * ks * (hist[k, 0] ** 2 + hist[k, 1] ** 2 + hist[k, 2] ** 2)
                    if roll:
                        kr = 2.25 * kn * (alph[mat[i], mat[j], ALPHA_ROLLING] * reff) ** 2
                        et += 0.5 * kr * (hist[k, 3] ** 2 + hist[k, 4] ** 2 + hist[k, 5] ** 2)
            elif dn > 0.0:
                cnt += 1
                reff = rad[i] * rad[j] / (rad[i] + rad[j])
                e = est[mat[i], mat[j]]
                en += 8.0 / 15.0 * e * math.sqrt(reff) * dn ** 2.5
                if fric:
                    ks = ktr[mat[i], mat[j]] * 4.0 / 3.0 * e * math.sqrt(reff * dn)
                    et += 0.5 * ks * (hist[k, 0] ** 2 + hist[k, 1] ** 2 + hist[k, 2] ** 2)
                if roll:
                    kr = 2.25 * 4.0 / 3.0 * e * math.sqrt(reff * dn) * (alph[mat[i], mat[j], ALPHA_ROLLING] * reff) ** 2
                    et += 0.5 * kr * (hist[k, 3] ** 2 + hist[k, 4] ** 2 + hist[k, 5] ** 2)
    mask = ip[IP_WALLS] & WALL_BITS
    L = (fp_[FP_LX], fp_[FP_LY], fp_[FP_LZ])
    cw = 0
    for i in range(n):
        for w in range(6):
            if (mask >> w) & 1 == 0:
                continue
            ax = w // 2
            gap = pos[i, ax] if w % 2 == 0 else L[ax] - pos[i, ax]
            dn = rad[i] - gap
            if coh:
                s = wslot[i]
                if s >= 0 and whist[s, w, fcol] != 0.0:
                    cw += 1
                    e = estw[mat[i]]
                    gm = alphw[mat[i], ALPHA_GAMMA]
                    u, h = _jkr_energy(dn, rad[i], e, gm)
                    en += u
                    eaw += u - h
                    kn = 4.0 / 3.0 * e * _jkr_a(dn, rad[i], e, gm)
                    etw += 0.5 * ktrw[mat[i]] * kn * (whist[s, w, 0] ** 2 + whist[s, w, 1] ** 2 + whist[s, w, 2] ** 2)
                    if roll:
                        kr = 2.25 * kn * (alphw[mat[i], ALPHA_ROLLING] * rad[i]) ** 2
                        etw += 0.5 * kr * (whist[s, w, 3] ** 2 + whist[s, w, 4] ** 2 + whist[s, w, 5] ** 2)
            elif dn > 0.0:
                cw += 1
                e = estw[mat[i]]
                en += 8.0 / 15.0 * e * math.sqrt(rad[i]) * dn ** 2.5
                if fric:
                    ks = ktrw[mat[i]] * 4.0 / 3.0 * e * math.sqrt(rad[i] * dn)
                    s = wslot[i]
                    if s >= 0:
                        etw += 0.5 * ks * (whist[s, w, 0] ** 2 + whist[s, w, 1] ** 2 + whist[s, w, 2] ** 2)
                        if roll:
                            kr = 2.25 * 4.0 / 3.0 * e * math.sqrt(rad[i] * dn) * (alphw[mat[i], ALPHA_ROLLING] * rad[i]) ** 2
                            etw += 0.5 * kr * (whist[s, w, 3] ** 2 + whist[s, w, 4] ** 2 + whist[s, w, 5] ** 2)
    cb = 0
    for b in range(bpos.shape[0]):
        for k in range(bstart[b], bstart[b + 1]):
            i = bcand[k]
            bx = bpos[b, 0] - pos[i, 0]
            by = bpos[b, 1] - pos[i, 1]
            if (ip[IP_WALLS] & PERIODIC_X) != 0:
                bx = _image_any(bx, fp_[FP_LX])
            if (ip[IP_WALLS] & PERIODIC_Y) != 0:
                by = _image_any(by, fp_[FP_LY])
            d = math.sqrt(bx ** 2 + by ** 2 + (bpos[b, 2] - pos[i, 2]) ** 2)
            dn = rad[i] + brad[b] - d
            if coh:
                if bhist[k, fcol] != 0.0:
                    cb += 1
                    reff = rad[i] * brad[b] / (rad[i] + brad[b])
                    e = est[mat[i], bmat[b]]
                    gm = alph[mat[i], bmat[b], ALPHA_GAMMA]
                    u, h = _jkr_energy(dn, reff, e, gm)
                    en += u
                    ea += u - h
                    kn = 4.0 / 3.0 * e * _jkr_a(dn, reff, e, gm)
                    et += 0.5 * ktr[mat[i], bmat[b]] * kn * (bhist[k, 0] ** 2 + bhist[k, 1] ** 2 + bhist[k, 2] ** 2)
                    if roll:
                        kr = 2.25 * kn * (alph[mat[i], bmat[b], ALPHA_ROLLING] * reff) ** 2
                        et += 0.5 * kr * (bhist[k, 3] ** 2 + bhist[k, 4] ** 2 + bhist[k, 5] ** 2)
            elif dn > 0.0:
                cb += 1
                reff = rad[i] * brad[b] / (rad[i] + brad[b])
                e = est[mat[i], bmat[b]]
                en += 8.0 / 15.0 * e * math.sqrt(reff) * dn ** 2.5
                if fric:
                    ks = ktr[mat[i], bmat[b]] * 4.0 / 3.0 * e * math.sqrt(reff * dn)
                    et += 0.5 * ks * (bhist[k, 0] ** 2 + bhist[k, 1] ** 2 + bhist[k, 2] ** 2)
                if roll:
                    kr = 2.25 * 4.0 / 3.0 * e * math.sqrt(reff * dn) * (alph[mat[i], bmat[b], ALPHA_ROLLING] * reff) ** 2
                    et += 0.5 * kr * (bhist[k, 3] ** 2 + bhist[k, 4] ** 2 + bhist[k, 5] ** 2)
    return en, et, etw, cnt, cw, cb, ea, eaw


@njit(**JIT)
def contacts_per_grain(pos, rad, nstart, nj, counts_out, fp_, ip):
    """The touching listed pairs of each grain (by the nearest image on periodic axes)."""
    n = pos.shape[0]
    for i in range(n):
        counts_out[i] = 0
    for i in range(n):
        for k in range(nstart[i], nstart[i + 1]):
            j = nj[k]
            d2 = _pair_d2(pos, i, j, fp_, ip)
            rs = rad[i] + rad[j]
            if d2 < rs * rs:
                counts_out[i] += 1
                counts_out[j] += 1


@njit(**JIT)
def voxel_fill(pos, rad, lo, hi, nv, mask):
    """Mark voxels (centres) of the box [lo, hi] that lie inside any sphere (serial)."""
    h0 = (hi[0] - lo[0]) / nv[0]
    h1 = (hi[1] - lo[1]) / nv[1]
    h2 = (hi[2] - lo[2]) / nv[2]
    for i in range(pos.shape[0]):
        r = rad[i]
        x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
        if x + r < lo[0] or x - r > hi[0] or y + r < lo[1] or y - r > hi[1] or z + r < lo[2] or z - r > hi[2]:
            continue
        a0 = max(0, int((x - r - lo[0]) / h0))
        a1 = min(nv[0] - 1, int((x + r - lo[0]) / h0))
        b0 = max(0, int((y - r - lo[1]) / h1))
        b1 = min(nv[1] - 1, int((y + r - lo[1]) / h1))
        c0 = max(0, int((z - r - lo[2]) / h2))
        c1 = min(nv[2] - 1, int((z + r - lo[2]) / h2))
        r2 = r * r
        for a in range(a0, a1 + 1):
            px = lo[0] + (a + 0.5) * h0 - x
            for b in range(b0, b1 + 1):
                py = lo[1] + (b + 0.5) * h1 - y
                for c in range(c0, c1 + 1):
                    pz = lo[2] + (c + 0.5) * h2 - z
                    if px * px + py * py + pz * pz <= r2:
                        mask[a, b, c] = 1
