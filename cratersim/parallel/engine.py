"""The distributed time loop: each rank advances the grains of its brick plus ghost copies of
its neighbours' grains within the interaction range, with the same compiled kernels as a
serial run.

Per step (Python, a few small MPI calls; the physics stays in the kernels):
  1. `kernels.advance(1)` on owned grains and ghosts alike (velocity Verlet, forces, walls,
     the projectile's contacts with owned grains only);
  2. the projectile's force, torque and dissipation: every rank's contact terms gathered and
     summed exactly rounded (math.fsum), so that the sums and the body's closing half kick
     are the same bits on any number of ranks;
  3. forward halo exchange: every ghost takes its owner's position, velocity, spin, force,
     torque and last half kick, so the next step moves it exactly as the owner moves it;
  4. one allreduce of (status, largest displacement since the lists were built, plus two
     steps of travel): past half the skin, every rank rebuilds at once: owned grains that
     left the brick migrate to their new owner with all their arrays and the histories of
     their contacts (keyed by particle ids), ghosts are chosen anew, lists are rebuilt.

Pair histories are integrated redundantly for pairs that straddle a cut (both ranks hold
both grains with bitwise equal inputs); a rank's history is authoritative for the pairs that
touch one of its own grains, and only those travel.

The results are bitwise those of any other rank count (and of one process with
parallel.reproducible, which runs this loop on one rank): every rank numbers cells on the whole
box's grid with the driver's axis and orders the grains of a cell by id, so its order is the
global order restricted to its grains, and a grain's row and column sums add the same terms
in the same order on every decomposition; a pair's dissipation is booked on the rank owning
its row grain; the rebuild is decided from the largest travel over all ranks (a max: exact);
a state scattered anew (a restart) is listed at the positions of the last build (xref).

After every `advance` call the owned grains of all ranks are gathered into the driver's
state, replicated on every rank and ordered by particle id (then re-listed), so that stage
code, energies, outputs and checkpoints see one serial-looking state and take identical
decisions on every rank; only rank 0 writes files.  The particle count is checked at every
gather.  Cost: O(N) per rank per gather (an output interval), not per step.
"""
from __future__ import annotations

import math
import time as _time
from math import sqrt as math_sqrt

import numba
import numpy as np
from numba import njit

from .. import kernels as K
from ..errors import StabilityError
from ..kernels.precompile import bound_advance, bound_kernel
from ..state import BODY_ARRAYS, GRAIN_ARRAYS, State, grow_for, kernel_args
from .decomp import Decomposition

_SHIFT = np.int64(1) << np.int64(31)


# ---- pid-keyed contact histories -----------------------------------------------------------

def pair_table(st: State, authoritative_only: bool):
    """(key, value) of the live pair histories: key = lo * 2^31 + hi over particle ids, value
    oriented from lo to hi (st.hw columns).  authoritative_only: pairs that touch an owned grain."""
    empty = (np.zeros(0, np.int64), np.zeros((0, st.hw)))
    if not st.tangent:
        return empty
    n = st.n
    npair = int(st.nstart[n])
    if npair == 0:
        return empty
    rows = np.repeat(np.arange(n), np.diff(st.nstart[: n + 1]))
    cols = st.nj[:npair]
    h = st.hist[:npair]
    keep = np.any(h != 0.0, axis=1)
    if authoritative_only:
        keep &= (st.own[rows] != 0) | (st.own[cols] != 0)
    pa, pb = st.pid[rows[keep]], st.pid[cols[keep]]
    sgn = np.where(pa < pb, 1.0, -1.0)
    key = np.minimum(pa, pb) * _SHIFT + np.maximum(pa, pb)
    return key, h[keep] * sgn[:, None]


def body_table(st: State):
    empty = (np.zeros(0, np.int64), np.zeros((0, st.hw)))
    if not st.tangent or st.nb == 0:
        return empty
    keys, vals = [], []
    for b in range(st.nb):
        k0, k1 = int(st.bstart[b]), int(st.bstart[b + 1])
        h = st.bhist[k0:k1]
        keep = np.any(h != 0.0, axis=1)
        keys.append(b * _SHIFT + st.pid[st.bcand[k0:k1][keep]])
        vals.append(h[keep])
    return np.concatenate(keys), np.concatenate(vals)


def _dedupe(key, val):
    if key.shape[0] == 0:
        return key, val
    u, first = np.unique(key, return_index=True)
    return u, val[first]


def select(table, pids):
    """Entries of a pair table that involve one of pids."""
    key, val = table
    if key.shape[0] == 0:
        return table
    m = np.isin(key // _SHIFT, pids) | np.isin(key % _SHIFT, pids)
    return key[m], val[m]


def select_body(table, pids):
    key, val = table
    if key.shape[0] == 0:
        return table
    m = np.isin(key % _SHIFT, pids)
    return key[m], val[m]


def _concat(tables):
    tables = [t for t in tables if t is not None and t[0].shape[0]]
    if not tables:
        return np.zeros(0, np.int64), np.zeros((0, 3))
    return _dedupe(np.concatenate([t[0] for t in tables]), np.concatenate([t[1] for t in tables]))


def fill_histories(st: State, table, btable):
    """Set every listed pair's (and body candidate's) history from the pid-keyed tables."""
    if not st.tangent:
        return
    n = st.n
    npair = int(st.nstart[n])
    st.hist[:npair] = 0.0
    key, val = table
    if npair and key.shape[0]:
        rows = np.repeat(np.arange(n), np.diff(st.nstart[: n + 1]))
        pa, pb = st.pid[rows], st.pid[st.nj[:npair]]
        q = np.minimum(pa, pb) * _SHIFT + np.maximum(pa, pb)
        idx = np.minimum(np.searchsorted(key, q), key.shape[0] - 1)
        ok = key[idx] == q
        sgn = np.where(pa < pb, 1.0, -1.0)
        st.hist[:npair][ok] = val[idx[ok]] * sgn[ok, None]
    if st.nb:
        ncand = int(st.bstart[st.nb])
        st.bhist[:ncand] = 0.0
        key, val = btable
        if ncand and key.shape[0]:
            b_of = np.repeat(np.arange(st.nb), np.diff(st.bstart[: st.nb + 1]))
            q = b_of * _SHIFT + st.pid[st.bcand[:ncand]]
            idx = np.minimum(np.searchsorted(key, q), key.shape[0] - 1)
            ok = key[idx] == q
            st.bhist[:ncand][ok] = val[idx[ok]]


def relist(st: State, fp, ip, table, btable, sim, at_ref: bool = False):
    """Sort, build the pair and body lists from scratch, then restore all history by ids (sim:
    the Simulation, for its tables).  at_ref: build them at the positions of the last build
    (xref, bxref), as that build made them, and keep the positions and xref."""
    if at_ref:
        pid0, pos0, bpos0 = st.pid.copy(), st.pos.copy(), st.bpos.copy()
        st.pos[...] = st.xref
        st.bpos[...] = st.bxref
    st.nstart[:] = 0
    st.bstart[:] = 0
    # compiled for the arrays' types (a growth keeps them), its kernels bound as pointers
    rebuild = bound_kernel("rebuild", kernel_args(st, sim.tables, fp, ip, sim.info))
    while True:
        s = rebuild(st.pos, st.vel, st.omg, st.frc, st.trq, st.rad, st.mass, st.invm, st.invI, st.mat,
                    st.pid, st.own, st.xref, st.wnum, st.wslot, st.wgrain, st.whist, st.acc, st.dv, st.dw,
                    st.nstart, st.nj, st.hist, st.trs, st.trk, st.xk, st.xr, st.bsum,
                    st.cellid, st.cell_start, st.order, st.counts, st.tmp, st.itmp,
                    st.bpos, st.brad, st.bstart, st.bcand, st.bhist, st.bold_start, st.bold_cand,
                    st.bold_hist, st.mark, fp, ip)
        if s == K.OK:
            break
        grow_for(st, s, ip[K.IP_NEED])
        st.nstart[:] = 0
        st.bstart[:] = 0
    fill_histories(st, table, btable)
    st.bxref[...] = st.bpos
    st.disp2[:] = 0.0
    if at_ref:
        o = np.argsort(pid0, kind="stable")
        st.pos[...] = pos0[o[np.searchsorted(pid0[o], st.pid)]]  # the build sorted the grains
        st.bpos[...] = bpos0


@njit(cache=True)
def _travel(disp2, vel, dt):
    """Largest distance a grain may be from its list position by the end of the next step."""
    m = 0.0
    for i in range(disp2.shape[0]):
        v = math_sqrt(vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1] + vel[i, 2] * vel[i, 2])
        d = math_sqrt(disp2[i]) + 2.0 * v * dt
        if d > m:
            m = d
    return m


# ---- the engine ----------------------------------------------------------------------------

class Engine:
    """One rank's part of a Simulation, which it advances: the Simulation's own state is the
    gathered driver copy.  A new driver state (sim.state assigned) is scattered anew at the
    next advance."""

    def __init__(self, sim, comm):
        self.sim = sim
        self.c = comm
        self._driver = None  # the driver state scattered last (None: scatter at the next advance)

    def _start(self):
        """Take this rank's part of the driver state, with the Simulation's parameters."""
        sim = self.sim
        comm = self.c
        g = sim.state
        self._driver = g
        self.N = g.n
        self.nb = g.nb
        self.tangent = g.tangent
        self.roll = g.roll
        self.coh = g.coh
        self.dec = Decomposition(sim.deck.box.size, comm.size, sim.deck.box.periodic)
        self.rank = comm.rank
        self.fp = sim.fp.copy()
        self.ip = sim.ip.copy()
        self.ip[K.IP_FLAGS] = 1  # lists are rebuilt when this engine says so
        self.ip[K.IP_REBUILD] = 0
        self.ncell = int(g.cell_start.shape[0] - 1)
        self.comm_time = 0.0
        self.rebuilds = 0
        self.migrated = 0
        self.rmax = float(g.rad.max()) if g.n else 0.0
        self.scatter()

    # -- halo geometry ------------------------------------------------------------------
    @property
    def halo(self) -> float:
        return 2.0 * self.rmax + float(self.fp[K.FP_SKIN])

    @property
    def _moving(self):
        """Per-grain arrays that travel with a grain (dw and the wall history exist with friction)."""
        return [k for k in GRAIN_ARRAYS if self.tangent or k != "dw"] + (["whist"] if self.tangent else [])

    def _sync_params(self):
        sim = self.sim
        self.fp[K.FP_DT] = sim.fp[K.FP_DT]
        self.fp[K.FP_G] = sim.fp[K.FP_G]
        self.fp[K.FP_MAX_OVERLAP] = sim.fp[K.FP_MAX_OVERLAP]
        self.fp[K.FP_DT_MAX:K.FP_P_BODY + 1] = sim.fp[K.FP_DT_MAX:K.FP_P_BODY + 1]  # the adaptive time step's limits (kernels.DT_*)
        self.ip[K.IP_FRICTION:K.IP_WALLS + 1] = sim.ip[K.IP_FRICTION:K.IP_WALLS + 1]
        self.ip[K.IP_SINCE_DT] = sim.ip[K.IP_SINCE_DT]  # its step counter

    # -- building the local state ----------------------------------------------------------
    def scatter(self):
        """Take this rank's grains and ghosts from the (replicated) driver state."""
        g = self.sim.state
        names = self._moving
        # at the positions of the last list build (xref): where the ranks' lists were built,
        # so that a run scattered anew (a restart, on any rank count) goes on as it was
        ref = g.xref
        owner = self.dec.owner(ref)
        mine = np.flatnonzero(owner == self.rank)
        mine = mine[np.argsort(g.pid[mine], kind="stable")]
        cols = {k: g.column(k) for k in names}  # the wall history as a dense copy
        parts = [{k: cols[k][mine] for k in names}]
        recv_pids, send_pids = {}, {}
        for r in self.dec.neighbours(self.rank, self.halo):
            gi = np.flatnonzero((owner == r) & self.dec.near(ref, self.rank, self.halo))
            gi = gi[np.argsort(g.pid[gi], kind="stable")]
            if gi.shape[0]:
                parts.append({k: cols[k][gi] for k in names})
                recv_pids[r] = g.pid[gi]
            si = np.flatnonzero((owner == self.rank) & self.dec.near(ref, r, self.halo))
            if si.shape[0]:
                send_pids[r] = np.sort(g.pid[si])
        nown = mine.shape[0]
        pids = np.concatenate([p["pid"] for p in parts])
        table = _dedupe(*select(pair_table(g, False), pids))
        btable = _dedupe(*select_body(body_table(g), pids))
        bodies = {k: getattr(g, k).copy() for k in BODY_ARRAYS}
        # the body contacts' dissipation is kept by the engine (_body_reduce), the same on every rank
        self.bacc = g.bacc.copy()
        pair_cap = max(16, int(g.pair_cap * (len(pids) / max(1, g.n))) + 64)
        self._install(parts, nown, bodies, table, btable, recv_pids, send_pids, pair_cap, g.cand_cap, at_ref=True)

    def _install(self, parts, nown, bodies, table, btable, recv_pids, send_pids, pair_cap, cand_cap, at_ref=False):
        n = int(sum(p["pid"].shape[0] for p in parts))
        st = State(n, self.nb, self.tangent, self.ncell, pair_cap=pair_cap, cand_cap=cand_cap if self.nb else 1,
                   roll=self.roll, coh=self.coh)
        for k in parts[0]:
            if n:
                st.set_column(k, np.concatenate([p[k] for p in parts]))
        st.own[:] = 0
        st.own[:nown] = 1
        for k, v in bodies.items():
            getattr(st, k)[...] = v
        relist(st, self.fp, self.ip, table, btable, self.sim, at_ref)
        self.st = st
        self.nown = nown
        sorter = np.argsort(st.pid, kind="stable")
        spid = st.pid[sorter]

        def loc(p):
            return sorter[np.searchsorted(spid, p)]
        self.recv_idx = {r: loc(p) for r, p in recv_pids.items()}
        self.send_idx = {r: loc(p) for r, p in send_pids.items()}
        self._fields = ["pos", "vel", "frc", "dv"] + (["omg", "trq", "dw"] if self.tangent else [])
        self.ghost_base = {r: st.acc[idx, :2].copy() for r, idx in self.recv_idx.items()}
        self.rebuilds += 1

    def _reverse_acc(self):
        """Dissipation booked on ghost rows (half of each pair across a cut) goes to its owner."""
        s = self.st
        sends = {r: np.ascontiguousarray(s.acc[idx, :2] - self.ghost_base[r]) for r, idx in self.recv_idx.items()}
        shapes = {r: (idx.shape[0], 2) for r, idx in self.send_idx.items()}
        got = self.c.exchange(sends, shapes)
        for r, buf in got.items():
            s.acc[self.send_idx[r], :2] += buf
        self.ghost_base = {r: s.acc[idx, :2].copy() for r, idx in self.recv_idx.items()}

    # -- per step --------------------------------------------------------------------------
    def _args(self):
        return kernel_args(self.st, self.sim.tables, self.fp, self.ip, self.sim.info)

    def _forward(self):
        s = self.st
        fields = [getattr(s, k) for k in self._fields]
        sends = {r: np.ascontiguousarray(np.hstack([a[idx] for a in fields])) for r, idx in self.send_idx.items()}
        shapes = {r: (idx.shape[0], 3 * len(fields)) for r, idx in self.recv_idx.items()}
        got = self.c.exchange(sends, shapes)
        for r, buf in got.items():
            idx = self.recv_idx[r]
            for q, a in enumerate(fields):
                a[idx] = buf[:, 3 * q: 3 * q + 3]

    def _body_reduce(self, v0, w0):
        """The bodies' force, torque and dissipation over all ranks' contacts, each an exactly
        rounded sum (math.fsum) of the contacts' terms, so that no order or cut changes a bit;
        then their closing half kick from it.  v0, w0: the bodies' velocities before the step
        (the kernel's opening kick added bdv, bdw to them; its closing kick, from this rank's
        contacts only, is replaced)."""
        s = self.st
        g = float(self.fp[K.FP_G]) if self.ip[K.IP_GRAVITY] != 0 else 0.0
        mine = []
        for b in range(self.nb):
            ks = slice(int(s.bstart[b]), int(s.bstart[b + 1]))
            cols = [-s.bf[ks], s.bdis[ks]]
            if self.tangent:
                cb = s.brad[b] - 0.5 * s.bovl[ks] * s.rad[s.bcand[ks]]  # the lever arm, as advance takes it
                cols.append(cb[:, None] * s.bt[ks, :3])
                if s.roll:  # rolling resistance: the rolling torques on the body (body_forces)
                    cols.append(s.bt[ks, 3:6])
            mine.append(np.concatenate(cols, axis=1))
        allp = self.c.allgather(mine)
        dt = float(self.fp[K.FP_DT])
        for b in range(self.nb):
            terms = np.concatenate([p[b] for p in allp])
            f = [math.fsum(terms[:, 0]), math.fsum(terms[:, 1]), math.fsum(np.append(terms[:, 2], -s.bmass[b] * g))]
            s.bfrc[b] = f
            self.bacc[b, 0] = self.bacc[b, 0] + math.fsum(terms[:, 3])
            self.bacc[b, 1] = self.bacc[b, 1] + math.fsum(terms[:, 4])
            h = 0.5 * dt * s.binvm[b]
            s.bvel[b] = (v0[b] + s.bdv[b]) + h * s.bfrc[b]
            if self.tangent:
                s.btrq[b] = [math.fsum(terms[:, 5 + d::3].ravel()) for d in range(3)]  # (lever arm terms, rolling terms)
                s.bomg[b] = (w0[b] + s.bdw[b]) + (0.5 * dt * s.binvI[b]) * s.btrq[b]

    def advance(self, nsteps: int) -> int:
        """As Simulation.advance, over the ranks; after it the driver state holds all grains."""
        if not self.sim.primed:
            self.sim.prime()
        if self._driver is not self.sim.state:
            self._start()
        # callers size their calls by wall time, which differs between ranks: take the largest
        # (each caller's request is bounded by the same simulated-time targets)
        nsteps = int(self.c.allreduce_max([float(nsteps)])[0])
        self._sync_params()
        self.ip[K.IP_FLAGS] = 1 | (2 if numba.get_num_threads() == 1 else 0)
        step = bound_advance(self._args())
        half_skin = 0.5 * float(self.fp[K.FP_SKIN])
        dt = float(self.fp[K.FP_DT])
        adaptive = float(self.fp[K.FP_DT_MAX]) > 0.0
        ndone = 0
        for _ in range(nsteps):
            if self.nb:
                v0 = self.st.bvel.copy()
                w0 = self.st.bomg.copy()
            done, status = step(1, 0)
            t0 = _time.perf_counter()
            if self.nb:
                self._body_reduce(v0, w0)
            self._forward()
            s = self.st
            d = _travel(s.disp2[: s.n], s.vel, dt) if s.n else 0.0
            for b in range(self.nb):
                d = max(d, float(np.linalg.norm(s.bpos[b] - s.bxref[b]) + 2.0 * np.linalg.norm(s.bvel[b]) * dt))
            # the adaptive time step looked at its closing speeds this step (every rank at the same
            # step, kernels.DT_EVERY): its target is the least over the ranks (-max of -target)
            looked = adaptive and int(self.ip[K.IP_SINCE_DT]) == 0
            flags = self.c.allreduce_max([float(status), d, -float(self.fp[K.FP_DT_NEXT]) if looked else -np.inf])
            self.comm_time += _time.perf_counter() - t0
            self.sim.step += 1
            ndone += 1
            if flags[0] != 0:
                self._fail(int(status))
            if flags[1] > half_skin:
                t0 = _time.perf_counter()
                self.migrate()
                self.comm_time += _time.perf_counter() - t0
                step = bound_advance(self._args())
            if looked:
                nd = float(K.dt_rule(dt, -float(flags[2]), float(self.fp[K.FP_DT_MAX])))
                if nd != dt:  # as the serial loop: the call ends after this step, the time rebased
                    self.sim.rebase_time()
                    self.sim.set_dt(nd)
                    self.fp[K.FP_DT] = nd
                    break
        self.sim.ip[K.IP_SINCE_DT] = self.ip[K.IP_SINCE_DT]
        self.gather()
        return ndone

    def _fail(self, status):
        """Every rank learns which rank's guard fired and raises the same error."""
        s = self.st
        i = int(self.sim.info[0])
        pid = int(s.pid[i]) if status != 0 and 0 <= i < s.n else -1
        reports = self.c.allgather((status, pid, float(self.sim.info[1])))
        for r, (st_, pid_, val) in enumerate(reports):
            if st_ != 0:
                self._driver = None  # the ranks' copies are dropped: scattered anew
                self.sim.raise_guard(st_, pid_, val, where=f", rank {r}")

    # -- migration ------------------------------------------------------------------------
    def migrate(self):
        self._reverse_acc()
        s = self.st
        names = self._moving
        own_idx = np.flatnonzero(s.own[: s.n] != 0)
        dest = self.dec.owner(s.pos[own_idx])
        T = pair_table(s, True)
        B = body_table(s)
        cols = {k: s.column(k) for k in names}
        sends = []
        for r in range(self.c.size):
            sel = own_idx[dest == r] if r != self.rank else own_idx[:0]
            if sel.shape[0] == 0:
                sends.append(None)
                continue
            pids = s.pid[sel]
            sends.append(dict(arrays={k: cols[k][sel] for k in names}, T=select(T, pids),
                              B=select_body(B, pids)))
        got = self.c.alltoall(sends)
        keep = own_idx[dest == self.rank]
        owned = [{k: cols[k][keep] for k in names}] + [m["arrays"] for m in got if m is not None]
        arrived = sum(m["arrays"]["pid"].shape[0] for m in got if m is not None)
        self.migrated += arrived
        own = {k: np.concatenate([p[k] for p in owned]) for k in names}
        o = np.argsort(own["pid"], kind="stable")
        own = {k: v[o] for k, v in own.items()}
        T = _concat([T] + [m["T"] for m in got if m is not None])
        B = _concat([B] + [m["B"] for m in got if m is not None])
        # ghosts for the neighbours, from the new owned set (ascending ids on both sides)
        nbrs = self.dec.neighbours(self.rank, self.halo)
        gsend = [None] * self.c.size
        send_pids = {}
        for r in nbrs:
            m = self.dec.near(own["pos"], r, self.halo)
            if np.any(m):
                send_pids[r] = own["pid"][m]
                gsend[r] = {k: v[m] for k, v in own.items()}
        ggot = self.c.alltoall(gsend)
        parts = [own]
        recv_pids = {}
        for r in range(self.c.size):
            if ggot[r] is not None:
                parts.append(ggot[r])
                recv_pids[r] = ggot[r]["pid"]
        bodies = {k: getattr(s, k).copy() for k in BODY_ARRAYS}
        self._install(parts, own["pid"].shape[0], bodies, T, B, recv_pids, send_pids,
                      s.pair_cap, s.cand_cap)

    # -- gather to the driver state ---------------------------------------------------------
    def gather(self):
        self._reverse_acc()
        s = self.st
        names = self._moving
        own_idx = np.flatnonzero(s.own[: s.n] != 0)
        mine = dict(arrays={k: s.column(k)[own_idx] for k in names}, T=pair_table(s, True), B=body_table(s))
        t0 = _time.perf_counter()
        allm = self.c.allgather(mine)
        self.comm_time += _time.perf_counter() - t0
        g = self.sim.state
        cat = {k: np.concatenate([m["arrays"][k] for m in allm]) for k in names}
        count = cat["pid"].shape[0]
        uniq = np.unique(cat["pid"]).shape[0]
        if count != self.N or uniq != self.N:
            raise StabilityError(
                f"MPI particle count check at t = {self.sim.time:.6g} s (step {self.sim.step}): the ranks hold "
                f"{count} grains ({uniq} distinct ids), the run has {self.N}. A grain was lost or duplicated in "
                f"migration: this is a cratersim bug; rerun on one rank and report it.")
        o = np.argsort(cat["pid"], kind="stable")
        for k in names:
            g.set_column(k, cat[k][o])
        g.own[:] = 1
        for k in ("bpos", "bvel", "bomg", "bfrc", "btrq", "bdv", "bdw", "bxref"):
            getattr(g, k)[...] = getattr(s, k)
        g.bacc[...] = self.bacc
        T = _concat([m["T"] for m in allm])
        B = _concat([m["B"] for m in allm])
        # the driver's lists, built as the ranks build theirs (the engine's cell axis, ids within
        # a cell); it keeps the ranks' list positions (xref, bxref), which a scatter builds at
        ipd = self.sim.ip.copy()
        ipd[K.IP_FLAGS] |= 1
        relist(g, self.sim.fp, ipd, T, B, self.sim, at_ref=True)
