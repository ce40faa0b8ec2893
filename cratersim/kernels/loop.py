"""The compiled time loop (advance) and the registry of the kernels it takes by pointer."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .bodies import _kick_bodies, body_forces
from .cells import (SKIN_LONG, SKIN_MIN, SKIN_SHORT, SKIN_STEP, _copy_rows, _permute_int, _permute_sca,
    _permute_vec, _transfer_history, rebuild, scan_pairs)
from .integrator import DT_EVERY, KICK, KICK_DRIFT, KICK_KICK_DRIFT, _closing, _max_of, dt_rule, integrate
from .jit import (BAD_VALUE, DT_CHANGE, FP_DT, FP_DT_MAX, FP_DT_NEXT, FP_G, FP_MAX_OVERLAP, FP_ONE_MATERIAL,
    FP_SKIN, FP_SKIN_DECK, FRICTION_ROLLING, IP_FLAGS, IP_GRAVITY, IP_REBUILD, IP_SINCE_BUILD, IP_SINCE_DT, IP_FRICTION,
    IP_WALLS, JIT, OK, OVERLAP, WALL_BITS, _without_nrt)
from .pairs import _cross_eval, _pair_block, pair_forces
from .walls import _wall_slots


# the kernels advance takes as arguments (after nsteps, resume), in its order, and their return
# types (precompile builds advance's signature from these before the kernels are compiled)
#: the kernels advance takes by pointer (its parameters named after them with a trailing _), by
#: name, in advance's order: precompile compiles them apart and passes their addresses
REGISTRY = {"integrate": integrate, "rebuild": rebuild, "pair_forces": pair_forces, "body_forces": body_forces,
            "_max_of": _max_of, "_kick_bodies": _kick_bodies, "_pair_block": _pair_block, "_cross_eval": _cross_eval,
            "_wall_slots": _wall_slots, "scan_pairs": scan_pairs, "_copy_rows": _copy_rows,
            "_permute_vec": _permute_vec, "_permute_sca": _permute_sca, "_permute_int": _permute_int,
            "_transfer_history": _transfer_history, "_closing": _closing}
BY_POINTER = tuple(REGISTRY)
#: their return types (numba type names), so that advance's signature needs no compile of them
POINTER_RETURNS = {"integrate": "float64", "rebuild": "int64", "pair_forces": "float64",
                   "body_forces": "none", "_max_of": "float64", "_kick_bodies": "none", "_pair_block": "none", "_cross_eval": "none",
                   "_wall_slots": "none", "scan_pairs": "none", "_copy_rows": "none", "_permute_vec": "none",
                   "_permute_sca": "none", "_permute_int": "none", "_transfer_history": "none",
                   "_closing": "float64"}


def pointer_kernels() -> tuple:
    """The kernels of BY_POINTER, in its order (with NUMBA_DISABLE_JIT: the Python functions)."""
    return tuple(REGISTRY.values())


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
    dt = fp_[FP_DT]
    fric = ip[IP_FRICTION]  # the friction code (FRICTION_*)
    nb = bpos.shape[0]
    half_skin2 = (0.5 * fp_[FP_SKIN]) ** 2
    lim = fp_[FP_MAX_OVERLAP]
    # resume == 2, priming: the lists and the forces of the initial state, with dt = 0 so that
    # no history or dissipation is integrated.  It goes through the loop's one rebuild and force
    # site, so that the force code (the body sums among it) is written once.
    priming = resume == 2
    done = 0
    status = OK  # one exit (the loop breaks with a status)
    walls = (ip[IP_WALLS] & WALL_BITS) != 0
    owed = False  # the closing half kick of the previous step, fused into this step's first pass
    while done < nsteps or priming:
        if priming:
            mdisp = 0.0
        elif resume == 0:
            mdisp = integrate_(KICK_KICK_DRIFT if owed else KICK_DRIFT, pos, vel, omg, dv, dw, frc, trq, invm, invI,
                              xref, dt, fric, walls, wslot, fdw, tdw, acc, disp2, fp_, ip)
            if owed:
                _kick_bodies_(bvel, bomg, bfrc, btrq, binvm, binvI, dt, fric)
            for b in range(nb):
                h = 0.5 * dt * binvm[b]
                for d in range(3):
                    bdv[b, d] = h * bfrc[b, d]
                    bvel[b, d] += bdv[b, d]
                    bpos[b, d] += dt * bvel[b, d]
                    if fric:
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
        moved = (ip[IP_FLAGS] & 1) == 0 and mdisp > half_skin2
        for b in range(nb):
            if (ip[IP_FLAGS] & 1) != 0:
                break
            dd = 0.0
            for d in range(3):
                dd += (bpos[b, d] - bxref[b, d]) ** 2
            if dd > half_skin2:
                moved = True
        # the adaptive skin (SKIN_*): chosen before the build, which then forces itself (ip[8])
        # so that a build stopped for capacity and resumed builds with the same skin
        smax = fp_[FP_SKIN_DECK]
        if smax > 0.0 and (ip[IP_FLAGS] & 1) == 0 and not priming and ip[IP_REBUILD] == 0:
            if ip[IP_SINCE_BUILD] >= SKIN_LONG and fp_[FP_SKIN] > SKIN_MIN * smax:  # (the shrink lands on it exactly)
                fp_[FP_SKIN] = max(SKIN_MIN * smax, SKIN_STEP * fp_[FP_SKIN])
                ip[IP_REBUILD] = 1
            elif moved and ip[IP_SINCE_BUILD] < SKIN_SHORT and fp_[FP_SKIN] < smax:
                fp_[FP_SKIN] = min(smax, fp_[FP_SKIN] / SKIN_STEP)
                ip[IP_REBUILD] = 1
            half_skin2 = (0.5 * fp_[FP_SKIN]) ** 2
        need = priming or ip[IP_REBUILD] != 0 or moved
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
            ip[IP_REBUILD] = 0
            ip[IP_SINCE_BUILD] = 0
            for i in range(pos.shape[0]):
                disp2[i] = 0.0
            for b in range(nb):
                for d in range(3):
                    bxref[b, d] = bpos[b, d]
        # the forces: the pair pass (cross pairs and walls in it), the bodies; m = the largest
        # overlap over all contacts
        if priming:
            fp_[FP_DT] = 0.0
        dtf = fp_[FP_DT]
        g = fp_[FP_G] if ip[IP_GRAVITY] != 0 else 0.0
        # ip[6] & 2: the caller runs one thread (get_num_threads() here would make this uncacheable)
        direct = (ip[IP_FLAGS] & 2) != 0
        one = np.int64(fp_[FP_ONE_MATERIAL]) - 1  # the grains' one material (rebuild), or -1
        # (the pair pass does the cross pairs and the wall contacts too, each block those of its
        # grains, and returns the largest overlap: three parallel regions and their barriers
        # less per step)
        m = pair_forces_(_pair_block_, _cross_eval_, _wall_slots_, pos, vel, omg, dv, dw, frc, trq, rad, mass, mat, own, nstart, nj,
                         hist, trs, xk, xr, xc, colf, colt, batg, bato, bent, bsum, acc, ovl, est, ktr, alph, mu, dtf,
                         fric, g, (ip[IP_FLAGS] & 1) != 0, direct, one, wnum, wgrain, whist, fdw, tdw, fp_, ip, estw, ktrw, alphw, muw)
        if nb > 0:
            body_forces_(pos, vel, omg, dv, dw, rad, mass, mat, bpos, bvel, bomg, bdv, bdw, brad, bmass, bmat, bstart,
                        bcand, bhist, bf, bt, bdis, est, ktr, alph, mu, dtf, fric, bovl, fp_, ip)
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
                    if fric:
                        hdn = 0.5 * bovl[k] * rad[i]  # half the overlap
                        ci = rad[i] - hdn
                        cb = rb - hdn
                        trq[i, 0] += ci * bt[k, 0]
                        trq[i, 1] += ci * bt[k, 1]
                        trq[i, 2] += ci * bt[k, 2]
                        btrq[b, 0] += cb * bt[k, 0]
                        btrq[b, 1] += cb * bt[k, 1]
                        btrq[b, 2] += cb * bt[k, 2]
                        if fric & FRICTION_ROLLING:
                            trq[i, 0] -= bt[k, 3]  # the rolling torque (kernels.body_forces)
                            trq[i, 1] -= bt[k, 4]
                            trq[i, 2] -= bt[k, 5]
                            btrq[b, 0] += bt[k, 3]
                            btrq[b, 1] += bt[k, 4]
                            btrq[b, 2] += bt[k, 5]
                    bacc[b, 0] += bdis[k, 0]
                    bacc[b, 1] += bdis[k, 1]
                    if bovl[k] > ovl[i]:
                        ovl[i] = bovl[k]
                    m = max(m, bovl[k])
        if priming:
            fp_[FP_DT] = dt
            break
        done += 1
        ip[IP_SINCE_BUILD] += 1
        # the adaptive time step's look (DT_*), before the closing kick wherever a call ends
        newdt = False
        if fp_[FP_DT_MAX] > 0.0:
            ip[IP_SINCE_DT] += 1
            if ip[IP_SINCE_DT] >= DT_EVERY:
                ip[IP_SINCE_DT] = 0
                target = _closing_(pos, vel, rad, nstart, nj, wnum, wgrain, bpos, bvel, brad, bstart, bcand, fp_, ip)
                if (ip[IP_FLAGS] & 1) != 0:
                    fp_[FP_DT_NEXT] = target  # the engine takes the least over the ranks
                else:
                    nd = dt_rule(dt, target, fp_[FP_DT_MAX])
                    if nd != dt:
                        fp_[FP_DT_NEXT] = nd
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
        integrate_(closing, pos, vel, omg, dv, dw, frc, trq, invm, invI, xref, dt, fric, walls, wslot, fdw, tdw,
                  acc, disp2, fp_, ip)
        _kick_bodies_(bvel, bomg, bfrc, btrq, binvm, binvI, dt, fric)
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
