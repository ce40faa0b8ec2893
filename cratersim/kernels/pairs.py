"""The pair pass: the list walked, touching pairs gathered into batches, forces summed in list order."""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .blocks import BALANCE_STEPS, _balance, _block_rows
from .contact import _hertz
from .jit import ALPHA_NORMAL, ALPHA_TANGENT, FP_LX, FP_LY, FP_LZ, IP_WALLS, JITF, _cycles, _without_nrt


# ----------------------------------------------------------------------------------------
# forces

# The pair pass evaluates its touching pairs in batches: a run of rows is walked, each touching
# pair's inputs are gathered into structure-of-arrays buffers (field f of lane q at
# G[f * BST + q]), and _batch evaluates the lanes in one loop that LLVM vectorises (4 contacts
# per AVX2 instruction).  A contact is a long chain of dependent square roots and divisions;
# one at a time it leaves the FP units waiting.  BST is a compile-time constant, so that LLVM
# sees that the fields do not overlap, and not a power of two, so that the 33 fields do not share L1 cache sets.
BATCH = 256  # lanes of a batch (touching pairs, cross pairs included), summed by one flush
BST = 264
NGF = 33  # gathered fields: d (3), ri, rj, mi, mj, v (3), u (3), w_i (3), w_j (3), dw_i (3),
#           dw_j (3), est, ktr, alpha_n, alpha_t, mu, history (3)
NOF = 14  # results: force on i (3), n x g (3), ci, cj, dissipation normal, tangential,
#           overlap / smaller radius, history (3) (the xc columns, then the history)


@njit(inline="always", **JITF)
def _gather(G, q, i, j, vel, omg, dv, dw, rad, mass, mat, est, ktr, alph, mu, tangent, one):
    """Lane q of a batch: the pair of grains i and j (unsigned indices; the distance vector and
    the history are written by the walk, which has them).  one >= 0: every grain is of material
    one, whose constants _one_material put in every lane."""
    G[3 * BST + q] = rad[i]
    G[4 * BST + q] = rad[j]
    G[5 * BST + q] = mass[i]
    G[6 * BST + q] = mass[j]
    vx = vel[j, 0] - vel[i, 0]
    vy = vel[j, 1] - vel[i, 1]
    vz = vel[j, 2] - vel[i, 2]
    G[7 * BST + q] = vx
    G[8 * BST + q] = vy
    G[9 * BST + q] = vz
    G[10 * BST + q] = vx + dv[j, 0] - dv[i, 0]
    G[11 * BST + q] = vy + dv[j, 1] - dv[i, 1]
    G[12 * BST + q] = vz + dv[j, 2] - dv[i, 2]
    if one < 0:
        a = np.uint64(mat[i])
        b = np.uint64(mat[j])
        G[25 * BST + q] = est[a, b]
        G[26 * BST + q] = ktr[a, b]
        G[27 * BST + q] = alph[a, b, ALPHA_NORMAL]
        G[28 * BST + q] = alph[a, b, ALPHA_TANGENT]
        G[29 * BST + q] = mu[a, b]
    if tangent:
        G[13 * BST + q] = omg[i, 0]
        G[14 * BST + q] = omg[i, 1]
        G[15 * BST + q] = omg[i, 2]
        G[16 * BST + q] = omg[j, 0]
        G[17 * BST + q] = omg[j, 1]
        G[18 * BST + q] = omg[j, 2]
        G[19 * BST + q] = dw[i, 0]
        G[20 * BST + q] = dw[i, 1]
        G[21 * BST + q] = dw[i, 2]
        G[22 * BST + q] = dw[j, 0]
        G[23 * BST + q] = dw[j, 1]
        G[24 * BST + q] = dw[j, 2]


@njit(inline="always", **JITF)
def _put_lane(G, E, ul, dx, dy, dz, tag, i, j):
    """Lane ul of a batch: the distance vector, the pair (or slot) tag and the grains i, j."""
    G[ul] = dx
    G[BST + ul] = dy
    G[2 * BST + ul] = dz
    E[0, ul] = tag
    E[1, ul] = i
    E[2, ul] = j


@njit(inline="always", **JITF)
def _peek_history(G, ul, hist, k):
    """The history of pair k into lane ul, read only (a cross pair: both its blocks read it during
    the pass; pair_forces writes it, new or cleared, after)."""
    G[30 * BST + ul] = hist[k, 0]
    G[31 * BST + ul] = hist[k, 1]
    G[32 * BST + ul] = hist[k, 2]


@njit(inline="always", **JITF)
def _take_history(G, ul, hist, k):
    """The history of pair k goes with lane ul; a pair that does not touch keeps it cleared (a
    touching one gets its new history when the batch is summed)."""
    _peek_history(G, ul, hist, k)
    hist[k, 0] = 0.0
    hist[k, 1] = 0.0
    hist[k, 2] = 0.0


@njit(**JITF, no_cpython_wrapper=True)
def _one_material(G, one, est, ktr, alph, mu):
    """Material one's constants into every lane of a batch (one >= 0: all grains are of it, and
    _gather leaves these fields alone: the common case gathers fewer fields)."""
    if one >= 0:
        a = np.uint64(one)
        for q in range(BATCH):
            G[25 * BST + q] = est[a, a]
            G[26 * BST + q] = ktr[a, a]
            G[27 * BST + q] = alph[a, a, ALPHA_NORMAL]
            G[28 * BST + q] = alph[a, a, ALPHA_TANGENT]
            G[29 * BST + q] = mu[a, a]


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def _lanes(m, G, E, vel, omg, dv, dw, rad, mass, mat, est, ktr, alph, mu, tangent, one):
    """Gather lanes 0..m-1 (E[1, q], E[2, q]: the grains i and j of lane q)."""
    # two loops, each with its own constant: a branch on `one` inside the one loop made the
    # gather slower on both paths
    if one < 0:
        for q in range(m):
            uq = np.uint64(q)
            _gather(G, uq, np.uint64(E[1, uq]), np.uint64(E[2, uq]), vel, omg, dv, dw, rad, mass, mat, est, ktr,
                    alph, mu, tangent, -1)
    else:
        for q in range(m):
            uq = np.uint64(q)
            _gather(G, uq, np.uint64(E[1, uq]), np.uint64(E[2, uq]), vel, omg, dv, dw, rad, mass, mat, est, ktr,
                    alph, mu, tangent, 0)


@njit(**JITF, no_cpython_wrapper=True)
def _batch(m, G, O, dt, tangent):
    """Evaluate lanes 0..m-1 of a gathered batch G into O (fields: NGF, NOF).  One contact
    point in the middle of the overlap: lever arms ci + cj = distance, so that contact moments
    balance and angular momentum is conserved."""
    for q in range(m):
        dx = G[q]
        dy = G[BST + q]
        dz = G[2 * BST + q]
        ri = G[3 * BST + q]
        rj = G[4 * BST + q]
        mi = G[5 * BST + q]
        mj = G[6 * BST + q]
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
        vx = G[7 * BST + q]
        vy = G[8 * BST + q]
        vz = G[9 * BST + q]
        ux = G[10 * BST + q]
        uy = G[11 * BST + q]
        uz = G[12 * BST + q]
        ci = ri - 0.5 * dn
        cj = rj - 0.5 * dn
        hx = 0.0
        hy = 0.0
        hz = 0.0
        if tangent:
            # contact point velocities: i at +ci n, j at -cj n
            wx = -cj * G[16 * BST + q] - ci * G[13 * BST + q]
            wy = -cj * G[17 * BST + q] - ci * G[14 * BST + q]
            wz = -cj * G[18 * BST + q] - ci * G[15 * BST + q]
            vx += wy * nz - wz * ny
            vy += wz * nx - wx * nz
            vz += wx * ny - wy * nx
            wx -= cj * G[22 * BST + q] + ci * G[19 * BST + q]
            wy -= cj * G[23 * BST + q] + ci * G[20 * BST + q]
            wz -= cj * G[24 * BST + q] + ci * G[21 * BST + q]
            ux += wy * nz - wz * ny
            uy += wz * nx - wx * nz
            uz += wx * ny - wy * nx
            hx = G[30 * BST + q]
            hy = G[31 * BST + q]
            hz = G[32 * BST + q]
        fx, fy, fz, gx, gy, gz, dsn, dst, hx, hy, hz = _hertz(
            nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, G[25 * BST + q], G[26 * BST + q],
            G[27 * BST + q], G[28 * BST + q], G[29 * BST + q], dt, hx, hy, hz, tangent)
        O[q] = fx
        O[BST + q] = fy
        O[2 * BST + q] = fz
        O[3 * BST + q] = ny * gz - nz * gy
        O[4 * BST + q] = nz * gx - nx * gz
        O[5 * BST + q] = nx * gy - ny * gx
        O[6 * BST + q] = ci
        O[7 * BST + q] = cj
        O[8 * BST + q] = dsn
        O[9 * BST + q] = dst
        O[10 * BST + q] = r_over
        O[11 * BST + q] = hx
        O[12 * BST + q] = hy
        O[13 * BST + q] = hz


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def _xflush(m, G, O, E, xc, dt, tangent):
    """Evaluate a batch of cross pairs (E[0, q]: the slot of lane q) into their slots, the new
    history too (columns 11-13: the pair's row block reads hist meanwhile; pair_forces copies
    it back after the pass)."""
    _batch(m, G, O, dt, tangent)
    for q in range(m):
        s = np.uint64(E[0, q])
        for c in range(14 if tangent else 11):
            xc[s, c] = O[c * BST + q]


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def _cross_eval(s0, s1, G, O, E, pos, vel, omg, dv, dw, rad, mass, mat, nj, hist, xk, xr, xc, est, ktr, alph, mu, dt,
                tangent, one):
    """The cross pairs of slots s0..s1-1 (their j in this row block, their row i in an earlier
    one) into their slots of xc (column 10 = -1: the pair does not touch), in batches, for the
    block's column sums (pair_forces).  The row's block evaluates the same pairs from the same
    inputs with the same code for its row sums, so the two agree to the bit."""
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
        rs = rad[i] + rad[j]
        ul = np.uint64(m)
        _put_lane(G, E, ul, dx, dy, dz, s, i, j)
        if tangent:
            _peek_history(G, ul, hist, k)
        xc[us, 10] = -1.0
        m += 1 if dx * dx + dy * dy + dz * dz < rs * rs else 0
        if m == BATCH:
            _lanes(m, G, E, vel, omg, dv, dw, rad, mass, mat, est, ktr, alph, mu, tangent, one)
            _xflush(m, G, O, E, xc, dt, tangent)
            m = np.int64(0)
    _lanes(m, G, E, vel, omg, dv, dw, rad, mass, mat, est, ktr, alph, mu, tangent, one)
    _xflush(m, G, O, E, xc, dt, tangent)


@njit(**JITF, no_cpython_wrapper=True)
def _flush(nl, cur, upto, G, O, E, R, hist, own, mass, colf, colt, frc, trq, acc, ovl, dt, g, tangent, ghosts):
    """Sum a batch into the rows and columns of the pair pass (pair_forces), in lane order:
    evaluate the nl lanes (E[0, q]: the pair, or -1 for a cross pair, E[1, q], E[2, q]: the
    grains i and j), add them, and write the histories back (a cross pair adds to its row
    only: its column and history are its column block's, from its slot); rows
    cur..upto-1 are complete after this one and get their totals; the open row's partial sums
    stay in R.  Returns upto."""
    if nl > 0:
        _batch(nl, G, O, dt, tangent)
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
            if tangent:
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
        fx = O[q]
        fy = O[BST + q]
        fz = O[2 * BST + q]
        cx = O[3 * BST + q]
        cy = O[4 * BST + q]
        cz = O[5 * BST + q]
        ci = O[6 * BST + q]
        dsn = O[8 * BST + q]
        dst = O[9 * BST + q]
        r_over = O[10 * BST + q]
        if k >= 0:
            colf[uj, 0] -= fx
            colf[uj, 1] -= fy
            colf[uj, 2] -= fz
            if tangent:
                cj = O[7 * BST + q]
                colt[uj, 0] += cj * cx  # the torque on j
                colt[uj, 1] += cj * cy
                colt[uj, 2] += cj * cz
                uk = np.uint64(k)
                hist[uk, 0] = O[11 * BST + q]
                hist[uk, 1] = O[12 * BST + q]
                hist[uk, 2] = O[13 * BST + q]
        fxi += fx
        fyi += fy
        fzi += fz
        dn_max = r_over if r_over > dn_max else dn_max
        if ghosts:
            w = own[np.uint64(i)] + own[uj]
            if w != 2:
                # MPI: a pair across a cut is computed on both ranks (half each); a pair of
                # two ghosts is someone else's
                dsn *= 0.5 * w
                dst *= 0.5 * w
        dis_n += dsn
        dis_t += dst
        if tangent:
            txi += ci * cx
            tyi += ci * cy
            tzi += ci * cz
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
                nstart, nj, hist, trs, xk, xr, xc, colf, colt, acc, ovl, est, ktr, alph, mu, dt, tangent, g, ghosts,
                direct, one, wnum, wgrain, whist, fdw, tdw, fp_, ip, estw, ktrw, alphw, muw):
    """One row block of the pair pass (pair_forces): rows lo..hi-1, with the block's batch buffers
    G, O, E and its sums R (= bsum[blk]).  pair_forces runs the blocks in its parallel loop and
    calls this as a function pointer.  Apart from it, this code is compiled without reference
    counting (_without_nrt; in numba's outlined parallel loop it had NRT_incref/decref, and so
    had _lanes, _cross_eval and _wall_slots, called from it), and numba's parallel passes do not
    run over it.  The counting, not the split, was the cost: do not give this function NRT back
    (docs/performance.md)."""
    R[10] = float(_cycles())  # the block's start and end (cycle counter: bench/phases.py --blocks)
    _one_material(G, one, est, ktr, alph, mu)
    if not direct:
        # the cross pairs into this block's columns (rows of earlier blocks) into their slots
        _cross_eval_(trs[lo], trs[hi], G, O, E, pos, vel, omg, dv, dw, rad, mass, mat, nj, hist, xk, xr, xc, est, ktr,
                    alph, mu, dt, tangent, one)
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
                if xc[uq, 10] >= 0.0:
                    fx -= xc[uq, 0]
                    fy -= xc[uq, 1]
                    fz -= xc[uq, 2]
                    if tangent:
                        tx += xc[uq, 7] * xc[uq, 3]
                        ty += xc[uq, 7] * xc[uq, 4]
                        tz += xc[uq, 7] * xc[uq, 5]
        colf[j, 0] = fx
        colf[j, 1] = fy
        colf[j, 2] = fz
        if tangent:
            colt[j, 0] = tx
            colt[j, 1] = ty
            colt[j, 2] = tz
    for c in range(9):
        R[c] = 0.0
    # indices loaded from memory are made unsigned: numba wraps every signed index (a
    # negative one counts from the end), an unsigned one goes straight to the address
    nl = np.int64(0)  # lanes (touching pairs) since the last flush (np.int64: see _cross_eval)
    cur = lo  # the first row without its total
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
            rs = ri + rad[uj]
            ul = np.uint64(nl)
            _put_lane(G, E, ul, dx, dy, dz, -1 if j >= hi else k, i, j)
            if tangent:
                if j < hi:
                    _take_history(G, ul, hist, uk)
                else:
                    _peek_history(G, ul, hist, uk)
            nl += 1 if dx * dx + dy * dy + dz * dz < rs * rs else 0
            if nl == BATCH:
                _lanes(nl, G, E, vel, omg, dv, dw, rad, mass, mat, est, ktr, alph, mu, tangent, one)
                cur = _flush(nl, cur, i, G, O, E, R, hist, own, mass, colf, colt, frc, trq, acc, ovl, dt, g,
                             tangent, ghosts)
                nl = np.int64(0)
    _lanes(nl, G, E, vel, omg, dv, dw, rad, mass, mat, est, ktr, alph, mu, tangent, one)
    _flush(nl, cur, hi, G, O, E, R, hist, own, mass, colf, colt, frc, trq, acc, ovl, dt, g, tangent, ghosts)
    # the rows' forces are complete: their wall contacts (the slots of grains lo..hi-1, in
    # grain order), then the block's largest overlap
    if ip[IP_WALLS] != 0:
        nw = wnum[0]
        _wall_slots_(np.searchsorted(wgrain[:nw], lo), np.searchsorted(wgrain[:nw], hi), pos, vel, omg, dv, dw,
                    frc, trq, rad, mass, mat, wgrain, whist, fdw, tdw, ovl, ip[IP_WALLS], fp_[FP_LX], fp_[FP_LY], fp_[FP_LZ], estw,
                    ktrw, alphw, muw, dt, tangent)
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
                colf, colt, batg, bato, bent, bsum, acc, ovl, est, ktr, alph, mu, dt, tangent, g, ghosts, direct,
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
    relative overlap (-1: the pair does not touch), the new history (3).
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
                     alph, mu, dt, tangent, g, ghosts, direct, one, wnum, wgrain, whist, fdw, tdw, fp_, ip, estw, ktrw,
                     alphw, muw)
    m = 0.0
    for blk in range(nb):
        m = max(m, bsum[blk, 9])
    if tangent and not direct:
        # the cross pairs' histories (read-only during the pass): a touching pair's new one from
        # its slot, cleared for one that does not touch (as _take_history leaves it)
        for q in range(trs[n]):
            uq = np.uint64(q)
            k = np.uint64(xk[uq])
            t = xc[uq, 10] >= 0.0
            hist[k, 0] = xc[uq, 11] if t else 0.0
            hist[k, 1] = xc[uq, 12] if t else 0.0
            hist[k, 2] = xc[uq, 13] if t else 0.0
    if not direct and bsum[nb - 1, 13] >= BALANCE_STEPS:
        # (after the histories' copy back: that reads the cross slots of this pass)
        _balance(nstart, nj, n, bsum, trs, xk, xr)
    return m
