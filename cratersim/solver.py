"""The serial time loop: owns the State and the kernel parameters, advances it, reports energies.

No physics here (that is in physics/ and kernels), no printing or files (observers do that),
no MPI (a stage wraps a Simulation in parallel.engine.Engine under mpiexec: parallel.stepper).
"""
from __future__ import annotations

import numba
import numpy as np

from . import kernels as K
from .errors import StabilityError
from .physics.tables import Tables, build_tables, material_names
from .kernels.precompile import run_advance
from .state import State, capacity_statuses, grow_for, kernel_args

WALL_NAMES = ("x-", "x+", "y-", "y+", "floor", "lid")


def dot(a, b) -> float:
    """a . b without BLAS (numpy's own loop): a BLAS thread pool left spinning after the call
    would take a core from the next step's numba threads (see cratersim/__init__.py)."""
    return float(np.einsum("i,i->", a, b))


def friction_code(tangent: bool, cap: str, roll: bool = False, coh: bool = False) -> int:
    """The kernels' friction code (kernels.FRICTION_*) for friction on or off, contact.friction_cap,
    rolling resistance (the FRICTION_ROLLING bit: 3 more history columns) and JKR adhesion (the
    FRICTION_COHESION bit: one more, the flag)."""
    if not tangent:
        return K.FRICTION_OFF
    code = K.FRICTION_CAP_TOTAL if cap == "normal" else K.FRICTION_CAP_ELASTIC
    return code | (K.FRICTION_ROLLING if roll else 0) | (K.FRICTION_COHESION if coh else 0)


def rolling(deck, tables: Tables) -> bool:
    """Whether any contact has rolling resistance (a mu_r > 0 in the tables)."""
    return bool(np.any(tables.alph[:, :, K.ALPHA_ROLLING] > 0)
                or (deck.walls.enabled and np.any(tables.alphw[:, K.ALPHA_ROLLING] > 0)))


def cohesion(deck, tables: Tables) -> bool:
    """Whether any contact has JKR adhesion (a surface energy gamma > 0 in the tables)."""
    return bool(np.any(tables.alph[:, :, K.ALPHA_GAMMA] > 0)
                or (deck.walls.enabled and np.any(tables.alphw[:, K.ALPHA_GAMMA] > 0)))


def wall_mask(deck) -> int:
    """ip[IP_WALLS]: the enabled walls' bits (floor, sides, lid), less the sides of the periodic axes,
    and those axes' bits (kernels.PERIODIC_X, PERIODIC_Y; box.periodic)."""
    mask = 0
    if deck.walls.enabled:
        mask = 0b11111 | (0b100000 if deck.box.lid else 0)
    for a in deck.box.periodic:
        ax = "xy".index(a)
        mask &= ~(0b11 << (2 * ax))
        mask |= K.PERIODIC_X << ax
    return mask


class Simulation:
    """Grains (+ large bodies) in a box, advanced by compiled kernels in chunks of steps."""

    def __init__(self, deck, tables: Tables, n: int, nb: int, cell_size: float, grid_top: float,
                 tangent: bool | None = None):
        self.deck = deck
        self.tables = tables
        roll = rolling(deck, tables)
        coh = cohesion(deck, tables)
        if tangent is None:
            tangent = bool(np.any(tables.mu > 0) or (deck.walls.enabled and np.any(tables.muw > 0)) or roll)
        # JKR adhesion needs the histories (its flag): the tangential springs come with it
        tangent = tangent or coh
        roll = roll and tangent
        self.tangent = tangent
        L = deck.box.size
        nx = max(1, int(L[0] // cell_size))
        ny = max(1, int(L[1] // cell_size))
        nz = max(1, int(grid_top // cell_size))
        self.grid = (nx, ny, nz)
        for a in deck.box.periodic:
            k = "xy".index(a)
            if self.grid[k] < 2:
                from .errors import DeckError
                raise DeckError(
                    f"box.periodic = {list(deck.box.periodic)}: box.size[{k}] = {L[k]:g} m holds {self.grid[k]} cell of "
                    f"the neighbour list ({cell_size:.4g} m: 2 r_max + skin of these grains); a periodic side needs "
                    f"two, so that a grain meets one image of another. Enlarge box.size[{k}] or drop {a!r}.")
        self.state = State(n, nb, tangent, nx * ny * nz, roll=roll, coh=coh)
        self.fp = np.zeros(K.NFP)
        self.ip = np.zeros(K.NIP, np.int64)
        self.ip[K.IP_SLOW_AXIS] = 1  # the cells' slowest axis (kernels.cell_axes; the list build chooses it)
        self.fp[K.FP_G] = deck.gravity.g
        self.fp[K.FP_CELL] = max(L[0] / nx, L[1] / ny, grid_top / nz)
        self.fp[K.FP_CELL] = max(cell_size, self.fp[K.FP_CELL])
        self.fp[K.FP_ORIGIN:K.FP_ORIGIN + 3] = 0.0
        self.fp[K.FP_LX:K.FP_LZ + 1] = L
        self.fp[K.FP_MAX_OVERLAP] = deck.guard.max_overlap
        self.ip[K.IP_NX:K.IP_NZ + 1] = self.grid
        self.ip[K.IP_FRICTION] = friction_code(tangent, tables.cap, roll, coh)
        self.ip[K.IP_GRAVITY] = int(deck.gravity.g > 0)
        self.ip[K.IP_WALLS] = wall_mask(deck)
        self.ip[K.IP_REBUILD] = 1
        self.info = np.zeros(2)
        self.step = 0
        self.dt = 0.0
        self.skin_abs = 0.0
        self.work_modulus = 0.0  # elastic energy injected by modulus switches (a source)
        self.et_ref = None
        self.primed = False

    @classmethod
    def from_checkpoint(cls, data, deck, tables: Tables | None = None) -> "Simulation":
        """The Simulation a checkpoint's or bed's /state holds (io.files.read_state's data): its
        state, kernel parameters and clock as saved.  tables: the deck's, where the caller has
        them (built here for the modulus the state was saved at otherwise)."""
        if tables is None or data.E_override:
            tables = build_tables(deck, material_names(deck), data.E_override)
        sim = cls.__new__(cls)
        sim.deck = deck
        sim.tables = tables
        sim.E_override = data.E_override
        sim.tangent = data.tangent
        sim.fp = data.fp
        sim.ip = data.ip
        sim.ip[K.IP_FRICTION] = friction_code(sim.tangent, tables.cap, data.state.roll, data.state.coh)  # the deck's cap
        sim.grid = tuple(int(x) for x in data.ip[K.IP_NX:K.IP_NZ + 1])
        sim.info = np.zeros(2)
        sim.state = data.state
        sim.step = data.step
        sim.step0 = data.step0
        sim.t0 = data.t0
        sim.dt = data.dt
        sim.skin_abs = data.skin
        sim.work_modulus = data.work_modulus
        sim.et_ref = data.et_ref
        sim.primed = True
        return sim

    # -- parameters ------------------------------------------------------------------
    def set_dt(self, dt: float):
        self.dt = float(dt)
        self.fp[K.FP_DT] = self.dt

    def set_adaptive(self, limits: tuple[float, float, float, float] | None):
        """The adaptive time step (kernels.DT_*) with adaptive_limits' (safety t_R, P_gg, P_gw,
        P_gb), from the current dt on; None: dt stays as set_dt sets it."""
        self.fp[K.FP_DT_MAX:K.FP_P_BODY + 1] = limits if limits is not None else 0.0
        self.fp[K.FP_DT_NEXT] = 0.0

    @property
    def adaptive(self) -> bool:
        return bool(self.fp[K.FP_DT_MAX] > 0.0)

    def set_skin(self, skin_abs: float, adaptive: bool | None = None):
        """The Verlet skin (m); adaptive (default: the deck's neighbour.adaptive): the list
        builds may shrink it to a sixth and grow it back (kernels.SKIN_*)."""
        if adaptive is None:
            adaptive = self.deck.neighbour.adaptive
        self.skin_abs = skin_abs
        self.fp[K.FP_SKIN] = skin_abs
        self.fp[K.FP_SKIN_DECK] = skin_abs if adaptive else 0.0
        self.ip[K.IP_REBUILD] = 1  # lists (and wall slots) built for another skin: build them anew next step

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
        self.ip[K.IP_REBUILD] = 1
        from .kernels.precompile import warm_start
        warm_start(self._args(self.state))  # a cold kernel cache compiles on two cores
        self._advance(0, resume=2)
        self.primed = True
        if self.et_ref is None:
            # the tangential springs' energy when the work accumulators started (at zero)
            _, et, etw, _, _, _, ea, eaw = self._elastic()
            # with JKR adhesion also the adhesive energy stored at that time (pairs and bodies, walls)
            self.et_ref = (et, etw, ea, eaw) if self.state.coh else (et, etw)

    def _advance(self, nsteps: int, resume: int = 0) -> int:
        done_total = 0
        s = self.state
        self.ip[K.IP_FLAGS] = (self.ip[K.IP_FLAGS] & 1) | (2 if numba.get_num_threads() == 1 else 0)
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
                self.set_dt(self.fp[K.FP_DT_NEXT])
                return done_total
            if st in capacity_statuses():
                grow_for(s, st, self.ip[K.IP_NEED])
                resume = 2 if resume == 2 else 1
                self.ip[K.IP_REBUILD] = 1
                continue
            self._raise_instability(st)

    def advance(self, nsteps: int) -> int:
        """Up to nsteps steps; returns the steps done: fewer where the adaptive time step
        changed dt (after that step: the time rebased, self.dt the new step)."""
        if not self.primed:
            self.prime()
        return self._advance(nsteps, 0)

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
        en, et, etw, cnt, cw, cb, ea, eaw = self._elastic()
        et0, etw0 = self.et_ref[0], self.et_ref[1]
        dn = float(np.sum(s.acc[:, 0])) + (float(np.sum(s.bacc[:, 0])) if s.nb else 0.0)
        # tangential: work done on the springs and sliders minus what they store now
        wt = float(np.sum(s.acc[:, 1])) + (float(np.sum(s.bacc[:, 1])) if s.nb else 0.0)
        dtg = wt - (et - et0)
        dw = float(np.sum(s.acc[:, 2])) - (etw - etw0)
        if s.coh:
            # JKR adhesion: the normal (wall) accumulators hold the work of the force's adhesive
            # part too (kernels.contact._jkr): less the adhesive energy it stores now, the rest
            # is dissipated (the hysteresis: a contact's adhesive energy at its snap-off)
            ea0, eaw0 = self.et_ref[2:4] if len(self.et_ref) >= 4 else (0.0, 0.0)
            dn -= ea - ea0
            dw -= eaw - eaw0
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
                                s.bpos, s.brad, s.bmat, s.bstart, s.bcand, s.bhist, t.alph, t.alphw)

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
        K.contacts_per_grain(s.pos, s.rad, s.nstart, s.nj, c, self.fp, self.ip)
        out = np.empty_like(c)
        out[s.pid] = c
        return out
