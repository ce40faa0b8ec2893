"""Large bodies (the projectile): their contacts with their candidate grains, their kick."""
from __future__ import annotations

import math

from numba import njit

from .contact import _contact, _jkr_contact, _rolling, _rolling_spring
from .jit import (ALPHA_GAMMA, ALPHA_NORMAL, ALPHA_ROLLING, ALPHA_TANGENT, FP_LX, FP_LY, FRICTION_COHESION,
    FRICTION_ROLLING, IP_WALLS, JIT, JITF, JKR_REACH, PERIODIC_X, PERIODIC_Y, _without_nrt)
from .periodic import _image_any


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def body_forces(pos, vel, omg, dv, dw, rad, mass, mat, bpos, bvel, bomg, bdv, bdw, brad, bmass, bmat,
                bstart, bcand, bhist, bf, bt, bdis, est, ktr, alph, mu, dt, fric, bovl, fp_, ip):
    """Body-grain contacts: one slot per candidate; summed serially afterwards (in advance).
    With rolling resistance (jit.FRICTION_ROLLING) bt[k, 3:6] is the rolling torque M on the body
    (-M on the grain; contact._rolling) and bhist[k, 3:6] its spring.  With JKR adhesion
    (jit.FRICTION_COHESION, contact._jkr) bhist[k, -1] is the contact's flag, and a contact that
    holds is evaluated out to a gap of JKR_REACH (r_i + r_b).  On periodic axes (box.periodic) a
    grain meets the body as its nearest image."""
    nb = bpos.shape[0]
    roll = (fric & FRICTION_ROLLING) != 0
    coh = (fric & FRICTION_COHESION) != 0
    fcol = bhist.shape[1] - 1
    perx = (ip[IP_WALLS] & PERIODIC_X) != 0
    pery = (ip[IP_WALLS] & PERIODIC_Y) != 0
    Lx = fp_[FP_LX]
    Ly = fp_[FP_LY]
    for b in range(nb):
        for k in range(bstart[b], bstart[b + 1]):
            i = bcand[k]
            dx = bpos[b, 0] - pos[i, 0]
            dy = bpos[b, 1] - pos[i, 1]
            dz = bpos[b, 2] - pos[i, 2]
            if perx:
                dx = _image_any(dx, Lx)
            if pery:
                dy = _image_any(dy, Ly)
            ri = rad[i]
            rb = brad[b]
            rs = ri + rb
            d2 = dx * dx + dy * dy + dz * dz
            bovl[k] = 0.0
            lim = rs
            if coh:
                lim = rs * (1.0 + JKR_REACH) if bhist[k, fcol] != 0.0 else rs
            if d2 >= lim * lim:
                bf[k, 0] = 0.0
                bf[k, 1] = 0.0
                bf[k, 2] = 0.0
                bdis[k, 0] = 0.0
                bdis[k, 1] = 0.0
                if fric:
                    bhist[k, 0] = 0.0
                    bhist[k, 1] = 0.0
                    bhist[k, 2] = 0.0
                    bt[k, 0] = 0.0
                    bt[k, 1] = 0.0
                    bt[k, 2] = 0.0
                    if roll:
                        for c in range(3, 6):
                            bhist[k, c] = 0.0
                            bt[k, c] = 0.0
                    if coh:
                        bhist[k, fcol] = 0.0
                continue
            dist = math.sqrt(d2)
            nx = dx / dist
            ny = dy / dist
            nz = dz / dist
            dn = rs - dist
            bovl[k] = dn / ri
            reff = ri * rb / rs
            mi = mass[i]
            mb = bmass[b]
            meff = mi * mb / (mi + mb)
            vx = bvel[b, 0] - vel[i, 0]
            vy = bvel[b, 1] - vel[i, 1]
            vz = bvel[b, 2] - vel[i, 2]
            ux = vx + bdv[b, 0] - dv[i, 0]
            uy = vy + bdv[b, 1] - dv[i, 1]
            uz = vz + bdv[b, 2] - dv[i, 2]
            ci = ri - 0.5 * dn
            cb = rb - 0.5 * dn
            if fric:
                wx = -cb * bomg[b, 0] - ci * omg[i, 0]
                wy = -cb * bomg[b, 1] - ci * omg[i, 1]
                wz = -cb * bomg[b, 2] - ci * omg[i, 2]
                vx += wy * nz - wz * ny
                vy += wz * nx - wx * nz
                vz += wx * ny - wy * nx
                wx -= cb * bdw[b, 0] + ci * dw[i, 0]
                wy -= cb * bdw[b, 1] + ci * dw[i, 1]
                wz -= cb * bdw[b, 2] + ci * dw[i, 2]
                ux += wy * nz - wz * ny
                uy += wz * nx - wx * nz
                uz += wx * ny - wy * nx
            mi_ = mat[i]
            mb_ = bmat[b]
            if coh:
                fx, fy, fz, gx, gy, gz, dsn, dst, live, kn, fcap, sl = _jkr_contact(
                    nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, est[mi_, mb_], ktr[mi_, mb_],
                    alph[mi_, mb_, ALPHA_NORMAL], alph[mi_, mb_, ALPHA_TANGENT], mu[mi_, mb_], alph[mi_, mb_, ALPHA_GAMMA],
                    dt, bhist, k, fcol, fric)
                bovl[k] = dn / ri if live else 0.0
                bf[k, 0] = fx
                bf[k, 1] = fy
                bf[k, 2] = fz
                bdis[k, 0] = dsn
                bdis[k, 1] = dst
                bt[k, 0] = ny * gz - nz * gy
                bt[k, 1] = nz * gx - nx * gz
                bt[k, 2] = nx * gy - ny * gx
                if roll:
                    mx, my, mz, wr, rx, ry, rz = _rolling_spring(
                        nx, ny, nz, kn, fcap, sl, vx * nx + vy * ny + vz * nz, reff, alph[mi_, mb_, ALPHA_ROLLING], dt,
                        omg[i, 0] - bomg[b, 0], omg[i, 1] - bomg[b, 1], omg[i, 2] - bomg[b, 2],
                        (omg[i, 0] + dw[i, 0]) - (bomg[b, 0] + bdw[b, 0]),
                        (omg[i, 1] + dw[i, 1]) - (bomg[b, 1] + bdw[b, 1]), (omg[i, 2] + dw[i, 2]) - (bomg[b, 2] + bdw[b, 2]),
                        bhist[k, 3], bhist[k, 4], bhist[k, 5])
                    z = 0.0
                    bt[k, 3] = mx if live else z
                    bt[k, 4] = my if live else z
                    bt[k, 5] = mz if live else z
                    bhist[k, 3] = rx if live else z
                    bhist[k, 4] = ry if live else z
                    bhist[k, 5] = rz if live else z
                    bdis[k, 1] = dst + (wr if live else z)
                continue
            fx, fy, fz, gx, gy, gz, dsn, dst = _contact(
                nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, est[mi_, mb_], ktr[mi_, mb_],
                alph[mi_, mb_, ALPHA_NORMAL], alph[mi_, mb_, ALPHA_TANGENT], mu[mi_, mb_], dt, bhist, k, fric)
            bf[k, 0] = fx
            bf[k, 1] = fy
            bf[k, 2] = fz
            bdis[k, 0] = dsn
            bdis[k, 1] = dst
            if fric:
                bt[k, 0] = ny * gz - nz * gy
                bt[k, 1] = nz * gx - nx * gz
                bt[k, 2] = nx * gy - ny * gx
            if roll:
                # i the grain, j the body: the grain's spin less the body's
                mx, my, mz, wr, rx, ry, rz = _rolling(
                    nx, ny, nz, dn, reff, meff, vx * nx + vy * ny + vz * nz, est[mi_, mb_], alph[mi_, mb_, ALPHA_NORMAL],
                    alph[mi_, mb_, ALPHA_ROLLING], dt, omg[i, 0] - bomg[b, 0], omg[i, 1] - bomg[b, 1],
                    omg[i, 2] - bomg[b, 2], (omg[i, 0] + dw[i, 0]) - (bomg[b, 0] + bdw[b, 0]),
                    (omg[i, 1] + dw[i, 1]) - (bomg[b, 1] + bdw[b, 1]), (omg[i, 2] + dw[i, 2]) - (bomg[b, 2] + bdw[b, 2]),
                    bhist[k, 3], bhist[k, 4], bhist[k, 5], fric)
                bt[k, 3] = mx
                bt[k, 4] = my
                bt[k, 5] = mz
                bhist[k, 3] = rx
                bhist[k, 4] = ry
                bhist[k, 5] = rz
                bdis[k, 1] = dst + wr


@njit(**JIT, no_cpython_wrapper=True)
def _kick_bodies(bvel, bomg, bfrc, btrq, binvm, binvI, dt, fric):
    """The closing half kick of the large bodies."""
    for b in range(bvel.shape[0]):
        h = 0.5 * dt * binvm[b]
        for d in range(3):
            bvel[b, d] += h * bfrc[b, d]
            if fric:
                bomg[b, d] += 0.5 * dt * binvI[b] * btrq[b, d]
