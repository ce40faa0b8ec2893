"""Numba kernels: cell binning + Verlet lists, the one pair loop, walls, large bodies, integration.

The whole time loop runs in compiled code (`advance`): no Python per step.  Every parallel
loop writes only to slots it owns (its particle, its pair), and every float sum whose order
could depend on the thread count is done serially, so results are bitwise independent of
the number of threads.

Conventions
-----------
* Particles are kept sorted by cell at every list rebuild (spatial sorting); `pid` follows.
* Half Verlet list in CSR form: row i holds j > i with |x_j - x_i| < r_i + r_j + skin.
  With one thread the rows run in order and j's reaction goes straight into j's column sum.
  With more, the rows are cut into nblocks(n, threads) blocks of consecutive rows (their count
  fixed when the state is made, their boundaries moved toward equal block times every
  BALANCE_STEPS steps: _balance; results depend on neither) run in parallel, each in order; a pair
  whose j lies in a later block ("cross" pair) is evaluated by both blocks, from the same
  inputs with the same code: by j's block first, into its slot of xc (the slots of column j are trs[j]..trs[j+1], in
  row order; xk/xr give each slot's pair and row), for j's column sum and the new history, and
  by i's block in its walk, for i's row sum; so every sum adds the same terms in the same
  order as with one thread (pair_forces).  Only the cross pairs (~1 % at 25k grains in 2
  blocks: the blocks are slabs across the cells' slowest axis, chosen where the cuts are
  smallest, slowest_axis) are stored: no per-pair force array.
  The touching pairs are evaluated in batches from gathered buffers (_lanes, _batch, _flush),
  summed in the order the rows list them.
* Pair history hist[k] = tangential displacement of j relative to i at the contact,
  integrated over the contact (docs/model.md sec. 2); carried across rebuilds and re-sorting by
  matching the pair through the sort permutation (the pair key is the two particle ids).
* Walls: up to 6 axis planes (x-,x+,y-,y+,z-,z+), history per particle and wall.
* Large bodies (the projectile) are not binned; each keeps a candidate list of grains.

Flags (int array `ip`):  0 nx, 1 ny, 2 nz, 3 use_tangent, 4 use_gravity, 5 wall mask bits,
6 flags: & 1 MPI ghosts and external rebuild control (rebuild only when ip[8] is set),
& 2 one thread (the pair pass runs its rows in order, no cross slots), 7 number of rebuilds (counter, updated), 8 force_rebuild, 9 capacity needed
after LIST_FULL / CAND_FULL, 10 the cells' slowest axis, 11 steps since the last list build (counter),
12 steps since the adaptive time step last looked at the closing speeds (counter, DT_*).
Parameters (float array `fp_`): 0 dt, 1 g, 2 skin, 3 cell size, 4..6 grid origin,
7..9 box lengths, 10 max overlap fraction, 11 the grains' one material + 1 (or 0), 12 the
deck's skin (the largest the adaptive skin takes; 0: the skin stays fp_[2], see SKIN_*),
13..18 the adaptive time step (DT_*): 13 the largest dt, safety x the Rayleigh time (0: dt stays
fp_[0]), 14..16 the prefactors P of dt = P v^(-1/5) (safety x t_Hertz(v) / 5) for grain-grain,
grain-wall and grain-body contacts, 17 the dt chosen by the last look (under MPI: this rank's
target, which the engine reduces over the ranks), 18 spare.
"""
from __future__ import annotations

import math
import os

import numba
import numpy as np
from llvmlite import ir
from numba import njit, prange
from numba.core.extending import intrinsic

JIT = dict(cache=True, fastmath=False, error_model="numpy")
# the contact kernels may fuse multiply-adds and multiply by reciprocals (about 5 % of a step).
# They keep IEEE NaN/inf semantics (no "nnan"/"ninf"), so the stability guard still sees a
# blow-up, and no reassociation, so every sum keeps its order.  The one place where the
# one-thread and the threaded paths of the pair pass could fuse differently is guarded there;
# tests/kernels/test_threads.py checks that results stay bitwise independent of the threads.
JITF = dict(JIT, fastmath={"contract", "arcp"})

# Numba prefers TBB when libtbb is installed (Debian pulls it in with LIGGGHTS or VTK); on
# these short parallel loops its scheduling costs 30x the work (a 200-grain deposit: 57 s
# with TBB, 2 s with OpenMP, 5 s with the workqueue).  Prefer OpenMP, then the workqueue,
# unless the user chose a layer.
if "NUMBA_THREADING_LAYER" not in os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]


def _without_nrt() -> dict:
    """numba's _nrt=False, where this numba has it: no reference counting of the arrays in a
    function that allocates none: advance, the contact kernels, pair_forces and _balance (the
    counting's atomic increments and decrements cost time and compile; docs/performance.md).
    A kernel that allocates (an array copy, a parallel reduction) fails to compile with it
    ("NRT required but not enabled"), and
    so does one that calls such a kernel: these keep it (integrate's parallel max, rebuild's
    scratch arrays).  The callers hold every array for the call, so none is freed under a
    kernel without it."""
    from numba.core.cpu import CPUTargetOptions
    return {"_nrt": False} if hasattr(CPUTargetOptions, "_nrt") else {}


@intrinsic
def _cycles(typingctx):
    """The CPU's cycle counter (llvm.readcyclecounter: rdtsc on x86, 0 where a target has
    none), for the pair pass's per-block timing (bench/phases.py --blocks)."""
    def codegen(context, builder, sig, args):
        fn = builder.module.declare_intrinsic("llvm.readcyclecounter", fnty=ir.FunctionType(ir.IntType(64), []))
        return builder.call(fn, [])
    return numba.types.int64(), codegen


# status codes returned by advance
OK = 0
LIST_FULL = 1
CAND_FULL = 2
BAD_VALUE = 3
OVERLAP = 4
CROSS_FULL = 5
WALL_FULL = 6
DT_CHANGE = 7  # the adaptive time step changed dt (fp_[17]): the caller rebases time and sets it

NFP = 19  # entries of fp_ (Simulation, checkpoints)
NIP = 13  # entries of ip

# wall planes: index -> (axis, side) ; side 0: plane at 0 with normal +axis; side 1: plane at L, normal -axis


@njit(inline="always", **JIT)
def _hertz(nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, est, ktr, alpha, alpha_t, mu, dt,
           hx, hy, hz, tangent):
    """Hertz spring-dashpot + Coulomb slider for one contact (docs/model.md eqs. 1-8).

    n points from i to j, dn > 0 the overlap.  v: contact-point velocity of j relative to i
    at the half step (it integrates the tangential displacement, as positions are, and drives
    the dashpots: stable for strong damping); u: the same at the full step, predicted as
    v + dt/2 a_(n-1): the work of a force F_n over a velocity-Verlet step is F_n . v_n dt, so
    booking dissipation with u makes the energy budget second order in dt like the integrator.
    alpha: normal dashpot multiplier (eta_n = alpha sqrt(m* k_n)); alpha_t: the tangential one
    times sqrt(k_s / k_n) (tables slot 2), so that eta_s = alpha_t sqrt(m* k_n) = alpha_paper
    sqrt(m* k_s) reuses the normal square root; see physics/contact.py.  h: the tangential
    spring (the pair's history) before this step.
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
    if not tangent:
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
    # mu < 0 (contact.friction_cap = "normal", solver.Tables.kmu): the limit is |mu| times the
    # total normal force, dashpot included, as LIGGGHTS and LAMMPS take it; else mu times the
    # elastic part (the paper, docs/model.md sec. 2)
    cap = abs(mu) * (fn if mu < 0.0 else fel)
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


def _contact_py(nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, est, ktr, alpha, alpha_t, mu, dt,
                h, k, tangent):
    """_hertz with the spring kept in row k of h (walls, bodies): the force on i, g, the
    normal dissipation and the tangential work."""
    if tangent:
        hx, hy, hz = h[k, 0], h[k, 1], h[k, 2]
    else:
        hx, hy, hz = 0.0, 0.0, 0.0
    fx, fy, fz, gx, gy, gz, dis_n, work_t, hx, hy, hz = _hertz(
        nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, est, ktr, alpha, alpha_t, mu, dt, hx, hy, hz, tangent)
    if tangent:
        h[k, 0] = hx
        h[k, 1] = hy
        h[k, 2] = hz
    return fx, fy, fz, gx, gy, gz, dis_n, work_t


# The wall pass inlines it (in _wall_slots: as a call per contact the pass took 1.4x as long,
# 0.09 ms a step at 25k); the body pass calls it (a handful of contacts; inlining it there cost
# 1.7 s of a cold compile, in numba's IR inliner).
_contact_inline = njit(inline="always", **JIT)(_contact_py)
_contact = njit(**JITF)(_contact_py)


# ----------------------------------------------------------------------------------------
# binning and lists

# The cells are numbered with one axis fastest and one slowest (ip[10]: the slowest; cell_axes),
# so that the grains, sorted by cell, run through the box in slabs across the slowest axis: the
# row blocks of the threaded pair pass (nblocks) are such slabs, and the pairs that cross a
# block boundary (evaluated by both blocks, and fetched from the other core) are the pairs
# across a plane normal to the slowest axis.  The list build picks that axis where the grains'
# planes are smallest (slowest_axis): on the peers' 4 x 4 x 11.6 cm column of 25,000 grains
# the vertical axis (0.96 % of the listed pairs cross the middle, against 2.8 % across a
# vertical plane; the speed-up: docs/performance.md), on the paper's 20 x 20 x 7 cm bed a
# horizontal one.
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


@njit(**JIT)
def slowest_axis(pos, fp_, ip):
    """The axis the cells' slowest index should follow: the one across which the planes that
    cut the grains into quarters (by count) hold the fewest grains (the grains in the cell
    slab of each cut, summed over the three cuts), so that row blocks (slabs across it) share
    the fewest pairs.  The current axis (ip[10]) is kept unless another's cuts hold
    CUT_SWITCH times fewer grains.  Fixed cuts, not the state's block count: the choice, and
    so the order of every sum, does not depend on the number of threads."""
    n = pos.shape[0]
    cur = ip[10]
    if n < 8:
        return cur
    cs = fp_[3]
    best = cur
    est = np.zeros(3)
    for a in range(3):
        m = ip[a]
        h = np.zeros(m, np.int64)
        o = fp_[4 + a]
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
def bin_particles(pos, fp_, ip, cellid, cell_start, order):
    """Counting sort of particles by cell.  order[a] = old index of the a-th particle."""
    n = pos.shape[0]
    af, am, a_s = cell_axes(ip[10])  # the axes of the fastest, middle and slowest index
    nf, nm, ns = ip[af], ip[am], ip[a_s]
    of, om, os_, cs = fp_[4 + af], fp_[4 + am], fp_[4 + a_s], fp_[3]
    ncell = nf * nm * ns
    for c in range(ncell + 1):
        cell_start[c] = 0
    for i in range(n):
        c = _cell_of(pos[i, am], pos[i, a_s], pos[i, af], om, os_, of, cs, nm, ns, nf)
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
      itself, out = nj, from nstart[first row of c]."""
    n = pos.shape[0]
    af, am, a_s = cell_axes(ip[10])
    nx, ny, nz = ip[am], ip[a_s], ip[af]  # the cell counts in index order (_cell_of)
    skin = fp_[2]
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
    """New pair (a, b) takes the history of the same particles' pair in the old list."""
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
            for q in range(old_start[lo], old_start[lo + 1]):
                if old_j[q] == hi:
                    hist[k, 0] = sgn * old_hist[q, 0]
                    hist[k, 1] = sgn * old_hist[q, 1]
                    hist[k, 2] = sgn * old_hist[q, 2]
                    break


@njit(**JIT)
def nblocks(n, threads):
    """Row blocks of the threaded pair pass for n grains and a pool of `threads` threads (the
    State fixes it when it is made: one set of batch buffers per block; the pass and the list
    build take the count from them).  Results do not depend on it: every sum adds the same
    terms in the same order with any number of blocks (pair_forces).  More blocks let more
    threads work but make more pairs cross a block boundary, and a cross pair is evaluated
    twice and stored: one block per 25,000 grains, 2 to 16, and at most two per thread (the
    cross-pair shares and the block counts measured: docs/performance.md)."""
    return min(16, max(2, n // 25_000), max(2, 2 * threads))


# bsum columns of the row blocks' balance (the others: pair_forces): 12, 13 the block's cycles and
# steps since the last balance, 14 the block's first row, 15 (block 0) the grain count those
# first rows are for (any other: the even split b n / nb)
BALANCE_STEPS = 64  # steps between two looks at the blocks' times
BALANCE_TOL = 1.03  # the slowest block this much slower than the fastest: move the boundaries


@njit(inline="always", **JIT)
def _block_rows(bsum, n, b):
    """Rows lo..hi-1 of row block b of n grains: the balanced cut (bsum column 14, _balance)
    where it is set for n grains, else the even split."""
    nb = bsum.shape[0]
    if bsum[0, 15] != n:
        return b * n // nb, (b + 1) * n // nb
    lo = np.int64(bsum[b, 14])
    hi = n if b == nb - 1 else np.int64(bsum[b + 1, 14])
    return lo, hi


@njit(**_without_nrt(), **JIT)
def _cross_slots(nstart, nj, n, bsum, trs, xk, xr):
    """The cross pairs' slots of the row blocks (_block_rows; bsum has a row per block): those of
    column j are trs[j]..trs[j + 1], ordered by row; xk/xr[slot] = the pair and its row.
    Returns the number of cross pairs (the slots are assigned only when they fit in xk)."""
    nb = bsum.shape[0]
    for i in range(n + 1):
        trs[i] = 0
    # each block's pairs in one flat loop (a loop per row costs a mispredicted exit per row;
    # measured on the 25k bed: 0.72 ms); the row of a cross pair, when it has a slot, by
    # bisection of nstart (np.searchsorted)
    for b in range(nb):
        lo, hi = _block_rows(bsum, n, b)
        for k in range(nstart[lo], nstart[hi]):
            if nj[k] >= hi:
                trs[nj[k] + 1] += 1
    for i in range(n):
        trs[i + 1] += trs[i]
    total = trs[n]
    if total > xk.shape[0]:
        return total
    # trs[j] serves as column j's fill pointer (no scratch array: this kernel allocates nothing,
    # so that _balance and pair_forces compile without reference counting); each ends at the
    # next column's start, and a shift by one row puts the starts back
    for b in range(nb):
        lo, hi = _block_rows(bsum, n, b)
        for k in range(nstart[lo], nstart[hi]):
            j = nj[k]
            if j >= hi:
                q = trs[j]
                xk[q] = k
                # the row: the last a with nstart[a] <= k
                xr[q] = lo + np.searchsorted(nstart[lo:hi + 1], k, side="right") - 1
                trs[j] += 1
    for i in range(n, 0, -1):
        trs[i] = trs[i - 1]
    trs[0] = 0
    return total


@njit(**_without_nrt(), **JIT)
def _balance(nstart, nj, n, bsum, trs, xk, xr):
    """Move the row blocks' boundaries so that the blocks take the same time: each block's
    rows go half way to their share at the speed (rows per cycle) it ran at since the last
    look (bsum columns 12, 13: pair_forces), if the slowest block was BALANCE_TOL slower than
    the fastest; then the cross slots anew (the old cut is kept if they would not fit).
    The threads share the cores with whatever else runs on the machine and the blocks' work
    differs (on the 25k bed block 1 has a few per cent more; docs/performance.md), and every
    block waits for the slowest at the end of the pass.
    Results do not depend on where the boundaries are (pair_forces): a cut chosen from
    timings changes no bit."""
    nb = bsum.shape[0]
    tmin = np.inf
    tmax = 0.0
    speed = 0.0
    for b in range(nb):
        lo, hi = _block_rows(bsum, n, b)
        t = bsum[b, 12] / bsum[b, 13] if bsum[b, 13] > 0.0 else 0.0
        bsum[b, 13] = t  # (cycles a pass, for the next loop)
        tmin = min(tmin, t)
        tmax = max(tmax, t)
        speed += (hi - lo) / t if t > 0.0 and hi > lo else 0.0
    move = tmin > 0.0 and tmax > BALANCE_TOL * tmin and speed > 0.0 and n >= 4 * nb
    old_n = bsum[0, 15]
    # column 12 keeps the old first rows while the new ones are tried, 13 the new row counts
    for b in range(nb):
        lo, hi = _block_rows(bsum, n, b)
        bsum[b, 12] = lo
        bsum[b, 13] = 0.5 * ((hi - lo) + n * ((hi - lo) / bsum[b, 13]) / speed) if move else 0.0
    if move:
        # at least a quarter, at most four times the even share (then scaled to n rows in all)
        tot = 0.0
        for b in range(nb):
            bsum[b, 13] = min(max(bsum[b, 13], 0.25 * n / nb), 4.0 * n / nb)
            tot += bsum[b, 13]
        cum = 0.0
        for b in range(nb):
            bsum[b, 14] = float(min(max(np.int64(round(cum * n / tot)), b), n - (nb - b)))
            cum += bsum[b, 13]
        bsum[0, 14] = 0.0
        bsum[0, 15] = n
        if _cross_slots(nstart, nj, n, bsum, trs, xk, xr) > xk.shape[0]:
            for b in range(nb):
                bsum[b, 14] = bsum[b, 12]
            bsum[0, 15] = old_n
            _cross_slots(nstart, nj, n, bsum, trs, xk, xr)
    for b in range(nb):
        bsum[b, 12] = 0.0
        bsum[b, 13] = 0.0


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
    tangent = ip[3] != 0
    ip[10] = slowest_axis(pos, fp_, ip)
    bin_particles(pos, fp_, ip, cellid, cell_start, order)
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
        ip[9] = total
        return LIST_FULL
    # body candidates: grains within r_b + r_i + skin of a large body
    nb = bpos.shape[0]
    ncand = 0
    if nb > 0:
        skin = fp_[2]
        for b in range(nb):
            for i in range(n):
                dx = pos[i, 0] - bpos[b, 0]
                dy = pos[i, 1] - bpos[b, 1]
                dz = pos[i, 2] - bpos[b, 2]
                rc = brad[b] + rad[i] + skin
                if own[i] != 0 and dx * dx + dy * dy + dz * dz < rc * rc:
                    ncand += 1
        if ncand > bcand.shape[0]:
            ip[9] = ncand
            return CAND_FULL
    # wall slots: grains within r + skin of a wall (a grain moves less than skin / 2 before the
    # next build)
    mask = ip[5]
    reach = fp_[2]
    Lx, Ly, Lz = fp_[7], fp_[8], fp_[9]
    nwc = 0
    for i in range(n):
        if _near_wall(pos[i, 0], pos[i, 1], pos[i, 2], rad[i] + reach, mask, Lx, Ly, Lz):
            nwc += 1
    if nwc > wgrain.shape[0]:
        ip[9] = nwc
        return WALL_FULL
    nwo = wnum[0]
    old_wg = wgrain[:nwo].copy()
    old_wh = whist[:nwo].copy() if tangent else whist[:1].copy()
    # keep the pairs that carry a history (in the current indexing) for the transfer: a compact
    # copy made here (serial code) and dropped after, instead of a second pair-sized list kept
    # for the whole run (only touching pairs have a history: the pair pass clears the others)
    # (without branches: whether a listed pair touches is a coin flip for the CPU; every pair is
    # written to entry w, which the next one overwrites if it has no history, hence one entry
    # more than m; measured on the 25k bed: 1.5 ms with a branch per pair)
    m = 0
    if tangent:
        for k in range(nstart[n]):
            m += 1 if abs(hist[k, 0]) + abs(hist[k, 1]) + abs(hist[k, 2]) > 0.0 else 0
    old_start = np.empty(n + 1, np.int64)
    old_j = np.empty(m + 1, np.int32)
    old_hist = np.empty((m + 1, 3))
    w = 0
    for i in range(n):
        old_start[i] = w
        if tangent:
            for k in range(nstart[i], nstart[i + 1]):
                h0 = hist[k, 0]
                h1 = hist[k, 1]
                h2 = hist[k, 2]
                old_j[w] = nj[k]
                old_hist[w, 0] = h0
                old_hist[w, 1] = h1
                old_hist[w, 2] = h2
                w += 1 if abs(h0) + abs(h1) + abs(h2) > 0.0 else 0
    old_start[n] = w
    nbo = bstart[nb] if nb > 0 else 0
    if nb > 0:
        for b in range(nb + 1):
            bold_start[b] = bstart[b]
        for k in range(nbo):
            bold_cand[k] = bcand[k]
            if tangent:
                bold_hist[k, 0] = bhist[k, 0]
                bold_hist[k, 1] = bhist[k, 1]
                bold_hist[k, 2] = bhist[k, 2]
    # permute the particle state into cell order
    _permute_vec_(pos, order, tmp)
    _permute_vec_(vel, order, tmp)
    _permute_vec_(frc, order, tmp)
    _permute_vec_(xref, order, tmp)
    _permute_vec_(acc, order, tmp)
    _permute_vec_(dv, order, tmp)
    if tangent:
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
    fp_[11] = one + 1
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
    if tangent:
        _transfer_history_(nstart, nj, hist, old_start, old_j, old_hist, order, n)
    ncross = _cross_slots(nstart, nj, n, bsum, trs, xk, xr)  # (bsum: a row per row block)
    # body candidates in the new indexing, with their history
    if nb > 0:
        skin = fp_[2]
        w = 0
        for b in range(nb):
            bstart[b] = w
            for i in range(n):
                dx = pos[i, 0] - bpos[b, 0]
                dy = pos[i, 1] - bpos[b, 1]
                dz = pos[i, 2] - bpos[b, 2]
                rc = brad[b] + rad[i] + skin
                if own[i] != 0 and dx * dx + dy * dy + dz * dz < rc * rc:
                    bcand[w] = i
                    w += 1
        bstart[nb] = w
        if tangent:
            for b in range(nb):
                for q in range(bold_start[b], bold_start[b + 1]):
                    mark[bold_cand[q]] = q
                for k in range(bstart[b], bstart[b + 1]):
                    q = mark[order[bcand[k]]]
                    if q >= bold_start[b] and q < bold_start[b + 1] and bold_cand[q] == order[bcand[k]]:
                        bhist[k, 0] = bold_hist[q, 0]
                        bhist[k, 1] = bold_hist[q, 1]
                        bhist[k, 2] = bold_hist[q, 2]
                    else:
                        bhist[k, 0] = 0.0
                        bhist[k, 1] = 0.0
                        bhist[k, 2] = 0.0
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
            if tangent:
                for ww in range(6):
                    for d in range(3):
                        whist[w, ww, d] = old_wh[q, ww, d] if q >= 0 else 0.0
            w += 1
    wnum[0] = w
    for q in range(nwo):
        mark[old_wg[q]] = -1
    for i in range(n):
        xref[i, 0] = pos[i, 0]
        xref[i, 1] = pos[i, 1]
        xref[i, 2] = pos[i, 2]
    ip[7] += 1
    if ncross > xk.shape[0]:
        # the lists are complete, the cross slots are not: grow them, then rebuild again
        ip[9] = ncross
        return CROSS_FULL
    return OK


# ----------------------------------------------------------------------------------------
# forces

# The pair pass evaluates its touching pairs in batches: a run of rows is walked, each touching
# pair's inputs are gathered into structure-of-arrays buffers (field f of lane q at
# G[f * BST + q]), and _batch evaluates the lanes in one loop that LLVM vectorises (4 contacts
# per AVX2 instruction).  A contact is a long chain of dependent square roots and divisions;
# one at a time it leaves the FP units waiting (measured on the 25k bed, stand-alone: 73 ns a
# contact one at a time, 25 in the batch).  BST is a compile-time constant, so that LLVM sees that the fields
# do not overlap, and not a power of two, so that the 33 fields do not share L1 cache sets.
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
        G[27 * BST + q] = alph[a, b, 0]
        G[28 * BST + q] = alph[a, b, 2]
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
    _gather leaves these fields alone; measured on the 25k bed, the forces of a step: 3 % less time on
    1 thread, 2 % on 2)."""
    if one >= 0:
        a = np.uint64(one)
        for q in range(BATCH):
            G[25 * BST + q] = est[a, a]
            G[26 * BST + q] = ktr[a, a]
            G[27 * BST + q] = alph[a, a, 0]
            G[28 * BST + q] = alph[a, a, 2]
            G[29 * BST + q] = mu[a, a]


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def _lanes(m, G, E, vel, omg, dv, dw, rad, mass, mat, est, ktr, alph, mu, tangent, one):
    """Gather lanes 0..m-1 (E[1, q], E[2, q]: the grains i and j of lane q)."""
    # two loops, each with its own constant: a branch on `one` inside the one loop made the
    # gather slower on both paths (measured: 3.5 -> 4.3 ms of a 25k pair pass, one thread)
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
    # (measured: ~8 % of a step)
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
            # the CPU, measured: 0.7 of 1.8 ms in the walk).  A cross pair (j in a later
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
    if ip[5] != 0:
        nw = wnum[0]
        _wall_slots_(np.searchsorted(wgrain[:nw], lo), np.searchsorted(wgrain[:nw], hi), pos, vel, omg, dv, dw,
                    frc, trq, rad, mass, mat, wgrain, whist, fdw, tdw, ovl, ip[5], fp_[7], fp_[8], fp_[9], estw,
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
    optimise and generate their code once more (_cross_eval and _wall_slots linked in: 14.5 s
    for this compile instead of 7.7), called once a block.  A row block's work is _pair_block;
    this function is the parallel loop over the blocks and what follows it (the largest
    overlap, the cross pairs' histories, the balance of the blocks), without reference counting
    too (_without_nrt: the counting cost nothing measurable here, 0.991 on two threads, but its
    calls were 7 % of this function's IR lines).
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


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def _wall_slots(lo, hi, pos, vel, omg, dv, dw, frc, trq, rad, mass, mat, wgrain, whist, fdw, tdw, ovl, mask,
                Lx, Ly, Lz, estw, ktrw, alphw, muw, dt, tangent):
    """Grain-wall contacts of the wall slots lo..hi-1 (called by pair_forces for each row block's
    grains).  A grain has a slot when it was within reach of a wall at the last list build: no
    other grain can touch one before the next build.  A slot writes only its own grain's rows.
    (A function, not a parallel loop's body: numba's parfor passes made that compile longer
    and the code slower; docs/performance.md.)"""
    for s in range(lo, hi):
        i = np.uint64(wgrain[s])  # (unsigned: see pair_forces)
        ri = rad[i]
        mi = mass[i]
        m = mat[i]
        hrow = whist[0]
        if tangent:
            hrow = whist[s]
        # the wall force less its elastic normal part, and its torque: their work is booked
        # after the kick, with the full-step velocity (stable for strong wall dashpots)
        fdw[s, 0] = 0.0
        fdw[s, 1] = 0.0
        fdw[s, 2] = 0.0
        if tangent:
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
            if dn <= 0.0:
                if tangent:
                    whist[s, w, 0] = 0.0
                    whist[s, w, 1] = 0.0
                    whist[s, w, 2] = 0.0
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
            if tangent:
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
            fx, fy, fz, gx, gy, gz, dsn, dst = _contact_inline(
                nx, ny, nz, dn, ri, mi, vx, vy, vz, ux, uy, uz, estw[m], ktrw[m], alphw[m, 0], alphw[m, 2], muw[m], dt,
                hrow, w, tangent)
            frc[i, 0] += fx
            frc[i, 1] += fy
            frc[i, 2] += fz
            fel = 4.0 / 3.0 * estw[m] * math.sqrt(ri * dn) * dn
            fdw[s, 0] += fx + fel * nx
            fdw[s, 1] += fy + fel * ny
            fdw[s, 2] += fz + fel * nz
            if tangent:
                tx_ = ci * (ny * gz - nz * gy)
                ty_ = ci * (nz * gx - nx * gz)
                tz_ = ci * (nx * gy - ny * gx)
                trq[i, 0] += tx_
                trq[i, 1] += ty_
                trq[i, 2] += tz_
                tdw[s, 0] += tx_
                tdw[s, 1] += ty_
                tdw[s, 2] += tz_


@njit(**_without_nrt(), **JITF, no_cpython_wrapper=True)
def body_forces(pos, vel, omg, dv, dw, rad, mass, mat, bpos, bvel, bomg, bdv, bdw, brad, bmass, bmat,
                bstart, bcand, bhist, bf, bt, bdis, est, ktr, alph, mu, dt, tangent, bovl):
    """Body-grain contacts: one slot per candidate; summed serially afterwards (in advance)."""
    nb = bpos.shape[0]
    for b in range(nb):
        for k in range(bstart[b], bstart[b + 1]):
            i = bcand[k]
            dx = bpos[b, 0] - pos[i, 0]
            dy = bpos[b, 1] - pos[i, 1]
            dz = bpos[b, 2] - pos[i, 2]
            ri = rad[i]
            rb = brad[b]
            rs = ri + rb
            d2 = dx * dx + dy * dy + dz * dz
            bovl[k] = 0.0
            if d2 >= rs * rs:
                bf[k, 0] = 0.0
                bf[k, 1] = 0.0
                bf[k, 2] = 0.0
                bdis[k, 0] = 0.0
                bdis[k, 1] = 0.0
                if tangent:
                    bhist[k, 0] = 0.0
                    bhist[k, 1] = 0.0
                    bhist[k, 2] = 0.0
                    bt[k, 0] = 0.0
                    bt[k, 1] = 0.0
                    bt[k, 2] = 0.0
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
            if tangent:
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
            fx, fy, fz, gx, gy, gz, dsn, dst = _contact(
                nx, ny, nz, dn, reff, meff, vx, vy, vz, ux, uy, uz, est[mi_, mb_], ktr[mi_, mb_],
                alph[mi_, mb_, 0], alph[mi_, mb_, 2], mu[mi_, mb_], dt, bhist, k, tangent)
            bf[k, 0] = fx
            bf[k, 1] = fy
            bf[k, 2] = fz
            bdis[k, 0] = dsn
            bdis[k, 1] = dst
            if tangent:
                bt[k, 0] = ny * gz - nz * gy
                bt[k, 1] = nz * gx - nx * gz
                bt[k, 2] = nx * gy - ny * gx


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


KICK_DRIFT = 0   # integrate(): the opening half kick and the drift
KICK_KICK_DRIFT = 1  # the closing half kick of a step, then the next step's kick and drift
KICK = 2         # the closing half kick alone


@njit(parallel=True, **JIT, no_cpython_wrapper=True)
def integrate(mode, pos, vel, omg, dv, dw, frc, trq, invm, invI, xref, dt, tangent, walls, wslot, fdw, tdw, acc,
              disp2):
    """Velocity Verlet's grain updates, one pass over the grains (one kernel for the three modes
    keeps the compile time down).  The closing kick also books the work of the walls'
    non-elastic force over the step, F . v dt with the full-step velocity.  The fused mode
    does the very operations of KICK then KICK_DRIFT (the force is the same), so results are
    bitwise those of the two passes.  Returns the largest squared displacement since the last
    list build (inf for a non-finite one; 0 in KICK mode)."""
    n = pos.shape[0]
    h = 0.5 * dt
    mx = 0.0
    for i in prange(n):
        u = np.uint64(i)  # (unsigned: see pair_forces)
        a = h * invm[u]
        b = h * invI[u] if tangent else 0.0
        if mode != KICK_DRIFT:
            vel[u, 0] += a * frc[u, 0]
            vel[u, 1] += a * frc[u, 1]
            vel[u, 2] += a * frc[u, 2]
            if tangent:
                omg[u, 0] += b * trq[u, 0]
                omg[u, 1] += b * trq[u, 1]
                omg[u, 2] += b * trq[u, 2]
            ws = wslot[u] if walls else -1
            if ws >= 0:
                us = np.uint64(ws)
                p = fdw[us, 0] * vel[u, 0] + fdw[us, 1] * vel[u, 1] + fdw[us, 2] * vel[u, 2]
                if tangent:
                    p += tdw[us, 0] * omg[u, 0] + tdw[us, 1] * omg[u, 1] + tdw[us, 2] * omg[u, 2]
                acc[u, 2] -= p * dt
        if mode != KICK:
            dv[u, 0] = a * frc[u, 0]
            dv[u, 1] = a * frc[u, 1]
            dv[u, 2] = a * frc[u, 2]
            vel[u, 0] += dv[u, 0]
            vel[u, 1] += dv[u, 1]
            vel[u, 2] += dv[u, 2]
            pos[u, 0] += dt * vel[u, 0]
            pos[u, 1] += dt * vel[u, 1]
            pos[u, 2] += dt * vel[u, 2]
            if tangent:
                dw[u, 0] = b * trq[u, 0]
                dw[u, 1] = b * trq[u, 1]
                dw[u, 2] = b * trq[u, 2]
                omg[u, 0] += dw[u, 0]
                omg[u, 1] += dw[u, 1]
                omg[u, 2] += dw[u, 2]
            dx = pos[u, 0] - xref[u, 0]
            dy = pos[u, 1] - xref[u, 1]
            dz = pos[u, 2] - xref[u, 2]
            d2 = dx * dx + dy * dy + dz * dz
            if not (d2 <= 1e300):
                d2 = np.inf  # NaN or overflow: caught by the guard before any binning
            disp2[u] = d2
            mx = max(mx, d2)
    return mx


@njit(parallel=True, **JIT, no_cpython_wrapper=True)
def _max_of(a):
    # max is order independent: safe as a parallel reduction
    m = 0.0
    for i in prange(a.shape[0]):
        m = max(m, a[i])
    return m


# The adaptive time step (time.adaptive, with time.dt = "auto"): every DT_EVERY steps (a step
# counter, ip[12]) advance takes the largest closing speed v over the contacts that are there or
# about to be (_closing: the listed grain pairs, the grains with a wall slot toward the walls
# they are near, each large body's candidates; grains in free flight with no listed partner do
# not count) and the step that speed needs, target = min(safety t_R, safety t_Hertz(v) / 5)
# (physics.timestep.time_step's rule, t_Hertz = C v^(-1/5) for each kind of contact), and dt_rule moves dt
# toward it: down to it at once, up by at most DT_GROW a look, never above safety t_R; changes
# under DT_HYST are not made (no churn).  The look counts steps, never list builds (their steps
# differ between rank counts) or time, and comes before a step's closing kick, where a chunk
# boundary makes no difference: the dt sequence depends on the state and the step count only.
# A change ends the call after that step's closing kick (status DT_CHANGE, the new dt in
# fp_[17]): the caller rebases the time (t = t0 + (step - step0) dt) and goes on with it.
DT_EVERY = 8
DT_GROW = 1.2
DT_HYST = 0.02
DT_VFLOOR = 0.01  # m/s: the closing speed taken when nothing closes faster (dt defined at rest)


@njit(**JIT)
def dt_rule(dt, target, dtmax):
    """The adaptive step's next dt from the current one and the target (the step the fastest
    closing contact needs, at most dtmax): shrink to the target at once, grow toward it by at
    most DT_GROW, never above dtmax; a change under DT_HYST of dt is not made.  The MPI engine
    calls it with the ranks' least target, the serial loop with its own: the same arithmetic."""
    if target < (1.0 - DT_HYST) * dt:
        return target
    if target > (1.0 + DT_HYST) * dt and dt < dtmax:
        return min(target, DT_GROW * dt, dtmax)
    return dt


@njit(parallel=True, **JIT, no_cpython_wrapper=True)
def _closing(pos, vel, rad, nstart, nj, wnum, wgrain, bpos, bvel, brad, bstart, bcand, fp_, ip):
    """The adaptive step's target dt: min(fp_[13], P_k v_k^(-1/5)) over the kinds of contact k
    (grain-grain, grain-wall, grain-body; P in fp_[14..16]), v_k the largest closing speed
    -(v_j - v_i) . n_ij over the listed pairs of that kind (at least DT_VFLOOR).  A large body's
    own speed counts as a closing speed of its contacts: it meets the grains ahead of it at that
    speed (and before its first contact, with no candidate yet, the impact is resolved for U).
    Max is order independent: the parallel reductions give the same value on any thread count."""
    n = pos.shape[0]
    vg = 0.0
    for i in prange(n):
        u = np.uint64(i)  # (unsigned: see pair_forces)
        c = 0.0
        for k in range(nstart[u], nstart[u + 1]):
            j = np.uint64(nj[k])
            dx = pos[j, 0] - pos[u, 0]
            dy = pos[j, 1] - pos[u, 1]
            dz = pos[j, 2] - pos[u, 2]
            w = (vel[u, 0] - vel[j, 0]) * dx + (vel[u, 1] - vel[j, 1]) * dy + (vel[u, 2] - vel[j, 2]) * dz
            if w > 0.0:
                c = max(c, w / math.sqrt(dx * dx + dy * dy + dz * dz))
        vg = max(vg, c)
    mask = ip[5]
    vw = 0.0
    if mask != 0:
        reach = fp_[2]
        for q in prange(wnum[0]):
            g = np.uint64(wgrain[q])
            c = 0.0
            for a in range(3):
                if (mask & (1 << (2 * a))) != 0 and pos[g, a] - rad[g] < reach:
                    c = max(c, -vel[g, a])
                if (mask & (2 << (2 * a))) != 0 and fp_[7 + a] - pos[g, a] - rad[g] < reach:
                    c = max(c, vel[g, a])
            vw = max(vw, c)
    nb = bpos.shape[0]
    vb = 0.0
    for b in range(nb):
        vb = max(vb, math.sqrt(bvel[b, 0] ** 2 + bvel[b, 1] ** 2 + bvel[b, 2] ** 2))
        for k in range(bstart[b], bstart[b + 1]):
            gi = bcand[k]
            dx = bpos[b, 0] - pos[gi, 0]
            dy = bpos[b, 1] - pos[gi, 1]
            dz = bpos[b, 2] - pos[gi, 2]
            w = (vel[gi, 0] - bvel[b, 0]) * dx + (vel[gi, 1] - bvel[b, 1]) * dy + (vel[gi, 2] - bvel[b, 2]) * dz
            if w > 0.0:
                vb = max(vb, w / math.sqrt(dx * dx + dy * dy + dz * dz))
    t = min(fp_[13], fp_[14] * max(vg, DT_VFLOOR) ** -0.2)
    if mask != 0:
        t = min(t, fp_[15] * max(vw, DT_VFLOOR) ** -0.2)
    if nb > 0:
        t = min(t, fp_[16] * max(vb, DT_VFLOOR) ** -0.2)
    return t


# the kernels advance takes as arguments (after nsteps, resume), in its order, and their return
# types (precompile builds advance's signature from these before the kernels are compiled)
BY_POINTER = ("integrate", "rebuild", "pair_forces", "body_forces", "_max_of", "_kick_bodies", "_pair_block", "_cross_eval",
              "_wall_slots", "scan_pairs", "_copy_rows", "_permute_vec", "_permute_sca", "_permute_int",
              "_transfer_history", "_closing")
POINTER_RETURNS = {"integrate": "float64", "rebuild": "int64", "pair_forces": "float64",
                   "body_forces": "none", "_max_of": "float64", "_kick_bodies": "none", "_pair_block": "none", "_cross_eval": "none",
                   "_wall_slots": "none", "scan_pairs": "none", "_copy_rows": "none", "_permute_vec": "none",
                   "_permute_sca": "none", "_permute_int": "none", "_transfer_history": "none",
                   "_closing": "float64"}


def pointer_kernels() -> tuple:
    """The kernels of BY_POINTER (with NUMBA_DISABLE_JIT: the Python functions)."""
    return tuple(globals()[name] for name in BY_POINTER)


@njit(**_without_nrt(), **JIT)
def advance(nsteps, resume, integrate_, rebuild_, pair_forces_, body_forces_, _max_of_,
            _kick_bodies_, _pair_block_, _cross_eval_, _wall_slots_, scan_pairs_, _copy_rows_, _permute_vec_, _permute_sca_,
            _permute_int_, _transfer_history_, _closing_,
            pos, vel, omg, frc, trq, rad, mass, invm, invI, mat, pid, own, xref, wnum, wslot, wgrain, whist, fdw, tdw, acc, ovl, disp2,
            dv, dw,
            nstart, nj, hist, trs, trk, xk, xr, xc, colf, colt, batg, bato, bent, bsum,
            cellid, cell_start, order, counts, tmp, itmp,
            bpos, bvel, bomg, bfrc, btrq, brad, bmass, binvm, binvI, bmat, bxref, bdv, bdw,
            bstart, bcand, bhist, bf, bt, bdis, bacc, bovl, bold_start, bold_cand, bold_hist, mark,
            est, ktr, alph, mu, estw, ktrw, alphw, muw, fp_, ip, info):
    """Advance up to nsteps velocity-Verlet steps.  Returns (steps done, status).

    integrate_ ... _transfer_history_: the kernels of those names (BY_POINTER), passed as function
    pointers by precompile.bound_advance (_cross_eval_ and _wall_slots_ only go on to
    pair_forces_, scan_pairs_ ... _transfer_history_ to rebuild_), so that this function's
    compile does not optimise and generate their code once more, as linking them in would
    (bench/startup.py; docs/performance.md).

    resume=1: the previous call stopped after the drift of a step because a list was full;
    this call finishes that step first (rebuild, forces, kick).
    With fp_[13] > 0 the adaptive time step (DT_*) looks at the closing speeds every DT_EVERY
    steps; a change of dt ends the call after that step (status DT_CHANGE, the dt in fp_[17];
    under MPI, ip[6] & 1, the look only leaves this rank's target there: the engine decides).
    info receives diagnostics on a stop: [particle index, value].
    """
    dt = fp_[0]
    tangent = ip[3] != 0
    nb = bpos.shape[0]
    half_skin2 = (0.5 * fp_[2]) ** 2
    lim = fp_[10]
    # resume == 2, priming: the lists and the forces of the initial state, with dt = 0 so that
    # no history or dissipation is integrated.  It goes through the loop's one rebuild and force
    # site, so that the force code (the body sums among it) is written once.
    priming = resume == 2
    done = 0
    status = OK  # one exit (the loop breaks with a status)
    walls = ip[5] != 0
    owed = False  # the closing half kick of the previous step, fused into this step's first pass
    while done < nsteps or priming:
        if priming:
            mdisp = 0.0
        elif resume == 0:
            mdisp = integrate_(KICK_KICK_DRIFT if owed else KICK_DRIFT, pos, vel, omg, dv, dw, frc, trq, invm, invI,
                              xref, dt, tangent, walls, wslot, fdw, tdw, acc, disp2)
            if owed:
                _kick_bodies_(bvel, bomg, bfrc, btrq, binvm, binvI, dt, tangent)
            for b in range(nb):
                h = 0.5 * dt * binvm[b]
                for d in range(3):
                    bdv[b, d] = h * bfrc[b, d]
                    bvel[b, d] += bdv[b, d]
                    bpos[b, d] += dt * bvel[b, d]
                    if tangent:
                        bdw[b, d] = 0.5 * dt * binvI[b] * btrq[b, d]
                        bomg[b, d] += bdw[b, d]
        else:
            mdisp = _max_of_(disp2)  # resuming after the drift
        resume = 0
        owed = False
        if mdisp == np.inf:
            for i in range(pos.shape[0]):
                if disp2[i] == np.inf:
                    info[0] = i
                    info[1] = np.nan
                    break
            status = BAD_VALUE
            break
        # ip[6] & 1: the caller (the MPI engine) decides when lists are rebuilt
        moved = (ip[6] & 1) == 0 and mdisp > half_skin2
        for b in range(nb):
            if (ip[6] & 1) != 0:
                break
            dd = 0.0
            for d in range(3):
                dd += (bpos[b, d] - bxref[b, d]) ** 2
            if dd > half_skin2:
                moved = True
        # the adaptive skin (SKIN_*): chosen before the build, which then forces itself (ip[8])
        # so that a build stopped for capacity and resumed builds with the same skin
        smax = fp_[12]
        if smax > 0.0 and (ip[6] & 1) == 0 and not priming and ip[8] == 0:
            if ip[11] >= SKIN_LONG and fp_[2] > SKIN_MIN * smax:  # (the shrink lands on it exactly)
                fp_[2] = max(SKIN_MIN * smax, SKIN_STEP * fp_[2])
                ip[8] = 1
            elif moved and ip[11] < SKIN_SHORT and fp_[2] < smax:
                fp_[2] = min(smax, fp_[2] / SKIN_STEP)
                ip[8] = 1
            half_skin2 = (0.5 * fp_[2]) ** 2
        need = priming or ip[8] != 0 or moved
        if need:
            st = rebuild_(scan_pairs_, _copy_rows_, _permute_vec_, _permute_sca_, _permute_int_, _transfer_history_,
                          pos, vel, omg, frc, trq, rad, mass, invm, invI, mat, pid, own, xref, wnum, wslot, wgrain, whist, acc, dv, dw,
                         nstart, nj, hist, trs, trk, xk, xr, bsum,
                         cellid, cell_start, order, counts, tmp, itmp,
                         bpos, brad, bstart, bcand, bhist, bold_start, bold_cand, bold_hist, mark,
                         fp_, ip)
            if st != OK:
                status = st
                break
            ip[8] = 0
            ip[11] = 0
            for i in range(pos.shape[0]):
                disp2[i] = 0.0
            for b in range(nb):
                for d in range(3):
                    bxref[b, d] = bpos[b, d]
        # the forces: the pair pass (cross pairs and walls in it), the bodies; m = the largest
        # overlap over all contacts
        if priming:
            fp_[0] = 0.0
        dtf = fp_[0]
        g = fp_[1] if ip[4] != 0 else 0.0
        # ip[6] & 2: the caller runs one thread (get_num_threads() here would make this uncacheable)
        direct = (ip[6] & 2) != 0
        one = np.int64(fp_[11]) - 1  # the grains' one material (rebuild), or -1
        # (the pair pass does the cross pairs and the wall contacts too, each block those of its
        # grains, and returns the largest overlap: three parallel regions and their barriers
        # less per step)
        m = pair_forces_(_pair_block_, _cross_eval_, _wall_slots_, pos, vel, omg, dv, dw, frc, trq, rad, mass, mat, own, nstart, nj,
                         hist, trs, xk, xr, xc, colf, colt, batg, bato, bent, bsum, acc, ovl, est, ktr, alph, mu, dtf,
                         tangent, g, (ip[6] & 1) != 0, direct, one, wnum, wgrain, whist, fdw, tdw, fp_, ip, estw, ktrw, alphw, muw)
        if nb > 0:
            body_forces_(pos, vel, omg, dv, dw, rad, mass, mat, bpos, bvel, bomg, bdv, bdw, brad, bmass, bmat, bstart,
                        bcand, bhist, bf, bt, bdis, est, ktr, alph, mu, dtf, tangent, bovl)
            for b in range(nb):
                bfrc[b, 0] = 0.0
                bfrc[b, 1] = 0.0
                bfrc[b, 2] = -bmass[b] * g
                btrq[b, 0] = 0.0
                btrq[b, 1] = 0.0
                btrq[b, 2] = 0.0
                rb = brad[b]
                for k in range(bstart[b], bstart[b + 1]):
                    i = bcand[k]
                    frc[i, 0] += bf[k, 0]
                    frc[i, 1] += bf[k, 1]
                    frc[i, 2] += bf[k, 2]
                    bfrc[b, 0] -= bf[k, 0]
                    bfrc[b, 1] -= bf[k, 1]
                    bfrc[b, 2] -= bf[k, 2]
                    if tangent:
                        hdn = 0.5 * bovl[k] * rad[i]  # half the overlap
                        ci = rad[i] - hdn
                        cb = rb - hdn
                        trq[i, 0] += ci * bt[k, 0]
                        trq[i, 1] += ci * bt[k, 1]
                        trq[i, 2] += ci * bt[k, 2]
                        btrq[b, 0] += cb * bt[k, 0]
                        btrq[b, 1] += cb * bt[k, 1]
                        btrq[b, 2] += cb * bt[k, 2]
                    bacc[b, 0] += bdis[k, 0]
                    bacc[b, 1] += bdis[k, 1]
                    if bovl[k] > ovl[i]:
                        ovl[i] = bovl[k]
                    m = max(m, bovl[k])
        if priming:
            fp_[0] = dt
            break
        done += 1
        ip[11] += 1
        # the adaptive time step's look (DT_*), before the closing kick wherever a call ends
        newdt = False
        if fp_[13] > 0.0:
            ip[12] += 1
            if ip[12] >= DT_EVERY:
                ip[12] = 0
                target = _closing_(pos, vel, rad, nstart, nj, wnum, wgrain, bpos, bvel, brad, bstart, bcand, fp_, ip)
                if (ip[6] & 1) != 0:
                    fp_[17] = target  # the engine takes the least over the ranks
                else:
                    nd = dt_rule(dt, target, fp_[13])
                    if nd != dt:
                        fp_[17] = nd
                        newdt = True
        # stability guard: overlap beyond the limit (m: the largest over all contacts), or a
        # non-finite value
        bad = False
        for b in range(nb):
            for d in range(3):
                if not (math.isfinite(bpos[b, d]) and math.isfinite(bvel[b, d]) and math.isfinite(bfrc[b, d])):
                    bad = True
        stop = m > lim or not (m == m) or bad or newdt
        if done < nsteps and not stop:
            owed = True  # the closing kick goes with the next step's kick and drift
            continue
        # (a mode of plain int type, as in the call above, not a literal)
        closing = KICK if done > 0 else KICK_DRIFT
        integrate_(closing, pos, vel, omg, dv, dw, frc, trq, invm, invI, xref, dt, tangent, walls, wslot, fdw, tdw,
                  acc, disp2)
        _kick_bodies_(bvel, bomg, bfrc, btrq, binvm, binvI, dt, tangent)
        if m > lim or not (m == m):
            for i in range(pos.shape[0]):
                if not (ovl[i] <= lim):
                    info[0] = i
                    info[1] = ovl[i]
                    break
            status = OVERLAP
            break
        if bad:
            info[0] = -1
            status = BAD_VALUE
            break
        if newdt:
            status = DT_CHANGE
            break
    return done, status


@njit(**JIT, no_cpython_wrapper=True)
def _kick_bodies(bvel, bomg, bfrc, btrq, binvm, binvI, dt, tangent):
    """The closing half kick of the large bodies."""
    for b in range(bvel.shape[0]):
        h = 0.5 * dt * binvm[b]
        for d in range(3):
            bvel[b, d] += h * bfrc[b, d]
            if tangent:
                bomg[b, d] += 0.5 * dt * binvI[b] * btrq[b, d]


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


@njit(**_without_nrt(), **JIT)
def elastic_energy(pos, rad, mat, nstart, nj, hist, wslot, whist, est, ktr, estw, ktrw, fp_, ip,
                   bpos, brad, bmat, bstart, bcand, bhist):
    """Elastic energy: normal (Hertz, all contacts), tangential springs of grain pairs and bodies,
    tangential springs at walls; serial, deterministic."""
    n = pos.shape[0]
    en = 0.0
    et = 0.0
    etw = 0.0
    tangent = ip[3] != 0
    cnt = 0
    for i in range(n):
        for k in range(nstart[i], nstart[i + 1]):
            j = nj[k]
            d = math.sqrt((pos[j, 0] - pos[i, 0]) ** 2 + (pos[j, 1] - pos[i, 1]) ** 2 + (pos[j, 2] - pos[i, 2]) ** 2)
            dn = rad[i] + rad[j] - d
            if dn > 0.0:
                cnt += 1
                reff = rad[i] * rad[j] / (rad[i] + rad[j])
                e = est[mat[i], mat[j]]
                en += 8.0 / 15.0 * e * math.sqrt(reff) * dn ** 2.5
                if tangent:
                    ks = ktr[mat[i], mat[j]] * 4.0 / 3.0 * e * math.sqrt(reff * dn)
                    et += 0.5 * ks * (hist[k, 0] ** 2 + hist[k, 1] ** 2 + hist[k, 2] ** 2)
    mask = ip[5]
    L = (fp_[7], fp_[8], fp_[9])
    cw = 0
    for i in range(n):
        for w in range(6):
            if (mask >> w) & 1 == 0:
                continue
            ax = w // 2
            gap = pos[i, ax] if w % 2 == 0 else L[ax] - pos[i, ax]
            dn = rad[i] - gap
            if dn > 0.0:
                cw += 1
                e = estw[mat[i]]
                en += 8.0 / 15.0 * e * math.sqrt(rad[i]) * dn ** 2.5
                if tangent:
                    ks = ktrw[mat[i]] * 4.0 / 3.0 * e * math.sqrt(rad[i] * dn)
                    s = wslot[i]
                    if s >= 0:
                        etw += 0.5 * ks * (whist[s, w, 0] ** 2 + whist[s, w, 1] ** 2 + whist[s, w, 2] ** 2)
    cb = 0
    for b in range(bpos.shape[0]):
        for k in range(bstart[b], bstart[b + 1]):
            i = bcand[k]
            d = math.sqrt((bpos[b, 0] - pos[i, 0]) ** 2 + (bpos[b, 1] - pos[i, 1]) ** 2 + (bpos[b, 2] - pos[i, 2]) ** 2)
            dn = rad[i] + brad[b] - d
            if dn > 0.0:
                cb += 1
                reff = rad[i] * brad[b] / (rad[i] + brad[b])
                e = est[mat[i], bmat[b]]
                en += 8.0 / 15.0 * e * math.sqrt(reff) * dn ** 2.5
                if tangent:
                    ks = ktr[mat[i], bmat[b]] * 4.0 / 3.0 * e * math.sqrt(reff * dn)
                    et += 0.5 * ks * (bhist[k, 0] ** 2 + bhist[k, 1] ** 2 + bhist[k, 2] ** 2)
    return en, et, etw, cnt, cw, cb


@njit(**JIT)
def contacts_per_grain(pos, rad, nstart, nj, counts_out):
    n = pos.shape[0]
    for i in range(n):
        counts_out[i] = 0
    for i in range(n):
        for k in range(nstart[i], nstart[i + 1]):
            j = nj[k]
            d2 = (pos[j, 0] - pos[i, 0]) ** 2 + (pos[j, 1] - pos[i, 1]) ** 2 + (pos[j, 2] - pos[i, 2]) ** 2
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
