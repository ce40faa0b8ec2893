"""The time loop: owns the State and the kernel parameters, advances it, reports energies.

No physics here (that is in physics/ and kernels), no printing or files (observers do that).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from . import kernels as K
from .errors import StabilityError
from .precompile import run_advance
from .physics.contact import alpha_paper, damping_alpha, effective_modulus, shear_ratio, rayleigh_time, hertz_contact_time
from .state import State

WALL_NAMES = ("x-", "x+", "y-", "y+", "floor", "lid")


@dataclass
class Tables:
    """Per material pair and per material-wall coefficients, as the kernels take them."""
    names: list[str]
    E: np.ndarray
    nu: np.ndarray
    rho: np.ndarray
    est: np.ndarray
    ktr: np.ndarray
    alph: np.ndarray
    mu: np.ndarray
    estw: np.ndarray
    ktrw: np.ndarray
    alphw: np.ndarray
    muw: np.ndarray
    e_pair: np.ndarray
    e_wall: float
    damping: str
    cap: str = "elastic"  # contact.friction_cap
    kmu: np.ndarray | None = None   # mu as the kernels take it: -mu where the cap is on the total
    kmuw: np.ndarray | None = None  # normal force (kernels._hertz), mu where on the elastic part

    def __post_init__(self):
        sign = -1.0 if self.cap == "normal" else 1.0
        self.kmu = sign * self.mu
        self.kmuw = sign * self.muw


def build_tables(deck, names: list[str], E_override: dict | None = None) -> Tables:
    E_override = E_override or {}
    nm = len(names)
    mats = [deck.materials[n] for n in names]
    E = np.array([E_override.get(n, m.youngs_modulus) for n, m in zip(names, mats)])
    nu = np.array([m.poisson_ratio for m in mats])
    rho = np.array([m.density for m in mats])
    est = np.zeros((nm, nm)); ktr = np.zeros((nm, nm)); alph = np.zeros((nm, nm, 3)); mu = np.zeros((nm, nm))
    e_pair = np.zeros((nm, nm))
    model = deck.contact.damping
    for a in range(nm):
        for b in range(nm):
            e, m_ = deck.pair_coefficients(names[a], names[b])
            est[a, b] = effective_modulus(E[a], nu[a], E[b], nu[b])
            ktr[a, b] = shear_ratio(nu[a], nu[b])
            alph[a, b, 0] = damping_alpha(e, model)
            alph[a, b, 1] = alpha_paper(e)
            alph[a, b, 2] = alph[a, b, 1] * math.sqrt(ktr[a, b])  # as the kernels take it
            mu[a, b] = m_
            e_pair[a, b] = e
    w = deck.walls
    estw = np.zeros(nm); ktrw = np.zeros(nm); alphw = np.zeros((nm, 3)); muw = np.zeros(nm)
    for a in range(nm):
        if w.material is None:
            estw[a] = effective_modulus(E[a], nu[a], None, None)
            ktrw[a] = shear_ratio(nu[a])
        else:
            wm = deck.materials[w.material]
            Ew = E_override.get(w.material, wm.youngs_modulus)
            estw[a] = effective_modulus(E[a], nu[a], Ew, wm.poisson_ratio)
            ktrw[a] = shear_ratio(nu[a], wm.poisson_ratio)
        alphw[a, 0] = damping_alpha(w.restitution, model)
        alphw[a, 1] = alpha_paper(w.restitution)
        alphw[a, 2] = alphw[a, 1] * math.sqrt(ktrw[a])
        muw[a] = w.friction
    return Tables(names, E, nu, rho, est, ktr, alph, mu, estw, ktrw, alphw, muw, e_pair, w.restitution, model,
                  deck.contact.friction_cap)


@dataclass
class StepLimits:
    rayleigh: float
    hertz: float
    v_max: float
    dt: float
    limit: str  # which limit set dt
    safety: float


def time_step(deck, tables: Tables, grain_mat: int, rmin: float, v_max: float,
              body: tuple[float, float, int] | None = None) -> StepLimits:
    """dt = safety * min(t_Rayleigh, t_Hertz(v_max) / 5)  (docs/model.md sec. 6).

    t_Hertz is the elastic Hertz contact duration at the largest expected closing speed,
    for grain-grain and (with a body of radius rb, mass mb, material mb_mat) grain-body.
    Dividing it by 5 makes safety=0.2 resolve the fastest contact with at least 25 steps.
    """
    g = grain_mat
    tR = rayleigh_time(rmin, tables.rho[g], tables.E[g], tables.nu[g])
    m = 4.0 / 3.0 * math.pi * rmin ** 3 * tables.rho[g]
    tc = hertz_contact_time(m / 2, rmin / 2, tables.est[g, g], v_max)
    if body is not None:
        rb, mb, bm = body
        tcb = hertz_contact_time(m * mb / (m + mb), rmin * rb / (rmin + rb), tables.est[g, bm], v_max)
        tc = min(tc, tcb)
    s = deck.time.safety
    if deck.time.dt != "auto":
        return StepLimits(tR, tc, v_max, float(deck.time.dt), "deck (time.dt)", s)
    if tR <= tc / 5:
        return StepLimits(tR, tc, v_max, s * tR, "Rayleigh time", s)
    return StepLimits(tR, tc, v_max, s * tc / 5, f"Hertz contact time at {v_max:.3g} m/s", s)


def follows_flow(deck) -> bool:
    """Whether the deck's time step follows the flow (time.adaptive, with time.dt = "auto")."""
    return deck.time.dt == "auto" and bool(deck.time.adaptive)


def adaptive_limits(deck, tables: Tables, grain_mat: int, rmin: float,
                    body: tuple[float, float, int] | None = None) -> tuple[float, float, float, float]:
    """fp[13:17] of the adaptive time step (kernels.DT_*): the largest dt, safety x t_Rayleigh, and
    the prefactors P of dt = P v^(-1/5) = safety x t_Hertz(v) / 5 for grain-grain, grain-wall
    and (with a body (rb, mb, material)) grain-body contacts at closing speed v: time_step's
    rule, at the closing speed the kernel measures.  The walls' P: the grain against a wall of
    the walls' material (rigid without one), which time_step does not take (its speed is U)."""
    g = grain_mat
    s = deck.time.safety
    tR = rayleigh_time(rmin, tables.rho[g], tables.E[g], tables.nu[g])
    m = 4.0 / 3.0 * math.pi * rmin ** 3 * tables.rho[g]
    p_gg = s * hertz_contact_time(m / 2, rmin / 2, tables.est[g, g], 1.0) / 5.0
    p_gw = s * hertz_contact_time(m, rmin, tables.estw[g], 1.0) / 5.0
    p_gb = 0.0
    if body is not None:
        rb, mb, bm = body
        p_gb = s * hertz_contact_time(m * mb / (m + mb), rmin * rb / (rmin + rb), tables.est[g, bm], 1.0) / 5.0
    return s * tR, p_gg, p_gw, p_gb


#: kernel statuses that ask for larger arrays, and the State method that makes room
CAPACITY = {K.LIST_FULL: "grow_pairs", K.CAND_FULL: "grow_cands", K.CROSS_FULL: "grow_cross", K.WALL_FULL: "grow_walls"}


def dot(a, b) -> float:
    """a . b without BLAS (numpy's own loop): a BLAS thread pool left spinning after the call
    would take a core from the next step's numba threads (see cratersim/__init__.py)."""
    return float(np.einsum("i,i->", a, b))


def grow_for(s: State, status: int, need: int):
    """Enlarge what a LIST_FULL / CAND_FULL / CROSS_FULL / WALL_FULL status ran out of (need: ip[9])."""
    getattr(s, CAPACITY[status])(int(need))


def kernel_args(s: State, t: Tables, fp, ip, info) -> tuple:
    """The arguments of kernels.advance, in its order."""
    return (s.pos, s.vel, s.omg, s.frc, s.trq, s.rad, s.mass, s.invm, s.invI, s.mat, s.pid, s.own, s.xref,
            s.wnum, s.wslot, s.wgrain, s.whist, s.fdw, s.tdw, s.acc, s.ovl, s.disp2, s.dv, s.dw,
            s.nstart, s.nj, s.hist, s.trs, s.trk, s.xk, s.xr, s.xc, s.colf, s.colt, s.batg, s.bato, s.bent, s.bsum,
            s.cellid, s.cell_start, s.order, s.counts, s.tmp, s.itmp,
            s.bpos, s.bvel, s.bomg, s.bfrc, s.btrq, s.brad, s.bmass, s.binvm, s.binvI, s.bmat, s.bxref, s.bdv, s.bdw,
            s.bstart, s.bcand, s.bhist, s.bf, s.bt, s.bdis, s.bacc, s.bovl, s.bold_start, s.bold_cand,
            s.bold_hist, s.mark,
            t.est, t.ktr, t.alph, t.kmu, t.estw, t.ktrw, t.alphw, t.kmuw, fp, ip, info)


class Simulation:
    """Grains (+ large bodies) in a box, advanced by compiled kernels in chunks of steps."""

    def __init__(self, deck, tables: Tables, n: int, nb: int, cell_size: float, grid_top: float,
                 tangent: bool | None = None):
        self.deck = deck
        self.tables = tables
        if tangent is None:
            tangent = bool(np.any(tables.mu > 0) or (deck.walls.enabled and np.any(tables.muw > 0)))
        self.tangent = tangent
        L = deck.box.size
        nx = max(1, int(L[0] // cell_size))
        ny = max(1, int(L[1] // cell_size))
        nz = max(1, int(grid_top // cell_size))
        self.grid = (nx, ny, nz)
        self.state = State(n, nb, tangent, nx * ny * nz)
        self.fp = np.zeros(K.NFP)
        self.ip = np.zeros(K.NIP, np.int64)
        self.ip[10] = 1  # the cells' slowest axis (kernels.cell_axes; the list build chooses it)
        self.fp[1] = deck.gravity.g
        self.fp[3] = max(L[0] / nx, L[1] / ny, grid_top / nz)
        self.fp[3] = max(cell_size, self.fp[3])
        self.fp[4:7] = 0.0
        self.fp[7:10] = L
        self.fp[10] = deck.guard.max_overlap
        self.ip[0:3] = self.grid
        self.ip[3] = int(tangent)
        self.ip[4] = int(deck.gravity.g > 0)
        mask = 0
        if deck.walls.enabled:
            mask = 0b11111 | (0b100000 if deck.box.lid else 0)
        self.ip[5] = mask
        self.ip[8] = 1
        self.info = np.zeros(2)
        self.step = 0
        self.dt = 0.0
        self.skin_abs = 0.0
        self.work_modulus = 0.0  # elastic energy injected by modulus switches (a source)
        self.et_ref = None
        self.primed = False

    # -- parameters ------------------------------------------------------------------
    def set_dt(self, dt: float):
        self.dt = float(dt)
        self.fp[0] = self.dt

    def set_adaptive(self, limits: tuple[float, float, float, float] | None):
        """The adaptive time step (kernels.DT_*) with adaptive_limits' (safety t_R, P_gg, P_gw,
        P_gb), from the current dt on; None: dt stays as set_dt sets it."""
        self.fp[13:17] = limits if limits is not None else 0.0
        self.fp[17] = 0.0

    @property
    def adaptive(self) -> bool:
        return bool(self.fp[13] > 0.0)

    def set_skin(self, skin_abs: float, adaptive: bool | None = None):
        """The Verlet skin (m); adaptive (default: the deck's neighbour.adaptive): the list
        builds may shrink it to a sixth and grow it back (kernels.SKIN_*)."""
        if adaptive is None:
            adaptive = self.deck.neighbour.adaptive
        self.skin_abs = skin_abs
        self.fp[2] = skin_abs
        self.fp[12] = skin_abs if adaptive else 0.0
        self.ip[8] = 1  # lists (and wall slots) built for another skin: build them anew next step

    def set_tables(self, tables: Tables):
        self.tables = tables

    @property
    def time(self) -> float:
        return self.t0 + (self.step - self.step0) * self.dt

    t0 = 0.0
    step0 = 0

    def rebase_time(self):
        """Keep time exact across dt changes: t = t0 + (step - step0) dt."""
        self.t0 = self.time
        self.step0 = self.step

    # -- stepping --------------------------------------------------------------------
    def _args(self, s: State):
        return kernel_args(s, self.tables, self.fp, self.ip, self.info)

    def prime(self):
        """Build lists and compute the forces of the initial state (before the first kick)."""
        self.ip[8] = 1
        from .precompile import warm_start
        warm_start(self._args(self.state))  # a cold kernel cache compiles on two cores
        self._advance(0, resume=2)
        self.primed = True
        if self.et_ref is None:
            # the tangential springs' energy when the work accumulators started (at zero)
            _, et, etw, _, _, _ = self._elastic()
            self.et_ref = (et, etw)

    def _advance(self, nsteps: int, resume: int = 0) -> int:
        done_total = 0
        s = self.state
        self.ip[6] = (self.ip[6] & 1) | (2 if numba.get_num_threads() == 1 else 0)
        while True:
            done, st = run_advance(nsteps - done_total, resume, self._args(s))
            done_total += done
            self.step += done
            if st == K.OK:
                return done_total
            if st == K.DT_CHANGE:
                # the adaptive step changed dt after the step just done: fewer steps than asked,
                # so that the caller aims at its targets with the new dt
                self.rebase_time()
                self.set_dt(self.fp[17])
                return done_total
            if st in CAPACITY:
                grow_for(s, st, self.ip[9])
                resume = 2 if resume == 2 else 1
                self.ip[8] = 1
                continue
            self._raise_instability(st)

    def advance(self, nsteps: int) -> int:
        """Up to nsteps steps; returns the steps done: fewer where the adaptive time step
        changed dt (after that step: the time rebased, self.dt the new step)."""
        if not self.primed:
            self.prime()
        from .parallel.comm import world
        comm = world()
        if comm.size > 1:
            if self._engine is None:
                from .parallel.engine import Engine
                self._engine = Engine(self, comm)
            return self._engine.advance(nsteps)
        return self._advance(nsteps, 0)

    # Under MPI the state below is the driver copy: after every advance() it holds all grains,
    # gathered from the ranks (parallel/engine.py).  Assigning a new state drops the ranks'
    # copies, so that the next advance() takes its grains from it again.
    _engine = None

    @property
    def state(self) -> State:
        return self._state

    @state.setter
    def state(self, st: State):
        self._state = st
        self._engine = None

    def dt_advice(self) -> str:
        """What to change about the time step, for the deck as it sets dt."""
        if self.deck.time.dt == "auto":
            return (f"lower time.safety (now {self.deck.time.safety:g}; dt = {self.dt:.3g} s), "
                    f"e.g. to {self.deck.time.safety / 4:g}")
        return f"lower time.dt (set by hand to {self.dt:.3g} s), e.g. to {self.dt / 4:.3g} s, or use time.dt = \"auto\""

    def _raise_instability(self, st):
        s = self.state
        i = int(self.info[0])
        pid = int(s.pid[i]) if 0 <= i < s.n else -1
        self.raise_guard(st, pid, float(self.info[1]))

    def raise_guard(self, st, pid: int, value: float, where: str = ""):
        """The stability guard's message for a kernel status (pid -1: a large body)."""
        t = self.time
        if st == K.OVERLAP:
            raise StabilityError(
                f"stability guard at t = {t:.6g} s (step {self.step}{where}): overlap {value:.3g} of a radius "
                f"at grain id {pid} exceeds guard.max_overlap = {self.fp[10]:g}. Either the time step does not "
                f"resolve the contacts ({self.dt_advice()}), or the overlap is physical: the grains are too soft "
                f"for the loads (a heavy or fast projectile pressing grains into the bed): raise the Young's "
                f"modulus, lower projectile.velocity, or raise guard.max_overlap knowingly.")
        which = f"grain id {pid}" if pid >= 0 else "a large body"
        raise StabilityError(
            f"stability guard at t = {t:.6g} s (step {self.step}{where}): non-finite position or velocity of {which}. "
            f"The integration blew up: {self.dt_advice()}.")

    # -- diagnostics -----------------------------------------------------------------
    def energies(self) -> dict:
        s = self.state
        if not self.primed:
            self.prime()
        v2 = np.einsum("ij,ij->i", s.vel, s.vel)
        ke = 0.5 * dot(s.mass, v2)
        I = 1.0 / np.where(s.invI > 0, s.invI, np.inf)
        ker = 0.5 * dot(I, np.einsum("ij,ij->i", s.omg, s.omg)) if self.tangent else 0.0
        g = self.deck.gravity.g
        pe = g * dot(s.mass, s.pos[:, 2])
        if s.nb:
            ke += 0.5 * dot(s.bmass, np.einsum("ij,ij->i", s.bvel, s.bvel))
            bI = 1.0 / np.where(s.binvI > 0, s.binvI, np.inf)
            ker += 0.5 * dot(bI, np.einsum("ij,ij->i", s.bomg, s.bomg))
            pe += g * dot(s.bmass, s.bpos[:, 2])
        en, et, etw, cnt, cw, cb = self._elastic()
        et0, etw0 = self.et_ref
        dn = float(np.sum(s.acc[:, 0])) + (float(np.sum(s.bacc[:, 0])) if s.nb else 0.0)
        # tangential: work done on the springs and sliders minus what they store now
        wt = float(np.sum(s.acc[:, 1])) + (float(np.sum(s.bacc[:, 1])) if s.nb else 0.0)
        dtg = wt - (et - et0)
        dw = float(np.sum(s.acc[:, 2])) - (etw - etw0)
        et = et + etw
        total = ke + ker + pe + en + et + dn + dtg + dw - self.work_modulus
        return dict(t=self.time, kinetic=ke, rotational=ker, potential=pe, elastic_normal=en,
                    elastic_tangential=et, dissipated_normal=dn, dissipated_tangential=dtg,
                    dissipated_wall=dw, work_modulus=self.work_modulus, total=total,
                    contacts=cnt, wall_contacts=cw, body_contacts=cb)

    def _elastic(self):
        s, t = self.state, self.tables
        return K.elastic_energy(s.pos, s.rad, s.mat, s.nstart, s.nj, s.hist, s.wslot, s.whist,
                                t.est, t.ktr, t.estw, t.ktrw, self.fp, self.ip,
                                s.bpos, s.brad, s.bmat, s.bstart, s.bcand, s.bhist)

    def max_speed(self) -> float:
        s = self.state
        return float(np.sqrt(np.max(np.einsum("ij,ij->i", s.vel, s.vel)))) if s.n else 0.0

    def by_id(self, name: str) -> np.ndarray:
        """A grain array in particle-id order."""
        s = self.state
        a = getattr(s, name)
        out = np.empty_like(a)
        out[s.pid] = a
        return out

    def contacts_per_grain(self) -> np.ndarray:
        s = self.state
        c = np.zeros(s.n, np.int64)
        K.contacts_per_grain(s.pos, s.rad, s.nstart, s.nj, c)
        out = np.empty_like(c)
        out[s.pid] = c
        return out
