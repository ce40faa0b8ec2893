"""The pair pass: the list walked, touching pairs gathered into batches, forces summed in list order."""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .blocks import BALANCE_STEPS, _balance, _block_rows
from .contact import _hertz, _jkr, _rolling, _rolling_spring
from .jit import (ALPHA_GAMMA, ALPHA_NORMAL, ALPHA_ROLLING, ALPHA_TANGENT, FP_LX, FP_LY, FP_LZ,
    FRICTION_COHESION, FRICTION_ROLLING, IP_WALLS, JITF, JKR_REACH, PERIODIC_X, PERIODIC_Y, WALL_BITS, _cycles,
    _without_nrt)
from .periodic import _image


# ----------------------------------------------------------------------------------------
# forces

# The pair pass evaluates its touching pairs in batches: a run of rows is walked, each touching
# pair's inputs are gathered into structure-of-arrays buffers (field f of lane q at
# G[f * BST + q]), and _batch evaluates the lanes in one loop that LLVM vectorises (4 contacts
# per AVX2 instruction).  A contact is a long chain of dependent square roots and divisions;
# one at a time it leaves the FP units waiting.  BST is a compile-time constant, so that LLVM
# sees that the fields do not overlap, and not a power of two, so that the fields do not share L1 cache sets.
BATCH = 256  # lanes of a batch (touching pairs, cross pairs included), summed by one flush
BST = 264
# a batch's gathered fields, G[f * BST + q] for lane q: the distance vector d (j minus i), the
# radii, the masses, the relative velocity at the half step v and the full step u (j minus i),
# the spins w and their half-kicks dw of i and j, the pair's constants (E*, k_s/k_n, the damping
# multipliers jit.ALPHA_NORMAL and ALPHA_TANGENT, mu) and the tangential spring h (the history);
# with rolling resistance (jit.FRICTION_ROLLING) also mu_r and the rolling spring's rotation
# theta (history columns 3..5), fields no other case gathers; with JKR adhesion
# (jit.FRICTION_COHESION) the pair's work of adhesion gamma and the history's flag
G_DX = 0
G_DY = 1
G_DZ = 2
G_RI = 3
G_RJ = 4
G_MI = 5
G_MJ = 6
G_VX = 7
G_VY = 8
G_VZ = 9
G_UX = 10
G_UY = 11
G_UZ = 12
G_WIX = 13
G_WIY = 14
G_WIZ = 15
G_WJX = 16
G_WJY = 17
G_WJZ = 18
G_DWIX = 19
G_DWIY = 20
G_DWIZ = 21
G_DWJX = 22
G_DWJY = 23
G_DWJZ = 24
G_EST = 25
G_KTR = 26
G_ALPHA_N = 27
G_ALPHA_T = 28
G_MU = 29
G_HX = 30
G_HY = 31
G_HZ = 32
G_MUR = 33
G_RX = 34
G_RY = 35
G_RZ = 36
G_GAM = 37
G_FLAG = 38
NGF = 39
# its results, O[f * BST + q] (the cross pairs' slot columns of xc in the same order): the force
# on i, n x g (g the tangential force on i, for the torques), the lever arms ci and cj, the normal
# dashpot's dissipation and the tangential work of the step (the rolling spring's work included),
# overlap / smaller radius, the new h; with rolling resistance the rolling torque M on j (-M on
# i) and the new theta (xc has NOF_ROLL columns with it, NOF_BASE without); with JKR adhesion the
# new flag (whether the contact holds: xc has NOF columns)
O_FX = 0
O_FY = 1
O_FZ = 2
O_NGX = 3
O_NGY = 4
O_NGZ = 5
O_CI = 6
O_CJ = 7
O_DIS_N = 8
O_WORK_T = 9
O_OVER = 10
O_HX = 11
O_HY = 12
O_HZ = 13
NOF_BASE = 14
O_MX = 14
O_MY = 15
O_MZ = 16
O_RX = 17
O_RY = 18
O_RZ = 19
NOF_ROLL = 20
O_FLAG = 20
NOF = 21


@njit(inline="always", **JITF)
def _gather(G, q, i, j, vel, omg, dv, dw, rad, mass, mat, est, ktr, alph, mu, fric, one):
    """Lane q of a batch: the pair of grains i and j (unsigned indices; the distance vector and
    the history are written by the walk, which has them).  one >= 0: every grain is of material
    one, whose constants _one_material put in every lane."""
    G[G_RI * BST + q] = rad[i]
    G[G_RJ * BST + q] = rad[j]
    G[G_MI * BST + q] = mass[i]
    G[G_MJ * BST + q] = mass[j]
    vx = vel[j, 0] - vel[i, 0]
    vy = vel[j, 1] - vel[i, 1]
    vz = vel[j, 2] - vel[i, 2]
    G[G_VX * BST + q] = vx
    G[G_VY * BST + q] = vy
    G[G_VZ * BST + q] = vz
    G[G_UX * BST + q] = vx + dv[j, 0] - dv[i, 0]
    G[G_UY * BST + q] = vy + dv[j, 1] - dv[i, 1]
    G[G_UZ * BST + q] = vz + dv[j, 2] - dv[i, 2]
    if one < 0:
        a = np.uint64(mat[i])
        b = np.uint64(mat[j])
        G[G_EST * BST + q] = est[a, b]
        G[G_KTR * BST + q] = ktr[a, b]
        G[G_ALPHA_N * BST + q] = alph[a, b, ALPHA_NORMAL]
        G[G_ALPHA_T * BST + q] = alph[a, b, ALPHA_TANGENT]
        G[G_MU * BST + q] = mu[a, b]
        if fric & FRICTION_ROLLING:
            G[G_MUR * BST + q] = alph[a, b, ALPHA_ROLLING]
        if fric & FRICTION_COHESION:
            G[G_GAM * BST + q] = alph[a, b, ALPHA_GAMMA]
    if fric:
        G[G_WIX * BST + q] = omg[i, 0]
        G[G_WIY * BST + q] = omg[i, 1]
        G[G_WIZ * BST + q] = omg[i, 2]
        G[G_WJX * BST + q] = omg[j, 0]
        G[G_WJY * BST + q] = omg[j, 1]
        G[G_WJZ * BST + q] = omg[j, 2]
        G[G_DWIX * BST + q] = dw[i, 0]
        G[G_DWIY * BST + q] = dw[i, 1]
        G[G_DWIZ * BST + q] = dw[i, 2]
        G[G_DWJX * BST + q] = dw[j, 0]
        G[G_DWJY * BST + q] = dw[j, 1]
        G[G_DWJZ * BST + q] = dw[j, 2]


@njit(inline="always", **JITF)
def _put_lane(G, E, ul, dx, dy, dz, tag, i, j):
    """Lane ul of a batch: the distance vector, the pair (or slot) tag and the grains i, j."""
    G[G_DX * BST + ul] = dx
    G[G_DY * BST + ul] = dy
    G[G_DZ * BST + ul] = dz
    E[0, ul] = tag
    E[1, ul] = i
    E[2, ul] = j


@njit(inline="always", **JITF)
def _peek_history(G, ul, hist, k, roll, fcol):
    """The history of pair k into lane ul, read only (a cross pair: both its blocks read it during
    the pass; pair_forces writes it, new or cleared, after); roll: the rolling spring's too;
    fcol > 0: the JKR flag's column."""
    G[G_HX * BST + ul] = hist[k, 0]
    G[G_HY * BST + ul] = hist[k, 1]
    G[G_HZ * BST + ul] = hist[k, 2]
    if roll:
        G[G_RX * BST + ul] = hist[k, 3]
        G[G_RY * BST + ul] = hist[k, 4]
        G[G_RZ * BST + ul] = hist[k, 5]
    if fcol > 0:
        G[G_FLAG * BST + ul] = hist[k, fcol]


@njit(inline="always", **JITF)
def _take_history(G, ul, hist, k, roll, fcol):
    """The history of pair k goes with lane ul; a pair that does not touch keeps it cleared (a
    touching one gets its new history when the batch is summed)."""
    _peek_history(G, ul, hist, k, roll, fcol)
    if fcol > 0:
        hist[k, fcol] = 0.0
    hist[k, 0] = 0.0
    hist[k, 1] = 0.0
    hist[k, 2] = 0.0
    if roll:
        hist[k, 3] = 0.0
        hist[k, 4] = 0.0
        hist[k, 5] = 0.0


@njit(**JITF, no_cpython_wrapper=True)
def _one_material(G, one, est, ktr, alph, mu):
    """Material one's constants into every lane of a batch (one >= 0: all grains are of it, and
    _gather leaves these fields alone: the common case gathers fewer fields)."""
    if one >= 0:
        a = np.uint64(one)
        for q in range(BATCH):
            G[G_EST * BST + q] = est[a, a]
            G[G_KTR * BST + q] = ktr[a, a]
            G[G_ALPHA_N * BST + q] = alph[a, a, ALPHA_NORMAL]
            G[G_ALPHA_T * BST + q] = alph[a, a, ALPHA_TANGENT]
            G[G_MU * BST + q] = mu[a, a]
            G[G_MUR * BST + q] = alph[a, a, ALPHA_ROLLING]
            G[G_GAM * BST + q] = alph[a, a, ALPHA_GAMMA]


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def _lanes(m, G, E, vel, omg, dv, dw, rad, mass, mat, est, ktr, alph, mu, fric, one):
    """Gather lanes 0..m-1 (E[1, q], E[2, q]: the grains i and j of lane q)."""
    # two loops, each with its own constant: a branch on `one` inside the one loop made the
    # gather slower on both paths
    if one < 0:
        for q in range(m):
            uq = np.uint64(q)
            _gather(G, uq, np.uint64(E[1, uq]), np.uint64(E[2, uq]), vel, omg, dv, dw, rad, mass, mat, est, ktr,
                    alph, mu, fric, -1)
    else:
        for q in range(m):
            uq = np.uint64(q)
            _gather(G, uq, np.uint64(E[1, uq]), np.uint64(E[2, uq]), vel, omg, dv, dw, rad, mass, mat, est, ktr,
                    alph, mu, fric, 0)


@njit(**JITF, no_cpython_wrapper=True)
def _batch(m, G, O, dt, fric):
    """Evaluate lanes 0..m-1 of a gathered batch G into O (fields: NGF, NOF).  One contact
    point in the middle of the overlap: lever arms ci + cj = distance, so that contact moments
    balance and angular momentum is conserved (the rolling torques are equal and opposite:
    _batch_rolling, a loop of its own after this one, so that this one stays as it is without
    them: the rolling code inside this loop, behind a branch, cost 13 % of a step with rolling
    off, docs/performance.md)."""
    for q in range(m):
        dx = G[G_DX * BST + q]
        dy = G[G_DY * BST + q]
        dz = G[G_DZ * BST + q]
        ri = G[G_RI * BST + q]
        rj = G[G_RJ * BST + q]
        mi = G[G_MI * BST + q]
        mj = G[G_MJ * BST + q]
        rs = ri + rj
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        inv = 1.0 / dist
        nx = dx * inv
        ny = dy * inv
        nz = dz * inv
        dn = rs - dist
        r_over = dn / min(ri, rj)
        reff = ri * rj / rs
        meff = mi * mj / (mi + mj)
        vx = G[G_VX * BST + q]
        vy = G[G_VY * BST + q]
        vz = G[G_VZ * BST + q]
        ux = G[G_UX * BST + q]
        uy = G[G_UY * BST + q]
        uz = G[G_UZ * BST + q]
        ci = ri - 0.5 * dn
        cj = rj - 0.5 * dn
        hx = 0.0
        hy = 0.0
        hz = 0.0
        if fric:
            # contact point velocities: i at +ci n, j at -cj n
            wx = -cj * G[G_WJX * BST + q] - ci * G[G_WIX * BST + q]
            wy = -cj * G[G_WJY * BST + q] - ci * G[G_WIY * BST + q]
            wz = -cj * G[G_WJZ * BST + q] - ci * G[G_WIZ * BST + q]
            vx += wy * nz - wz * ny
            vy += wz * nx - wx * nz
            vz += wx * ny - wy * nx
            wx -= cj * G[G_DWJX * BST + q] + ci * G[G_DWIX * BST + q]
            wy -= cj * G[G_DWJY * BST + q] + ci * G[G_DWIY * BST + q]
            wz -= cj * G[G_DWJZ * BST + q] + ci * G[G_DWIZ * BST + q]
            ux += wy * nz - wz * ny
            uy += wz * nx - wx * nz
            uz += wx * ny - wy * nx
            hx = G[G_HX * BST + q]
            hy = G[G_HY * BST + q]
            hz = G[G_HZ * BST + q]
        fx, fy, fz, gx, gy, gz, dsn, dst, hx, hy, hz = _hertz(
            nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, G[G_EST * BST + q], G[G_KTR * BST + q],
            G[G_ALPHA_N * BST + q], G[G_ALPHA_T * BST + q], G[G_MU * BST + q], dt, hx, hy, hz, fric)
        O[O_FX * BST + q] = fx
        O[O_FY * BST + q] = fy
        O[O_FZ * BST + q] = fz
        O[O_NGX * BST + q] = ny * gz - nz * gy
        O[O_NGY * BST + q] = nz * gx - nx * gz
        O[O_NGZ * BST + q] = nx * gy - ny * gx
        O[O_CI * BST + q] = ci
        O[O_CJ * BST + q] = cj
        O[O_DIS_N * BST + q] = dsn
        O[O_WORK_T * BST + q] = dst
        O[O_OVER * BST + q] = r_over
        O[O_HX * BST + q] = hx
        O[O_HY * BST + q] = hy
        O[O_HZ * BST + q] = hz
    if (fric & FRICTION_ROLLING) != 0:
        _batch_rolling(m, G, O, dt, fric)


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def _batch_rolling(m, G, O, dt, fric):
    """The rolling springs of lanes 0..m-1 (contact._rolling), after _batch has evaluated them:
    the torque M on j (O_M*), the new rotation (O_R*), its work added to O_WORK_T.  The contact
    geometry is taken again from G; the normal speed is the translational one (the spins add
    only tangential velocity at the contact point)."""
    for q in range(m):
        dx = G[G_DX * BST + q]
        dy = G[G_DY * BST + q]
        dz = G[G_DZ * BST + q]
        ri = G[G_RI * BST + q]
        rj = G[G_RJ * BST + q]
        mi = G[G_MI * BST + q]
        mj = G[G_MJ * BST + q]
        rs = ri + rj
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        inv = 1.0 / dist
        nx = dx * inv
        ny = dy * inv
        nz = dz * inv
        dn = rs - dist
        reff = ri * rj / rs
        meff = mi * mj / (mi + mj)
        vdot = G[G_VX * BST + q] * nx + G[G_VY * BST + q] * ny + G[G_VZ * BST + q] * nz
        # the rolling spring: the spins of i less those of j, at the half and the full step
        wix = G[G_WIX * BST + q]
        wiy = G[G_WIY * BST + q]
        wiz = G[G_WIZ * BST + q]
        wjx = G[G_WJX * BST + q]
        wjy = G[G_WJY * BST + q]
        wjz = G[G_WJZ * BST + q]
        mx, my, mz, wr, rx, ry, rz = _rolling(
            nx, ny, nz, dn, reff, meff, vdot, G[G_EST * BST + q], G[G_ALPHA_N * BST + q],
            G[G_MUR * BST + q], dt, wix - wjx, wiy - wjy, wiz - wjz,
            (wix + G[G_DWIX * BST + q]) - (wjx + G[G_DWJX * BST + q]),
            (wiy + G[G_DWIY * BST + q]) - (wjy + G[G_DWJY * BST + q]),
            (wiz + G[G_DWIZ * BST + q]) - (wjz + G[G_DWJZ * BST + q]),
            G[G_RX * BST + q], G[G_RY * BST + q], G[G_RZ * BST + q], fric)
        O[O_WORK_T * BST + q] += wr
        O[O_MX * BST + q] = mx
        O[O_MY * BST + q] = my
        O[O_MZ * BST + q] = mz
        O[O_RX * BST + q] = rx
        O[O_RY * BST + q] = ry
        O[O_RZ * BST + q] = rz


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def _batch_jkr(m, G, O, dt, fric):
    """_batch for JKR adhesion (jit.FRICTION_COHESION: contact._jkr, with the rolling spring
    where FRICTION_ROLLING is set too): lanes 0..m-1 of G into O, the new flag in O_FLAG.  A lane
    whose contact does not hold (a flagged pair beyond its break, gathered because the walk
    reaches JKR_REACH further for it) comes out zero, its relative overlap -1 (not touching: the
    cross pairs' column sums skip it); one that holds at a negative overlap has it 0."""
    roll = (fric & FRICTION_ROLLING) != 0
    for q in range(m):
        dx = G[G_DX * BST + q]
        dy = G[G_DY * BST + q]
        dz = G[G_DZ * BST + q]
        ri = G[G_RI * BST + q]
        rj = G[G_RJ * BST + q]
        mi = G[G_MI * BST + q]
        mj = G[G_MJ * BST + q]
        rs = ri + rj
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        inv = 1.0 / dist
        nx = dx * inv
        ny = dy * inv
        nz = dz * inv
        dn = rs - dist
        r_over = dn / min(ri, rj)
        reff = ri * rj / rs
        meff = mi * mj / (mi + mj)
        vx = G[G_VX * BST + q]
        vy = G[G_VY * BST + q]
        vz = G[G_VZ * BST + q]
        ux = G[G_UX * BST + q]
        uy = G[G_UY * BST + q]
        uz = G[G_UZ * BST + q]
        vdot = vx * nx + vy * ny + vz * nz  # the translational normal speed (the rolling spring's)
        ci = ri - 0.5 * dn
        cj = rj - 0.5 * dn
        wx = -cj * G[G_WJX * BST + q] - ci * G[G_WIX * BST + q]
        wy = -cj * G[G_WJY * BST + q] - ci * G[G_WIY * BST + q]
        wz = -cj * G[G_WJZ * BST + q] - ci * G[G_WIZ * BST + q]
        vx += wy * nz - wz * ny
        vy += wz * nx - wx * nz
        vz += wx * ny - wy * nx
        wx -= cj * G[G_DWJX * BST + q] + ci * G[G_DWIX * BST + q]
        wy -= cj * G[G_DWJY * BST + q] + ci * G[G_DWIY * BST + q]
        wz -= cj * G[G_DWJZ * BST + q] + ci * G[G_DWIZ * BST + q]
        ux += wy * nz - wz * ny
        uy += wz * nx - wx * nz
        uz += wx * ny - wy * nx
        fx, fy, fz, gx, gy, gz, dsn, dst, hx, hy, hz, live, kn, fcap, sl = _jkr(
            nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, G[G_EST * BST + q], G[G_KTR * BST + q],
            G[G_ALPHA_N * BST + q], G[G_ALPHA_T * BST + q], G[G_MU * BST + q], G[G_GAM * BST + q],
            G[G_FLAG * BST + q], dt, G[G_HX * BST + q], G[G_HY * BST + q], G[G_HZ * BST + q], fric)
        O[O_FX * BST + q] = fx
        O[O_FY * BST + q] = fy
        O[O_FZ * BST + q] = fz
        O[O_NGX * BST + q] = ny * gz - nz * gy
        O[O_NGY * BST + q] = nz * gx - nx * gz
        O[O_NGZ * BST + q] = nx * gy - ny * gx
        O[O_CI * BST + q] = ci
        O[O_CJ * BST + q] = cj
        O[O_DIS_N * BST + q] = dsn
        O[O_WORK_T * BST + q] = dst
        O[O_OVER * BST + q] = (r_over if r_over > 0.0 else 0.0) if live else -1.0
        O[O_HX * BST + q] = hx
        O[O_HY * BST + q] = hy
        O[O_HZ * BST + q] = hz
        O[O_FLAG * BST + q] = 1.0 if live else 0.0
        if roll:
            wix = G[G_WIX * BST + q]
            wiy = G[G_WIY * BST + q]
            wiz = G[G_WIZ * BST + q]
            wjx = G[G_WJX * BST + q]
            wjy = G[G_WJY * BST + q]
            wjz = G[G_WJZ * BST + q]
            mx, my, mz, wr, rx, ry, rz = _rolling_spring(
                nx, ny, nz, kn, fcap, sl, vdot, reff, G[G_MUR * BST + q], dt, wix - wjx, wiy - wjy, wiz - wjz,
                (wix + G[G_DWIX * BST + q]) - (wjx + G[G_DWJX * BST + q]),
                (wiy + G[G_DWIY * BST + q]) - (wjy + G[G_DWJY * BST + q]),
                (wiz + G[G_DWIZ * BST + q]) - (wjz + G[G_DWJZ * BST + q]),
                G[G_RX * BST + q], G[G_RY * BST + q], G[G_RZ * BST + q])
            O[O_WORK_T * BST + q] += wr
            O[O_MX * BST + q] = mx
            O[O_MY * BST + q] = my
            O[O_MZ * BST + q] = mz
            O[O_RX * BST + q] = rx
            O[O_RY * BST + q] = ry
            O[O_RZ * BST + q] = rz


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def _xflush(m, G, O, E, xc, dt, fric):
    """Evaluate a batch of cross pairs (E[0, q]: the slot of lane q) into their slots, the new
    history too (columns 11-13: the pair's row block reads hist meanwhile; pair_forces copies
    it back after the pass)."""
    if (fric & FRICTION_COHESION) != 0:
        _batch_jkr(m, G, O, dt, fric)
        nc = NOF
    else:
        _batch(m, G, O, dt, fric)
        nc = (NOF_ROLL if (fric & FRICTION_ROLLING) != 0 else NOF_BASE) if fric else O_HX
    for q in range(m):
        s = np.uint64(E[0, q])
        for c in range(nc):
            xc[s, c] = O[c * BST + q]


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def _cross_eval(s0, s1, G, O, E, pos, vel, omg, dv, dw, rad, mass, mat, nj, hist, xk, xr, xc, est, ktr, alph, mu, dt,
                fric, one, fp_, ip):
    """The cross pairs of slots s0..s1-1 (their j in this row block, their row i in an earlier
    one) into their slots of xc (column 10 = -1: the pair does not touch), in batches, for the
    block's column sums (pair_forces).  The row's block evaluates the same pairs from the same
    inputs with the same code for its row sums, so the two agree to the bit."""
    roll = (fric & FRICTION_ROLLING) != 0
    fcol = ((6 if roll else 3) if (fric & FRICTION_COHESION) != 0 else 0)  # the JKR flag's column, or 0
    perx = (ip[IP_WALLS] & PERIODIC_X) != 0  # box.periodic: the nearest image's distance (periodic._image)
    pery = (ip[IP_WALLS] & PERIODIC_Y) != 0
    Lx = fp_[FP_LX]
    Ly = fp_[FP_LY]
    m = np.int64(0)  # not a literal 0: numba would compile the batch kernels for it too
    for s in range(s0, s1):
        # every slot is written to lane m, which the next one overwrites if the pair does
        # not touch (no branch: whether a listed pair touches is a coin flip for the CPU)
        us = np.uint64(s)
        k = np.uint64(xk[us])
        i = np.uint64(xr[us])
        j = np.uint64(nj[k])
        dx = pos[j, 0] - pos[i, 0]
        dy = pos[j, 1] - pos[i, 1]
        dz = pos[j, 2] - pos[i, 2]
        if perx:
            dx = _image(dx, Lx)
        if pery:
            dy = _image(dy, Ly)
        rs = rad[i] + rad[j]
        ul = np.uint64(m)
        _put_lane(G, E, ul, dx, dy, dz, s, i, j)
        if fric:
            _peek_history(G, ul, hist, k, roll, fcol)
        xc[us, O_OVER] = -1.0
        if fcol > 0:
            # a JKR contact that holds is evaluated out to a gap of JKR_REACH rs (_batch_jkr
            # decides whether it still holds)
            rs = rs * (1.0 + JKR_REACH) if hist[k, fcol] != 0.0 else rs
        m += 1 if dx * dx + dy * dy + dz * dz < rs * rs else 0
        if m == BATCH:
            _lanes(m, G, E, vel, omg, dv, dw, rad, mass, mat, est, ktr, alph, mu, fric, one)
            _xflush(m, G, O, E, xc, dt, fric)
            m = np.int64(0)
    _lanes(m, G, E, vel, omg, dv, dw, rad, mass, mat, est, ktr, alph, mu, fric, one)
    _xflush(m, G, O, E, xc, dt, fric)


@njit(**JITF, no_cpython_wrapper=True)
def _flush(nl, cur, upto, G, O, E, R, hist, own, mass, colf, colt, frc, trq, acc, ovl, dt, g, fric, ghosts):
    """Sum a batch into the rows and columns of the pair pass (pair_forces), in lane order:
    evaluate the nl lanes (E[0, q]: the pair, or -1 for a cross pair, E[1, q], E[2, q]: the
    grains i and j), add them, and write the histories back (a cross pair adds to its row
    only: its column and history are its column block's, from its slot); rows
    cur..upto-1 are complete after this one and get their totals; the open row's partial sums
    stay in R.  Returns upto."""
    fcol = (((6 if (fric & FRICTION_ROLLING) != 0 else 3) if (fric & FRICTION_COHESION) != 0 else 0))
    if nl > 0:
        if fcol > 0:
            _batch_jkr(nl, G, O, dt, fric)
        else:
            _batch(nl, G, O, dt, fric)
    roll = (fric & FRICTION_ROLLING) != 0
    fxi = R[0]
    fyi = R[1]
    fzi = R[2]
    txi = R[3]
    tyi = R[4]
    tzi = R[5]
    dn_max = R[6]
    dis_n = R[7]
    dis_t = R[8]
    for e in range(nl + 1):
        q = np.uint64(e)
        i = upto if e == nl else E[1, q]
        while cur < i:
            # row cur is complete: its own pairs and (rows before it) its column
            u = np.uint64(cur)
            frc[u, 0] = fxi + colf[u, 0]
            frc[u, 1] = fyi + colf[u, 1]
            frc[u, 2] = (fzi - mass[u] * g) + colf[u, 2]
            if fric:
                trq[u, 0] = txi + colt[u, 0]
                trq[u, 1] = tyi + colt[u, 1]
                trq[u, 2] = tzi + colt[u, 2]
            acc[u, 0] += dis_n
            acc[u, 1] += dis_t
            ovl[u] = dn_max
            fxi = 0.0
            fyi = 0.0
            fzi = 0.0
            txi = 0.0
            tyi = 0.0
            tzi = 0.0
            dn_max = 0.0
            dis_n = 0.0
            dis_t = 0.0
            cur += 1
        if e == nl:
            break
        k = E[0, q]
        uj = np.uint64(E[2, q])
        fx = O[O_FX * BST + q]
        fy = O[O_FY * BST + q]
        fz = O[O_FZ * BST + q]
        cx = O[O_NGX * BST + q]
        cy = O[O_NGY * BST + q]
        cz = O[O_NGZ * BST + q]
        ci = O[O_CI * BST + q]
        dsn = O[O_DIS_N * BST + q]
        dst = O[O_WORK_T * BST + q]
        r_over = O[O_OVER * BST + q]
        if k >= 0:
            colf[uj, 0] -= fx
            colf[uj, 1] -= fy
            colf[uj, 2] -= fz
            if fric:
                cj = O[O_CJ * BST + q]
                colt[uj, 0] += cj * cx  # the torque on j
                colt[uj, 1] += cj * cy
                colt[uj, 2] += cj * cz
                uk = np.uint64(k)
                hist[uk, 0] = O[O_HX * BST + q]
                hist[uk, 1] = O[O_HY * BST + q]
                hist[uk, 2] = O[O_HZ * BST + q]
                if roll:
                    colt[uj, 0] += O[O_MX * BST + q]  # the rolling torque on j
                    colt[uj, 1] += O[O_MY * BST + q]
                    colt[uj, 2] += O[O_MZ * BST + q]
                    hist[uk, 3] = O[O_RX * BST + q]
                    hist[uk, 4] = O[O_RY * BST + q]
                    hist[uk, 5] = O[O_RZ * BST + q]
                if fcol > 0:
                    hist[uk, fcol] = O[O_FLAG * BST + q]
        fxi += fx
        fyi += fy
        fzi += fz
        dn_max = r_over if r_over > dn_max else dn_max
        if ghosts and own[np.uint64(i)] == 0:
            # MPI: a pair is booked on its row grain, by the rank that owns that grain (a pair
            # across a cut is computed on both ranks, in the row of the same grain on both:
            # their orders agree), so that the sums go as on one rank
            dsn = 0.0
            dst = 0.0
        dis_n += dsn
        dis_t += dst
        if fric:
            txi += ci * cx
            tyi += ci * cy
            tzi += ci * cz
            if roll:
                txi -= O[O_MX * BST + q]  # and on i
                tyi -= O[O_MY * BST + q]
                tzi -= O[O_MZ * BST + q]
    R[0] = fxi
    R[1] = fyi
    R[2] = fzi
    R[3] = txi
    R[4] = tyi
    R[5] = tzi
    R[6] = dn_max
    R[7] = dis_n
    R[8] = dis_t
    return cur


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def _pair_block(_cross_eval_, _wall_slots_, lo, hi, G, O, E, R, pos, vel, omg, dv, dw, frc, trq, rad, mass, mat, own,
                nstart, nj, hist, trs, xk, xr, xc, colf, colt, acc, ovl, est, ktr, alph, mu, dt, fric, g, ghosts,
                direct, one, wnum, wgrain, whist, fdw, tdw, fp_, ip, estw, ktrw, alphw, muw):
    """One row block of the pair pass (pair_forces): rows lo..hi-1, with the block's batch buffers
    G, O, E and its sums R (= bsum[blk]).  pair_forces runs the blocks in its parallel loop and
    calls this as a function pointer.  Apart from it, this code is compiled without reference
    counting (_without_nrt; in numba's outlined parallel loop it had NRT_incref/decref, and so
    had _lanes, _cross_eval and _wall_slots, called from it), and numba's parallel passes do not
    run over it.  The counting, not the split, was the cost: do not give this function NRT back
    (docs/performance.md)."""
    R[10] = float(_cycles())  # the block's start and end (cycle counter: bench/phases.py --blocks)
    roll = (fric & FRICTION_ROLLING) != 0
    fcol = ((6 if roll else 3) if (fric & FRICTION_COHESION) != 0 else 0)  # the JKR flag's column, or 0
    _one_material(G, one, est, ktr, alph, mu)
    if not direct:
        # the cross pairs into this block's columns (rows of earlier blocks) into their slots
        _cross_eval_(trs[lo], trs[hi], G, O, E, pos, vel, omg, dv, dw, rad, mass, mat, nj, hist, xk, xr, xc, est, ktr,
                    alph, mu, dt, fric, one, fp_, ip)
    for j in range(lo, hi):
        fx = 0.0
        fy = 0.0
        fz = 0.0
        tx = 0.0
        ty = 0.0
        tz = 0.0
        if not direct:
            for q in range(trs[j], trs[j + 1]):
                uq = np.uint64(q)
                if xc[uq, O_OVER] >= 0.0:
                    fx -= xc[uq, O_FX]
                    fy -= xc[uq, O_FY]
                    fz -= xc[uq, O_FZ]
                    if fric:
                        tx += xc[uq, O_CJ] * xc[uq, O_NGX]
                        ty += xc[uq, O_CJ] * xc[uq, O_NGY]
                        tz += xc[uq, O_CJ] * xc[uq, O_NGZ]
                        if roll:
                            tx += xc[uq, O_MX]
                            ty += xc[uq, O_MY]
                            tz += xc[uq, O_MZ]
        colf[j, 0] = fx
        colf[j, 1] = fy
        colf[j, 2] = fz
        if fric:
            colt[j, 0] = tx
            colt[j, 1] = ty
            colt[j, 2] = tz
    for c in range(9):
        R[c] = 0.0
    # indices loaded from memory are made unsigned: numba wraps every signed index (a
    # negative one counts from the end), an unsigned one goes straight to the address
    nl = np.int64(0)  # lanes (touching pairs) since the last flush (np.int64: see _cross_eval)
    cur = lo  # the first row without its total
    perx = (ip[IP_WALLS] & PERIODIC_X) != 0  # box.periodic: the nearest image's distance (periodic._image)
    pery = (ip[IP_WALLS] & PERIODIC_Y) != 0
    Lx = fp_[FP_LX]
    Ly = fp_[FP_LY]
    for i in range(lo, hi):
        ui = np.uint64(i)
        xi = pos[ui, 0]
        yi = pos[ui, 1]
        zi = pos[ui, 2]
        ri = rad[ui]
        for k in range(nstart[ui], nstart[ui + 1]):
            # every pair is written to lane nl, which the next one overwrites if the pair
            # does not touch (no branch: whether a listed pair touches is a coin flip for
            # the CPU).  A cross pair (j in a later
            # block) is evaluated here too, for the row's sum (tag -1: its column and
            # history are its column block's, which evaluates it from the same inputs)
            uk = np.uint64(k)
            j = nj[uk]
            uj = np.uint64(j)
            dx = pos[uj, 0] - xi
            dy = pos[uj, 1] - yi
            dz = pos[uj, 2] - zi
            if perx:
                dx = _image(dx, Lx)
            if pery:
                dy = _image(dy, Ly)
            rs = ri + rad[uj]
            if fcol > 0:
                # a JKR contact that holds is evaluated out to a gap of JKR_REACH rs (_batch_jkr
                # decides whether it still holds)
                rs = rs * (1.0 + JKR_REACH) if hist[uk, fcol] != 0.0 else rs
            ul = np.uint64(nl)
            _put_lane(G, E, ul, dx, dy, dz, -1 if j >= hi else k, i, j)
            if fric:
                if j < hi:
                    _take_history(G, ul, hist, uk, roll, fcol)
                else:
                    _peek_history(G, ul, hist, uk, roll, fcol)
            nl += 1 if dx * dx + dy * dy + dz * dz < rs * rs else 0
            if nl == BATCH:
                _lanes(nl, G, E, vel, omg, dv, dw, rad, mass, mat, est, ktr, alph, mu, fric, one)
                cur = _flush(nl, cur, i, G, O, E, R, hist, own, mass, colf, colt, frc, trq, acc, ovl, dt, g,
                             fric, ghosts)
                nl = np.int64(0)
    _lanes(nl, G, E, vel, omg, dv, dw, rad, mass, mat, est, ktr, alph, mu, fric, one)
    _flush(nl, cur, hi, G, O, E, R, hist, own, mass, colf, colt, frc, trq, acc, ovl, dt, g, fric, ghosts)
    # the rows' forces are complete: their wall contacts (the slots of grains lo..hi-1, in
    # grain order), then the block's largest overlap
    if (ip[IP_WALLS] & WALL_BITS) != 0:
        nw = wnum[0]
        _wall_slots_(np.searchsorted(wgrain[:nw], lo), np.searchsorted(wgrain[:nw], hi), pos, vel, omg, dv, dw,
                    frc, trq, rad, mass, mat, wgrain, whist, fdw, tdw, ovl, ip[IP_WALLS] & WALL_BITS, fp_[FP_LX], fp_[FP_LY], fp_[FP_LZ], estw,
                    ktrw, alphw, muw, dt, fric)
    mb = 0.0
    for i in range(lo, hi):
        mb = max(mb, ovl[np.uint64(i)])
    R[9] = mb
    R[11] = float(_cycles())
    if not direct:
        R[12] += R[11] - R[10]  # the block's time and steps since the last balance
        R[13] += 1.0


@njit(parallel=True, **_without_nrt(), **JITF, no_cpython_wrapper=True)
def pair_forces(_pair_block_, _cross_eval_, _wall_slots_, pos, vel, omg, dv, dw, frc, trq, rad, mass, mat, own, nstart, nj, hist, trs,
                xk, xr, xc,
                colf, colt, batg, bato, bent, bsum, acc, ovl, est, ktr, alph, mu, dt, fric, g, ghosts, direct,
                one, wnum, wgrain, whist, fdw, tdw, fp_, ip, estw, ktrw, alphw, muw):
    """The pair pass: sets the force on each row owner i to its weight plus its pairs' forces
    (this is where forces are zeroed), and adds each pair's reaction to j's column sum.

    direct (one thread): the rows run in order and j's reaction goes into its column sum
    colf/colt[j], complete when row j is reached (every row < j is done).
    Otherwise the rows are cut into the state's row blocks (nblocks; their boundaries: _block_rows, moved
    by _balance every BALANCE_STEPS passes from the blocks' times), run in parallel, each in order.  A block
    first evaluates the cross pairs into its columns (rows i of earlier blocks: _cross_eval,
    into their slots xc, the new history too) and starts each column sum from them, in row
    order; then it runs its rows as the direct mode does, its own cross pairs (j in a later
    block) among them, evaluated again from the same inputs (the history is only read during
    the pass: the copy back from the slots comes after it), added to the row sums only.  Every
    column and row sum thus adds the same terms in the same order as the direct mode: results
    are bitwise the same on any number of threads.
    Within a block the touching pairs are evaluated in batches (_lanes, _batch, _flush): the
    walk lists them in row order and a flush sums them in that order.  Each block has its batch
    buffers (batg, bato, bent, bsum: as many as the state has blocks, nblocks).
    xc columns: force on i (3), n x g (3), ci, cj, dissipation normal, tangential, the
    relative overlap (-1: the pair does not touch), the new history (3); with rolling
    resistance the rolling torque on j (3) and the new rolling history (3); with JKR adhesion
    the new flag (_batch_jkr).
    After its rows, each block does the wall contacts of its grains (_wall_slots on
    the slots of grains lo..hi-1: wgrain is in grain order) and takes the largest relative
    overlap of its grains (bsum[blk, 9]; columns 10 and 11: the cycle counter at its start and
    end, for bench/phases.py; 12 and 13 sum its time and passes for _balance); the return value is the largest over the blocks, the
    stability guard's input.  (A max reduction over the rows in the parallel loop would not
    do: Numba 0.68's parfor pass fails on it in this loop nest.)  Fusing the walls and the
    maximum here took two parallel regions, and their barriers, off every step.
    _pair_block_, _cross_eval_ and _wall_slots_ are those kernels, passed as function pointers
    (as advance takes its kernels: precompile), so that this function's compile does not
    optimise and generate their code once more (_cross_eval and _wall_slots linked in: about
    twice this compile's time), called once a block.  A row block's work is _pair_block;
    this function is the parallel loop over the blocks and what follows it (the largest
    overlap, the cross pairs' histories, the balance of the blocks), without reference counting
    too (_without_nrt: the counting cost no measurable time here, but its calls were a good
    share of this function's IR).
    """
    n = pos.shape[0]
    nb = 1 if direct else bsum.shape[0]  # the state's row blocks (nblocks)
    for blk in prange(nb):
        lo, hi = (0, n) if direct else _block_rows(bsum, n, blk)
        _pair_block_(_cross_eval_, _wall_slots_, lo, hi, batg[blk], bato[blk], bent[blk], bsum[blk], pos, vel, omg, dv,
                     dw, frc, trq, rad, mass, mat, own, nstart, nj, hist, trs, xk, xr, xc, colf, colt, acc, ovl, est, ktr,
                     alph, mu, dt, fric, g, ghosts, direct, one, wnum, wgrain, whist, fdw, tdw, fp_, ip, estw, ktrw,
                     alphw, muw)
    m = 0.0
    for blk in range(nb):
        m = max(m, bsum[blk, 9])
    if fric != 0 and not direct:
        # the cross pairs' histories (read-only during the pass): a touching pair's new one from
        # its slot, cleared for one that does not touch (as _take_history leaves it)
        for q in range(trs[n]):
            uq = np.uint64(q)
            k = np.uint64(xk[uq])
            t = xc[uq, O_OVER] >= 0.0
            hist[k, 0] = xc[uq, O_HX] if t else 0.0
            hist[k, 1] = xc[uq, O_HY] if t else 0.0
            hist[k, 2] = xc[uq, O_HZ] if t else 0.0
            if (fric & FRICTION_ROLLING) != 0:
                hist[k, 3] = xc[uq, O_RX] if t else 0.0
                hist[k, 4] = xc[uq, O_RY] if t else 0.0
                hist[k, 5] = xc[uq, O_RZ] if t else 0.0
            if (fric & FRICTION_COHESION) != 0:
                hist[k, hist.shape[1] - 1] = xc[uq, O_FLAG] if t else 0.0
    if not direct and bsum[nb - 1, 13] >= BALANCE_STEPS:
        # (after the histories' copy back: that reads the cross slots of this pass)
        _balance(nstart, nj, n, bsum, trs, xk, xr)
    return m
