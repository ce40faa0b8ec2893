"""Velocity Verlet (kick, drift) and the adaptive time step's look at the closing speeds."""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .jit import FP_DT_MAX, FP_LX, FP_LY, FP_P_BODY, FP_P_GRAIN, FP_P_WALL, FP_SKIN, IP_WALLS, JIT, PERIODIC_X, PERIODIC_Y, WALL_BITS
from .periodic import _image, _image_any, _wrap


KICK_DRIFT = 0   # integrate(): the opening half kick and the drift
KICK_KICK_DRIFT = 1  # the closing half kick of a step, then the next step's kick and drift
KICK = 2         # the closing half kick alone


@njit(parallel=True, **JIT, no_cpython_wrapper=True)
def integrate(mode, pos, vel, omg, dv, dw, frc, trq, invm, invI, xref, dt, fric, walls, wslot, fdw, tdw, acc,
              disp2, fp_, ip):
    """Velocity Verlet's grain updates, one pass over the grains (one kernel for the three modes
    keeps the compile time down).  The closing kick also books the work of the walls'
    non-elastic force over the step, F . v dt with the full-step velocity.  The fused mode
    does the very operations of KICK then KICK_DRIFT (the force is the same), so results are
    bitwise those of the two passes.  Returns the largest squared displacement since the last
    list build (inf for a non-finite one; 0 in KICK mode).  On a periodic axis (box.periodic) the
    drift wraps a grain that left the box back in across the seam, and its displacement is the
    nearest image's (the list's reference positions xref stay where the build took them)."""
    n = pos.shape[0]
    h = 0.5 * dt
    mx = 0.0
    perx = (ip[IP_WALLS] & PERIODIC_X) != 0
    pery = (ip[IP_WALLS] & PERIODIC_Y) != 0
    Lx = fp_[FP_LX]
    Ly = fp_[FP_LY]
    for i in prange(n):
        u = np.uint64(i)  # (unsigned: see pair_forces)
        a = h * invm[u]
        b = h * invI[u] if fric else 0.0
        if mode != KICK_DRIFT:
            vel[u, 0] += a * frc[u, 0]
            vel[u, 1] += a * frc[u, 1]
            vel[u, 2] += a * frc[u, 2]
            if fric:
                omg[u, 0] += b * trq[u, 0]
                omg[u, 1] += b * trq[u, 1]
                omg[u, 2] += b * trq[u, 2]
            ws = wslot[u] if walls else -1
            if ws >= 0:
                us = np.uint64(ws)
                p = fdw[us, 0] * vel[u, 0] + fdw[us, 1] * vel[u, 1] + fdw[us, 2] * vel[u, 2]
                if fric:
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
            if fric:
                dw[u, 0] = b * trq[u, 0]
                dw[u, 1] = b * trq[u, 1]
                dw[u, 2] = b * trq[u, 2]
                omg[u, 0] += dw[u, 0]
                omg[u, 1] += dw[u, 1]
                omg[u, 2] += dw[u, 2]
            dx = pos[u, 0] - xref[u, 0]
            dy = pos[u, 1] - xref[u, 1]
            dz = pos[u, 2] - xref[u, 2]
            if perx:
                pos[u, 0] = _wrap(pos[u, 0], Lx)
                dx = _image(dx, Lx)
            if pery:
                pos[u, 1] = _wrap(pos[u, 1], Ly)
                dy = _image(dy, Ly)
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
    perx = (ip[IP_WALLS] & PERIODIC_X) != 0  # box.periodic: distances to the nearest image
    pery = (ip[IP_WALLS] & PERIODIC_Y) != 0
    Lx = fp_[FP_LX]
    Ly = fp_[FP_LY]
    for i in prange(n):
        u = np.uint64(i)  # (unsigned: see pair_forces)
        c = 0.0
        for k in range(nstart[u], nstart[u + 1]):
            j = np.uint64(nj[k])
            dx = pos[j, 0] - pos[u, 0]
            dy = pos[j, 1] - pos[u, 1]
            dz = pos[j, 2] - pos[u, 2]
            if perx:
                dx = _image(dx, Lx)
            if pery:
                dy = _image(dy, Ly)
            w = (vel[u, 0] - vel[j, 0]) * dx + (vel[u, 1] - vel[j, 1]) * dy + (vel[u, 2] - vel[j, 2]) * dz
            if w > 0.0:
                c = max(c, w / math.sqrt(dx * dx + dy * dy + dz * dz))
        vg = max(vg, c)
    mask = ip[IP_WALLS] & WALL_BITS
    vw = 0.0
    if mask != 0:
        reach = fp_[FP_SKIN]
        for q in prange(wnum[0]):
            g = np.uint64(wgrain[q])
            c = 0.0
            for a in range(3):
                if (mask & (1 << (2 * a))) != 0 and pos[g, a] - rad[g] < reach:
                    c = max(c, -vel[g, a])
                if (mask & (2 << (2 * a))) != 0 and fp_[FP_LX + a] - pos[g, a] - rad[g] < reach:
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
            if perx:
                dx = _image_any(dx, Lx)
            if pery:
                dy = _image_any(dy, Ly)
            w = (vel[gi, 0] - bvel[b, 0]) * dx + (vel[gi, 1] - bvel[b, 1]) * dy + (vel[gi, 2] - bvel[b, 2]) * dz
            if w > 0.0:
                vb = max(vb, w / math.sqrt(dx * dx + dy * dy + dz * dz))
    t = min(fp_[FP_DT_MAX], fp_[FP_P_GRAIN] * max(vg, DT_VFLOOR) ** -0.2)
    if mask != 0:
        t = min(t, fp_[FP_P_WALL] * max(vw, DT_VFLOOR) ** -0.2)
    if nb > 0:
        t = min(t, fp_[FP_P_BODY] * max(vb, DT_VFLOOR) ** -0.2)
    return t
