"""Cells and Verlet lists: binning, the slowest axis, the list build (rebuild) and the adaptive skin."""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .blocks import _cross_slots
from .jit import (FRICTION_COHESION, FRICTION_ROLLING, CAND_FULL, CROSS_FULL, FP_CELL, FP_LX, FP_LY, FP_LZ,
    FP_ONE_MATERIAL, FP_ORIGIN, FP_SKIN, IP_FLAGS, IP_NEED, IP_REBUILDS, IP_SLOW_AXIS, IP_FRICTION, IP_WALLS, JIT,
    LIST_FULL, OK, PERIODIC_X, PERIODIC_Y, WALL_FULL)
from .periodic import _image, _image_any


# ----------------------------------------------------------------------------------------
# binning and lists

# The cells are numbered with one axis fastest and one slowest (ip[10]: the slowest; cell_axes),
# so that the grains, sorted by cell, run through the box in slabs across the slowest axis: the
# row blocks of the threaded pair pass (nblocks) are such slabs, and the pairs that cross a
# block boundary (evaluated by both blocks, and fetched from the other core) are the pairs
# across a plane normal to the slowest axis.  The list build picks that axis where the grains'
# planes are smallest (slowest_axis): on the peers' 4 x 4 x 11.6 cm column of 25,000 grains
# the vertical axis (a few times fewer pairs cross the middle than a vertical plane; the
# measurements: docs/performance.md), on the paper's 20 x 20 x 7 cm bed a horizontal one.
CUT_SWITCH = 1.2  # another axis's cut planes must hold this much fewer grains to switch to it


@njit(inline="always", **JIT)
def cell_axes(slow):
    """The physical axes (0 x, 1 y, 2 z) of the fastest, middle and slowest cell index for
    ip[10] = slow: y slowest (the default, and the order of every state written before the
    choice existed), z fastest, x between; x slowest: z fastest, y between; z slowest: x
    fastest, y between."""
    if slow == 0:
        return 2, 1, 0
    if slow == 2:
        return 0, 1, 2
    return 2, 0, 1


@njit(inline="always", **JIT)
def _slab(x, o, cs, m):
    """The cell slab 0..m-1 of coordinate x along one axis (origin o, cell size cs)."""
    return min(max(int(math.floor((x - o) / cs)), 0), m - 1)


@njit(**JIT)
def _cell_of(x, y, z, ox, oy, oz, cs, nx, ny, nz):
    """The cell of a point, with x, y, z (origins, counts) given in index order: z fastest,
    then x, then y (cell_axes: the caller passes the physical axes in that order).  Every
    neighbour cell of a cell lies within nz * (nx + 1) cells of it in memory."""
    return _slab(z, oz, cs, nz) + nz * (_slab(x, ox, cs, nx) + nx * _slab(y, oy, cs, ny))


@njit(inline="always", **JIT)
def _periodic(a, ip):
    """Whether physical axis a (0 x, 1 y, 2 z) is periodic (box.periodic: x and y only)."""
    return a < 2 and (ip[IP_WALLS] & (PERIODIC_X << a)) != 0


@njit(inline="always", **JIT)
def _slab_p(x, a, fp_, ip):
    """The cell slab of coordinate x along periodic axis a: the axis's own cells, of width L / m
    (they tile the period exactly), the slab taken modulo m (a grain a little outside the box
    lies in the cell it enters across the seam)."""
    m = ip[a]
    return int(math.floor(x / (fp_[FP_LX + a] / m))) % m


@njit(inline="always", **JIT)
def _slab_a(x, a, o, cs, fp_, ip):
    """The cell slab of x along axis a: periodic (_slab_p) or clamped (_slab)."""
    if _periodic(a, ip):
        return _slab_p(x, a, fp_, ip)
    return _slab(x, o, cs, ip[a])


@njit(inline="always", **JIT)
def _stencil(c, m, per):
    """The slabs next to slab c of m (c itself included), ascending and distinct: clipped at the
    ends, or wrapped across a periodic axis.  Returns them and their count."""
    if not per:
        lo = max(c - 1, 0)
        k = min(c + 2, m) - lo
        return (lo, lo + 1, lo + 2), k
    a = (c - 1) % m
    b = (c + 1) % m
    if m == 1:
        return (0, 0, 0), 1
    if m == 2:
        return (0, 1, 1), 2
    if c == 0:
        return (0, 1, a), 3
    if c == m - 1:
        return (b, a, c), 3
    return (a, c, b), 3


@njit(**JIT)
def slowest_axis(pos, fp_, ip):
    """The axis the cells' slowest index should follow: the one across which the planes that
    cut the grains into quarters (by count) hold the fewest grains (the grains in the cell
    slab of each cut, summed over the three cuts), so that row blocks (slabs across it) share
    the fewest pairs.  The current axis (ip[10]) is kept unless another's cuts hold
    CUT_SWITCH times fewer grains.  Fixed cuts, not the state's block count: the choice, and
    so the order of every sum, does not depend on the number of threads."""
    n = pos.shape[0]
    cur = ip[IP_SLOW_AXIS]
    if n < 8:
        return cur
    cs = fp_[FP_CELL]
    best = cur
    est = np.zeros(3)
    for a in range(3):
        m = ip[a]
        h = np.zeros(m, np.int64)
        o = fp_[FP_ORIGIN + a]
        for i in range(n):
            h[_slab(pos[i, a], o, cs, m)] += 1
        run = 0
        q = 1
        for c in range(m):
            run += h[c]
            while q <= 3 and 4 * run >= q * n:
                est[a] += h[c]
                q += 1
    for a in range(3):
        if est[a] * CUT_SWITCH < est[best]:
            best = a
    return best


@njit(**JIT, no_cpython_wrapper=True)
def bin_particles(pos, pid, fp_, ip, cellid, cell_start, order):
    """Counting sort of particles by cell.  order[a] = old index of the a-th particle.  Under
    the MPI engine (ip[IP_FLAGS] & 1) the grains of a cell go by particle id, so that every
    rank's order is the order of any other decomposition restricted to its grains."""
    n = pos.shape[0]
    af, am, a_s = cell_axes(ip[IP_SLOW_AXIS])  # the axes of the fastest, middle and slowest index
    nf, nm, ns = ip[af], ip[am], ip[a_s]
    of, om, os_, cs = fp_[FP_ORIGIN + af], fp_[FP_ORIGIN + am], fp_[FP_ORIGIN + a_s], fp_[FP_CELL]
    ncell = nf * nm * ns
    for c in range(ncell + 1):
        cell_start[c] = 0
    if (ip[IP_WALLS] & (PERIODIC_X | PERIODIC_Y)) == 0:
        for i in range(n):
            c = _cell_of(pos[i, am], pos[i, a_s], pos[i, af], om, os_, of, cs, nm, ns, nf)
            cellid[i] = c
            cell_start[c + 1] += 1
    else:
        # periodic axes: their own cells (_slab_p), the same numbering
        for i in range(n):
            c = (_slab_a(pos[i, af], af, of, cs, fp_, ip)
                 + nf * (_slab_a(pos[i, am], am, om, cs, fp_, ip) + nm * _slab_a(pos[i, a_s], a_s, os_, cs, fp_, ip)))
            cellid[i] = c
            cell_start[c + 1] += 1
    for c in range(ncell):
        cell_start[c + 1] += cell_start[c]
    # stable fill: order within a cell follows the current index
    fill = cell_start[:ncell].copy()
    for i in range(n):
        c = cellid[i]
        order[fill[c]] = i
        fill[c] += 1
    if (ip[IP_FLAGS] & 1) != 0:
        # by id within each cell: an insertion sort (a few grains a cell, mostly in order
        # already since the last build's sort)
        for c in range(ncell):
            for a in range(cell_start[c] + 1, cell_start[c + 1]):
                v = order[a]
                key = pid[v]
                b = a - 1
                while b >= cell_start[c] and pid[order[b]] > key:
                    order[b + 1] = order[b]
                    b -= 1
                order[b + 1] = v


@njit(**JIT)
def search_chunks(n):
    """Chunks of the neighbour search (scan_pairs): about 256 particles each, at most 256."""
    return min(256, max(1, n // 256))


@njit(parallel=True, **JIT, no_cpython_wrapper=True)
def scan_pairs(fill, pos, rad, order, cellid, cell_start, fp_, ip, counts, nstart, out, over):
    """The neighbour search: for each particle a, the particles b > a (sorted indices) within
    r_a + r_b + skin, in ascending order (counts[a]: their number).  Here x, y, z are the cell
    index's middle, slowest and fastest axes (cell_axes, _cell_of): the three cells
    (z - 1 .. z + 1) of a column are one run of sorted particles, so the 27 cells around a
    particle are 9 runs, of which the ones below it (y - 1, and y with x - 1) are empty for
    b > a.

    The particles are cut into search_chunks(n) chunks, searched in parallel, each writing its
    rows one after the other into a region of out of its own:
    fill = False: before the permutation (particle a is the old index order[a]), the regions
      split out evenly (the list's own capacity, used as scratch); over[c] = 1 where chunk c's
      rows did not fit (they were counted, not all written: the caller searches again with
      fill = True);
    fill = True: the particles are sorted (order = identity) and chunk c writes the list
      itself, out = nj, from nstart[first row of c].
    With periodic axes (box.periodic) the stencil wraps across them (_stencil: its cells still
    ascending, so a row's entries still are) and the distances are the nearest images'."""
    n = pos.shape[0]
    af, am, a_s = cell_axes(ip[IP_SLOW_AXIS])
    nx, ny, nz = ip[am], ip[a_s], ip[af]  # the cell counts in index order (_cell_of)
    skin = fp_[FP_SKIN]
    per = (ip[IP_WALLS] & (PERIODIC_X | PERIODIC_Y)) != 0
    perx = (ip[IP_WALLS] & PERIODIC_X) != 0
    pery = (ip[IP_WALLS] & PERIODIC_Y) != 0
    Lx = fp_[FP_LX]
    Ly = fp_[FP_LY]
    pz_, px_, py_ = _periodic(af, ip), _periodic(am, ip), _periodic(a_s, ip)  # by index axis
    nc = over.shape[0]
    cap = out.shape[0]
    for c in prange(nc):
        a0 = c * n // nc
        a1 = (c + 1) * n // nc
        if fill:
            w = np.int64(nstart[a0])
            wmax = np.int64(nstart[a1])
        else:
            w = np.int64(c * cap // nc)
            wmax = np.int64((c + 1) * cap // nc)
        for a in range(a0, a1):
            i = np.int64(a) if fill else np.int64(order[a])  # one integer type (a may be unsigned)
            cc = cellid[i]
            cz = cc % nz
            cx = (cc // nz) % nx
            cy = cc // (nz * nx)
            z0 = max(cz - 1, 0)
            z1 = min(cz + 1, nz - 1)
            xi = pos[i, 0]
            yi = pos[i, 1]
            zi = pos[i, 2]
            ri = rad[i]
            w0 = w
            if per:
                sy, ky = _stencil(cy, ny, py_)
                sx, kx = _stencil(cx, nx, px_)
                sz, kz = _stencil(cz, nz, pz_)
                for qy in range(ky):
                    for qx in range(kx):
                        for qz in range(kz):
                            cell = sz[qz] + nz * (sx[qx] + nx * sy[qy])
                            for b in range(max(cell_start[cell], a + 1), cell_start[cell + 1]):
                                j = np.uint64(b) if fill else np.uint64(order[b])
                                ddx = pos[j, 0] - xi
                                ddy = pos[j, 1] - yi
                                ddz = pos[j, 2] - zi
                                if perx:
                                    ddx = _image(ddx, Lx)
                                if pery:
                                    ddy = _image(ddy, Ly)
                                rc = ri + rad[j] + skin
                                if w < wmax:
                                    out[w] = b
                                w += 1 if ddx * ddx + ddy * ddy + ddz * ddz < rc * rc else 0
                counts[a] = w - w0
                continue
            for y2 in range(max(cy - 1, 0), min(cy + 2, ny)):
                for x2 in range(max(cx - 1, 0), min(cx + 2, nx)):
                    col = nz * (x2 + nx * y2)
                    for b in range(max(cell_start[z0 + col], a + 1), cell_start[z1 + col + 1]):
                        j = np.uint64(b) if fill else np.uint64(order[b])  # (unsigned: see pair_forces)
                        ddx = pos[j, 0] - xi
                        ddy = pos[j, 1] - yi
                        ddz = pos[j, 2] - zi
                        rc = ri + rad[j] + skin
                        # every candidate is written to entry w, which the next one overwrites
                        # if it is not a neighbour (no branch: one in six candidates is)
                        if w < wmax:
                            out[w] = b
                        w += 1 if ddx * ddx + ddy * ddy + ddz * ddz < rc * rc else 0
            counts[a] = w - w0
        over[c] = 1 if w > wmax else 0


@njit(parallel=True, **JIT, no_cpython_wrapper=True)
def _copy_rows(scr, nj, nstart, n):
    """The rows that scan_pairs (fill = False) wrote chunk by chunk into scr, into the list."""
    nc = search_chunks(n)
    cap = scr.shape[0]
    for c in prange(nc):
        src = c * cap // nc
        lo = nstart[c * n // nc]
        hi = nstart[(c + 1) * n // nc]
        for k in range(hi - lo):
            nj[lo + k] = scr[src + k]


@njit(parallel=True, **JIT, no_cpython_wrapper=True)
def _permute_vec(a, order, tmp):
    """Rows of a (n x 3m, C order) into the order `order`, three columns at a time through tmp."""
    n = a.shape[0]
    for c0 in range(0, a.shape[1], 3):
        for i in prange(n):
            for d in range(3):
                tmp[i, d] = a[order[i], c0 + d]
        for i in prange(n):
            for d in range(3):
                a[i, c0 + d] = tmp[i, d]


@njit(parallel=True, **JIT, no_cpython_wrapper=True)
def _permute_sca(a, order, tmp):
    n = a.shape[0]
    for i in prange(n):
        tmp[i, 0] = a[order[i]]
    for i in prange(n):
        a[i] = tmp[i, 0]


@njit(parallel=True, **JIT, no_cpython_wrapper=True)
def _permute_int(a, order, itmp):
    n = a.shape[0]
    for i in prange(n):
        itmp[i] = a[order[i]]
    for i in prange(n):
        a[i] = itmp[i]


@njit(parallel=True, **JIT, no_cpython_wrapper=True)
def _transfer_history(nstart, nj, hist, old_start, old_j, old_hist, order, n):
    """New pair (a, b) takes the history of the same particles' pair in the old list (all its
    columns: the rolling spring's too, which changes sign with the pair's order as h does, and the
    JKR flag, which is tested for nonzero only)."""
    roll = hist.shape[1] > 3
    nh = hist.shape[1]
    for a in prange(n):
        oa = order[a]
        for k in range(nstart[a], nstart[a + 1]):
            ob = order[nj[k]]
            if oa < ob:
                lo = oa
                hi = ob
                sgn = 1.0
            else:
                lo = ob
                hi = oa
                sgn = -1.0
            hist[k, 0] = 0.0
            hist[k, 1] = 0.0
            hist[k, 2] = 0.0
            if roll:
                for c in range(3, nh):
                    hist[k, c] = 0.0
            for q in range(old_start[lo], old_start[lo + 1]):
                if old_j[q] == hi:
                    hist[k, 0] = sgn * old_hist[q, 0]
                    hist[k, 1] = sgn * old_hist[q, 1]
                    hist[k, 2] = sgn * old_hist[q, 2]
                    if roll:
                        for c in range(3, nh):
                            hist[k, c] = sgn * old_hist[q, c]
                    break


@njit(inline="always", **JIT)
def _near_wall(x, y, z, reach, mask, Lx, Ly, Lz):
    """Whether a point lies within reach of an enabled wall plane (mask: bit w for wall w)."""
    return (((mask & 1) != 0 and x < reach) or ((mask & 2) != 0 and Lx - x < reach)
            or ((mask & 4) != 0 and y < reach) or ((mask & 8) != 0 and Ly - y < reach)
            or ((mask & 16) != 0 and z < reach) or ((mask & 32) != 0 and Lz - z < reach))


@njit(**JIT, no_cpython_wrapper=True)
def rebuild(scan_pairs_, _copy_rows_, _permute_vec_, _permute_sca_, _permute_int_, _transfer_history_,
            pos, vel, omg, frc, trq, rad, mass, invm, invI, mat, pid, own, xref, wnum, wslot, wgrain, whist, acc, dv, dw,
            nstart, nj, hist, trs, trk, xk, xr, bsum,
            cellid, cell_start, order, counts, tmp, itmp,
            bpos, brad, bstart, bcand, bhist, bold_start, bold_cand, bold_hist, mark,
            fp_, ip):
    """Sort by cell, rebuild the pair list and body candidate lists, carry all history.

    Returns OK, LIST_FULL, CAND_FULL or WALL_FULL (then nothing but the counts and trk, the
    search's scratch, was touched: the caller grows the lists and rebuilds), or CROSS_FULL
    (the state is sorted and listed, but the cross slots need more room: rebuild again).
    own[i] = 0 marks a ghost (a copy of another MPI rank's grain): ghosts are never body
    candidates, so that each grain-body contact is counted on the rank that owns the grain.
    scan_pairs_ ... _transfer_history_: those parallel kernels as function pointers (as advance
    takes its kernels: precompile.bound_kernel from Python), so that this function's compile
    does not optimise and generate their code once more (docs/performance.md).
    No Python wrapper (advance calls it by pointer; the wrapper is a large share of its
    code): the MPI engine's list build calls precompile.python_kernel's copy, cached
    under a name of its own.
    """
    n = pos.shape[0]
    fric = ip[IP_FRICTION] != 0
    # the histories are wider than 3 columns: 3 more for the rolling spring, 1 more for the JKR flag
    roll = (ip[IP_FRICTION] & (FRICTION_ROLLING | FRICTION_COHESION)) != 0
    nh = hist.shape[1]
    perx = (ip[IP_WALLS] & PERIODIC_X) != 0  # box.periodic: body candidates by the nearest image
    pery = (ip[IP_WALLS] & PERIODIC_Y) != 0
    Lx, Ly = fp_[FP_LX], fp_[FP_LY]
    if (ip[IP_FLAGS] & 1) == 0:
        # (under the MPI engine the axis stays the driver's: a rank's grains would choose
        # their own, and the order of the sums with it)
        ip[IP_SLOW_AXIS] = slowest_axis(pos, fp_, ip)
    bin_particles(pos, pid, fp_, ip, cellid, cell_start, order)
    # (a run-time flag, not a literal: literal True / False would compile scan_pairs twice)
    fill = n >= 0  # True
    # the search, into trk (pair-sized scratch of the list build): the rows are copied into nj
    # once the old list's histories are taken
    over = np.zeros(search_chunks(n), np.int64)
    scan_pairs_(not fill, pos, rad, order, cellid, cell_start, fp_, ip, counts, nstart, trk, over)
    total = 0
    for a in range(n):
        total += counts[a]
    if total > nj.shape[0]:
        ip[IP_NEED] = total
        return LIST_FULL
    # body candidates: grains within r_b + r_i + skin of a large body
    nb = bpos.shape[0]
    ncand = 0
    if nb > 0:
        skin = fp_[FP_SKIN]
        for b in range(nb):
            for i in range(n):
                dx = pos[i, 0] - bpos[b, 0]
                dy = pos[i, 1] - bpos[b, 1]
                dz = pos[i, 2] - bpos[b, 2]
                if perx:
                    dx = _image_any(dx, Lx)
                if pery:
                    dy = _image_any(dy, Ly)
                rc = brad[b] + rad[i] + skin
                if own[i] != 0 and dx * dx + dy * dy + dz * dz < rc * rc:
                    ncand += 1
        if ncand > bcand.shape[0]:
            ip[IP_NEED] = ncand
            return CAND_FULL
    # wall slots: grains within r + skin of a wall (a grain moves less than skin / 2 before the
    # next build)
    mask = ip[IP_WALLS]
    reach = fp_[FP_SKIN]
    Lx, Ly, Lz = fp_[FP_LX], fp_[FP_LY], fp_[FP_LZ]
    nwc = 0
    for i in range(n):
        if _near_wall(pos[i, 0], pos[i, 1], pos[i, 2], rad[i] + reach, mask, Lx, Ly, Lz):
            nwc += 1
    if nwc > wgrain.shape[0]:
        ip[IP_NEED] = nwc
        return WALL_FULL
    nwo = wnum[0]
    old_wg = wgrain[:nwo].copy()
    old_wh = whist[:nwo].copy() if fric else whist[:1].copy()
    # keep the pairs that carry a history (in the current indexing) for the transfer: a compact
    # copy made here (serial code) and dropped after, instead of a second pair-sized list kept
    # for the whole run (only touching pairs have a history: the pair pass clears the others)
    # (without branches: whether a listed pair touches is a coin flip for the CPU; every pair is
    # written to entry w, which the next one overwrites if it has no history, hence one entry
    # more than m)
    m = 0
    if fric and not roll:
        for k in range(nstart[n]):
            m += 1 if abs(hist[k, 0]) + abs(hist[k, 1]) + abs(hist[k, 2]) > 0.0 else 0
    elif roll:
        for k in range(nstart[n]):
            live = 0.0
            for c in range(nh):
                live += abs(hist[k, c])
            m += 1 if live > 0.0 else 0
    old_start = np.empty(n + 1, np.int64)
    old_j = np.empty(m + 1, np.int32)
    old_hist = np.empty((m + 1, hist.shape[1]))
    w = 0
    for i in range(n):
        old_start[i] = w
        if fric:
            for k in range(nstart[i], nstart[i + 1]):
                h0 = hist[k, 0]
                h1 = hist[k, 1]
                h2 = hist[k, 2]
                old_j[w] = nj[k]
                old_hist[w, 0] = h0
                old_hist[w, 1] = h1
                old_hist[w, 2] = h2
                live = abs(h0) + abs(h1) + abs(h2)
                if roll:
                    for c in range(3, nh):
                        old_hist[w, c] = hist[k, c]
                        live += abs(hist[k, c])
                w += 1 if live > 0.0 else 0
    old_start[n] = w
    nbo = bstart[nb] if nb > 0 else 0
    if nb > 0:
        for b in range(nb + 1):
            bold_start[b] = bstart[b]
        for k in range(nbo):
            bold_cand[k] = bcand[k]
            if fric:
                bold_hist[k, 0] = bhist[k, 0]
                bold_hist[k, 1] = bhist[k, 1]
                bold_hist[k, 2] = bhist[k, 2]
                if roll:
                    for c in range(3, nh):
                        bold_hist[k, c] = bhist[k, c]
    # permute the particle state into cell order
    _permute_vec_(pos, order, tmp)
    _permute_vec_(vel, order, tmp)
    _permute_vec_(frc, order, tmp)
    _permute_vec_(xref, order, tmp)
    _permute_vec_(acc, order, tmp)
    _permute_vec_(dv, order, tmp)
    if fric:
        _permute_vec_(dw, order, tmp)
        _permute_vec_(omg, order, tmp)
        _permute_vec_(trq, order, tmp)
    _permute_sca_(rad, order, tmp)
    _permute_sca_(mass, order, tmp)
    _permute_sca_(invm, order, tmp)
    _permute_sca_(invI, order, tmp)
    _permute_int_(mat, order, itmp)
    # fp_[11] = 1 + the material of every grain, 0 where there are several (the pair pass then
    # gathers each pair's constants)
    one = mat[0] if n > 0 else 0
    for a in range(n):
        if mat[a] != one:
            one = -1
    fp_[FP_ONE_MATERIAL] = one + 1
    # pid (int64) goes through the float64 kernel as raw bits (a copy, no arithmetic): one
    # compile less (0.6 s) than an int64 _permute_int; own is int32, as mat
    _permute_sca_(pid.view(np.float64), order, tmp)
    _permute_int_(own, order, itmp)
    # cellid follows the particles; cell_start is already in sorted terms
    for a in range(n):
        itmp[a] = cellid[order[a]]
    for a in range(n):
        cellid[a] = itmp[a]
    nstart[0] = 0
    for a in range(n):
        nstart[a + 1] = nstart[a] + counts[a]
    spill = False
    for c in range(over.shape[0]):
        spill = spill or over[c] != 0
    if spill:
        # a chunk's rows overflowed its share of the scratch: search again, into the list
        scan_pairs_(fill, pos, rad, order, cellid, cell_start, fp_, ip, counts, nstart, nj, over)
    else:
        _copy_rows_(trk, nj, nstart, n)
    if fric:
        _transfer_history_(nstart, nj, hist, old_start, old_j, old_hist, order, n)
    ncross = _cross_slots(nstart, nj, n, bsum, trs, xk, xr)  # (bsum: a row per row block)
    # body candidates in the new indexing, with their history
    if nb > 0:
        skin = fp_[FP_SKIN]
        w = 0
        for b in range(nb):
            bstart[b] = w
            for i in range(n):
                dx = pos[i, 0] - bpos[b, 0]
                dy = pos[i, 1] - bpos[b, 1]
                dz = pos[i, 2] - bpos[b, 2]
                if perx:
                    dx = _image_any(dx, Lx)
                if pery:
                    dy = _image_any(dy, Ly)
                rc = brad[b] + rad[i] + skin
                if own[i] != 0 and dx * dx + dy * dy + dz * dz < rc * rc:
                    bcand[w] = i
                    w += 1
        bstart[nb] = w
        if fric:
            for b in range(nb):
                for q in range(bold_start[b], bold_start[b + 1]):
                    mark[bold_cand[q]] = q
                for k in range(bstart[b], bstart[b + 1]):
                    q = mark[order[bcand[k]]]
                    if q >= bold_start[b] and q < bold_start[b + 1] and bold_cand[q] == order[bcand[k]]:
                        bhist[k, 0] = bold_hist[q, 0]
                        bhist[k, 1] = bold_hist[q, 1]
                        bhist[k, 2] = bold_hist[q, 2]
                        if roll:
                            for c in range(3, nh):
                                bhist[k, c] = bold_hist[q, c]
                    else:
                        bhist[k, 0] = 0.0
                        bhist[k, 1] = 0.0
                        bhist[k, 2] = 0.0
                        if roll:
                            for c in range(3, nh):
                                bhist[k, c] = 0.0
                for q in range(bold_start[b], bold_start[b + 1]):
                    mark[bold_cand[q]] = -1
    # wall slots in the new indexing, with their history (mark: old grain -> old slot)
    for q in range(nwo):
        mark[old_wg[q]] = q
    w = 0
    for a in range(n):
        wslot[a] = -1
        if _near_wall(pos[a, 0], pos[a, 1], pos[a, 2], rad[a] + reach, mask, Lx, Ly, Lz):
            wslot[a] = w
            wgrain[w] = a
            q = mark[order[a]]
            if fric:
                for ww in range(6):
                    for d in range(whist.shape[2]):  # (more with the rolling spring, the JKR flag)
                        whist[w, ww, d] = old_wh[q, ww, d] if q >= 0 else 0.0
            w += 1
    wnum[0] = w
    for q in range(nwo):
        mark[old_wg[q]] = -1
    for i in range(n):
        xref[i, 0] = pos[i, 0]
        xref[i, 1] = pos[i, 1]
        xref[i, 2] = pos[i, 2]
    ip[IP_REBUILDS] += 1
    if ncross > xk.shape[0]:
        # the lists are complete, the cross slots are not: grow them, then rebuild again
        ip[IP_NEED] = ncross
        return CROSS_FULL
    return OK


# ----------------------------------------------------------------------------------------
# integration

# The adaptive skin (neighbour.adaptive): at a list build that comes SKIN_LONG steps or more
# after the last one the skin shrinks by SKIN_STEP (down to SKIN_MIN of the deck's skin, fp_[12]);
# one that comes under SKIN_SHORT steps after it grows it by 1 / SKIN_STEP (up to the deck's).
# A list that has lasted SKIN_LONG steps is rebuilt then, to shrink.  A smaller skin lists
# fewer pairs (the pair pass walks them all) and needs builds more often (a build costs about
# two steps on the impact): a settled bed gains from a small skin, a fast impact loses
# (bench/skin.py; docs/performance.md).  The
# choice counts steps, never time, so results do not depend on the machine or the threads.
# Off under MPI (ip[6] & 1: the engine decides when lists are built).
SKIN_LONG = 200
SKIN_SHORT = 40
SKIN_STEP = 0.7
SKIN_MIN = 1.0 / 6.0
