"""The wall contacts of the grains that hold a wall slot."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .contact import _contact_inline, _jkr_contact_inline, _rolling, _rolling_spring
from .jit import (ALPHA_GAMMA, ALPHA_NORMAL, ALPHA_ROLLING, ALPHA_TANGENT, FRICTION_COHESION, FRICTION_ROLLING, JITF,
    JKR_REACH, _without_nrt)


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def _wall_slots(lo, hi, pos, vel, omg, dv, dw, frc, trq, rad, mass, mat, wgrain, whist, fdw, tdw, ovl, mask,
                Lx, Ly, Lz, estw, ktrw, alphw, muw, dt, fric):
    """Grain-wall contacts of the wall slots lo..hi-1 (called by pair_forces for each row block's
    grains).  A grain has a slot when it was within reach of a wall at the last list build: no
    other grain can touch one before the next build.  A slot writes only its own grain's rows.
    (A function, not a parallel loop's body: numba's parfor passes made that compile longer
    and the code slower; docs/performance.md.)  With rolling resistance (jit.FRICTION_ROLLING) the
    wall's rolling torque on the grain (contact._rolling, R* = the grain's radius, the wall still)
    goes with the tangential torque, its spring in whist[s, w, 3:6].  With JKR adhesion
    (jit.FRICTION_COHESION; contact._jkr, R* = the grain's radius) the flag of a wall contact is
    whist[s, w, -1], and a contact that holds is evaluated out to a gap of JKR_REACH r."""
    roll = (fric & FRICTION_ROLLING) != 0
    coh = (fric & FRICTION_COHESION) != 0
    fcol = whist.shape[2] - 1
    for s in range(lo, hi):
        i = np.uint64(wgrain[s])  # (unsigned: see pair_forces)
        ri = rad[i]
        mi = mass[i]
        m = mat[i]
        hrow = whist[0]
        if fric:
            hrow = whist[s]
        # the wall force less its elastic normal part, and its torque: their work is booked
        # after the kick, with the full-step velocity (stable for strong wall dashpots)
        fdw[s, 0] = 0.0
        fdw[s, 1] = 0.0
        fdw[s, 2] = 0.0
        if fric:
            tdw[s, 0] = 0.0
            tdw[s, 1] = 0.0
            tdw[s, 2] = 0.0
        for w in range(6):
            if (mask >> w) & 1 == 0:
                continue
            ax = w // 2
            side = w % 2
            x = pos[i, ax]
            if side == 0:
                gap = x
            else:
                gap = (Lx if ax == 0 else (Ly if ax == 1 else Lz)) - x
            dn = ri - gap
            reach = 0.0
            if coh:
                reach = -JKR_REACH * ri if whist[s, w, fcol] != 0.0 else 0.0
            if dn <= reach:
                if fric:
                    whist[s, w, 0] = 0.0
                    whist[s, w, 1] = 0.0
                    whist[s, w, 2] = 0.0
                    if roll:
                        whist[s, w, 3] = 0.0
                        whist[s, w, 4] = 0.0
                        whist[s, w, 5] = 0.0
                    if coh:
                        whist[s, w, fcol] = 0.0
                continue
            if dn / ri > ovl[i]:
                ovl[i] = dn / ri
            # n points from the grain to the wall
            nx = 0.0
            ny = 0.0
            nz = 0.0
            sgn = -1.0 if side == 0 else 1.0
            if ax == 0:
                nx = sgn
            elif ax == 1:
                ny = sgn
            else:
                nz = sgn
            vx = -vel[i, 0]
            vy = -vel[i, 1]
            vz = -vel[i, 2]
            ux = vx - dv[i, 0]
            uy = vy - dv[i, 1]
            uz = vz - dv[i, 2]
            ci = ri - dn  # the contact point lies on the wall plane
            if fric:
                wx = -ci * omg[i, 0]
                wy = -ci * omg[i, 1]
                wz = -ci * omg[i, 2]
                vx += wy * nz - wz * ny
                vy += wz * nx - wx * nz
                vz += wx * ny - wy * nx
                wx -= ci * dw[i, 0]
                wy -= ci * dw[i, 1]
                wz -= ci * dw[i, 2]
                ux += wy * nz - wz * ny
                uy += wz * nx - wx * nz
                uz += wx * ny - wy * nx
            if coh:
                fx, fy, fz, gx, gy, gz, dsn, dst, live, kn, fcap, sl = _jkr_contact_inline(
                    nx, ny, nz, dn, ri, mi, vx, vy, vz, ux, uy, uz, estw[m], ktrw[m], alphw[m, ALPHA_NORMAL],
                    alphw[m, ALPHA_TANGENT], muw[m], alphw[m, ALPHA_GAMMA], dt, hrow, w, fcol, fric)
                # the wall force less its Hertz part (the adhesion's work is booked with it)
                fel = 4.0 / 3.0 * estw[m] * math.sqrt(ri * dn) * dn if dn > 0.0 else 0.0
                frc[i, 0] += fx
                frc[i, 1] += fy
                frc[i, 2] += fz
                fdw[s, 0] += fx + fel * nx
                fdw[s, 1] += fy + fel * ny
                fdw[s, 2] += fz + fel * nz
                tx_ = ci * (ny * gz - nz * gy)
                ty_ = ci * (nz * gx - nx * gz)
                tz_ = ci * (nx * gy - ny * gx)
                if roll:
                    mx, my, mz, _wr, rx, ry, rz = _rolling_spring(
                        nx, ny, nz, kn, fcap, sl, vx * nx + vy * ny + vz * nz, ri, alphw[m, ALPHA_ROLLING], dt,
                        omg[i, 0], omg[i, 1], omg[i, 2], omg[i, 0] + dw[i, 0], omg[i, 1] + dw[i, 1],
                        omg[i, 2] + dw[i, 2], whist[s, w, 3], whist[s, w, 4], whist[s, w, 5])
                    whist[s, w, 3] = rx if live else 0.0
                    whist[s, w, 4] = ry if live else 0.0
                    whist[s, w, 5] = rz if live else 0.0
                    tx_ -= mx if live else 0.0
                    ty_ -= my if live else 0.0
                    tz_ -= mz if live else 0.0
                trq[i, 0] += tx_
                trq[i, 1] += ty_
                trq[i, 2] += tz_
                tdw[s, 0] += tx_
                tdw[s, 1] += ty_
                tdw[s, 2] += tz_
                continue
            fx, fy, fz, gx, gy, gz, dsn, dst = _contact_inline(
                nx, ny, nz, dn, ri, mi, vx, vy, vz, ux, uy, uz, estw[m], ktrw[m], alphw[m, ALPHA_NORMAL], alphw[m, ALPHA_TANGENT], muw[m], dt,
                hrow, w, fric)
            frc[i, 0] += fx
            frc[i, 1] += fy
            frc[i, 2] += fz
            fel = 4.0 / 3.0 * estw[m] * math.sqrt(ri * dn) * dn
            fdw[s, 0] += fx + fel * nx
            fdw[s, 1] += fy + fel * ny
            fdw[s, 2] += fz + fel * nz
            if fric:
                tx_ = ci * (ny * gz - nz * gy)
                ty_ = ci * (nz * gx - nx * gz)
                tz_ = ci * (nx * gy - ny * gx)
                if roll:
                    # the rolling torque on the grain, -M (its work is booked with tdw's)
                    mx, my, mz, _wr, rx, ry, rz = _rolling(
                        nx, ny, nz, dn, ri, mi, vx * nx + vy * ny + vz * nz, estw[m], alphw[m, ALPHA_NORMAL],
                        alphw[m, ALPHA_ROLLING], dt, omg[i, 0], omg[i, 1], omg[i, 2], omg[i, 0] + dw[i, 0],
                        omg[i, 1] + dw[i, 1], omg[i, 2] + dw[i, 2], whist[s, w, 3], whist[s, w, 4], whist[s, w, 5],
                        fric)
                    whist[s, w, 3] = rx
                    whist[s, w, 4] = ry
                    whist[s, w, 5] = rz
                    tx_ -= mx
                    ty_ -= my
                    tz_ -= mz
                trq[i, 0] += tx_
                trq[i, 1] += ty_
                trq[i, 2] += tz_
                tdw[s, 0] += tx_
                tdw[s, 1] += ty_
                tdw[s, 2] += tz_
