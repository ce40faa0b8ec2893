"""Structure-of-arrays state of grains, large bodies and their contact lists (no physics, no MPI)."""
from __future__ import annotations

import numpy as np

#: arrays that define the state exactly (saved in checkpoints, in their current order)
GRAIN_ARRAYS = ("pos", "vel", "omg", "frc", "trq", "rad", "mass", "invm", "invI", "mat", "pid",
                "xref", "acc", "dv", "dw")
BODY_ARRAYS = ("bpos", "bvel", "bomg", "bfrc", "btrq", "brad", "bmass", "binvm", "binvI", "bmat",
               "bxref", "bacc", "bid", "bdv", "bdw")


def hist_width(roll: bool, coh: bool) -> int:
    """A contact history's columns: the tangential spring (3), the rolling spring's rotation (3,
    roll), the JKR flag (1, coh: the last)."""
    return 3 + (3 if roll else 0) + (1 if coh else 0)


def hist_kind(width: int) -> tuple[bool, bool]:
    """(roll, coh) of a history width hist_width gives (3, 4, 6 or 7)."""
    return width >= 6, width in (4, 7)


def copy_history(dst: np.ndarray, src: np.ndarray):
    """Rows of a history of one width into one of another (the columns both have: the tangential
    spring, the rolling spring, the JKR flag; the others zero)."""
    dr, dc = hist_kind(dst.shape[-1])
    sr, sc = hist_kind(src.shape[-1])
    dst[...] = 0.0
    dst[..., :3] = src[..., :3]
    if dr and sr:
        dst[..., 3:6] = src[..., 3:6]
    if dc and sc:
        dst[..., -1] = src[..., -1]


def batch_buffers(n: int) -> dict:
    """Shapes and types of the pair pass's batch buffers for n grains (one set per row block,
    kernels.nblocks for this process's thread pool): gathered fields, results, entries, the
    open row's sums."""
    import numba
    from .kernels import BATCH, BST, NGF, NOF, nblocks
    nbk = int(nblocks(n, numba.config.NUMBA_NUM_THREADS))
    return {"batg": ((nbk, NGF * BST), np.float64), "bato": ((nbk, NOF * BST), np.float64),
            "bent": ((nbk, 3, BATCH), np.int32), "bsum": ((nbk, 16), np.float64)}  # 9 sums, the max overlap, cycle stamps, the balance (kernels.pair_forces, _balance): 2 cache lines


def batch_bytes(n: int) -> int:
    """Bytes of the batch buffers for n grains: fixed, not per grain (at most 16 blocks)."""
    return sum(int(np.prod(shape)) * np.dtype(dt).itemsize for shape, dt in batch_buffers(n).values())


class State:
    """All arrays the kernels touch.  Capacities grow on demand (lists), never inside a kernel."""

    def __init__(self, n: int, nb: int, tangent: bool, ncell: int, pair_cap: int | None = None,
                 cand_cap: int = 256, wall_cap: int | None = None, roll: bool = False, coh: bool = False):
        self.n, self.nb, self.tangent = n, nb, tangent
        # rolling resistance (with friction only): every contact history has 3 more columns, the
        # rolling spring's rotation (kernels.FRICTION_ROLLING); JKR adhesion (coh) one more, last:
        # the contact's flag (kernels.FRICTION_COHESION); hw: the history's width
        self.roll = bool(roll and tangent)
        self.coh = bool(coh and tangent)
        self.hw = hist_width(self.roll, self.coh)
        f = np.float64
        self.pos = np.zeros((n, 3), f)
        self.vel = np.zeros((n, 3), f)
        self.omg = np.zeros((n, 3), f)
        self.frc = np.zeros((n, 3), f)
        self.trq = np.zeros((n, 3), f)
        self.rad = np.zeros(n, f)
        self.mass = np.zeros(n, f)
        self.invm = np.zeros(n, f)
        self.invI = np.zeros(n, f)
        self.mat = np.zeros(n, np.int32)
        self.pid = np.arange(n, dtype=np.int64)
        self.own = np.ones(n, np.int32)  # 0: a ghost copy of another MPI rank's grain
        self.xref = np.zeros((n, 3), f)
        self.acc = np.zeros((n, 3), f)  # dissipated energy: normal, tangential, wall
        # wall contacts: the grains within reach of a wall at the last list build have a slot
        # (wslot[i], -1: none; wgrain[s] = the grain of slot s; wnum[0] slots in use), which
        # holds their wall history and the wall force less its elastic normal part and its
        # torque (energy bookkeeping); only these grains are visited by the wall pass
        self.wslot = np.full(n, -1, np.int32)
        self.wnum = np.zeros(1, np.int64)
        self._alloc_walls(wall_cap if wall_cap is not None else max(64, n // 8))
        self.ovl = np.zeros(n, f)
        self.disp2 = np.full(n, np.inf)
        self.dv = np.zeros((n, 3), f)  # the last half kick: v_full ~ v_half + dv (dashpots, energy)
        self.dw = np.zeros((n if tangent else 1, 3), f)
        # per-grain index arrays are int32 (n < 2^31, as the pair list's, see _alloc_pairs)
        # cells
        self.cellid = np.zeros(n, np.int32)
        self.cell_start = np.zeros(ncell + 1, np.int64)
        self.order = np.zeros(n, np.int32)
        self.counts = np.zeros(n, np.int32)
        # column sums of the pair pass (the reactions on j of the rows before it), set anew in
        # every pair pass: colf is also the list build's scratch (tmp, permutes)
        self.colf = np.zeros((n, 3), f)
        self.tmp = self.colf
        self.colt = np.zeros((n if tangent else 1, 3), f)
        # scratch of the integer permutes (ids are int64): the first n words of the same buffer
        # (the list build uses tmp and itmp one after the other, never at once)
        self.itmp = self.colf.reshape(-1).view(np.int64)[:n]
        self.mark = np.full(n, -1, np.int32)
        # the pair pass's batch buffers, one set per row block (kernels.pair_forces): a fixed
        # 102 kB a block, 2 to 16 blocks
        for k, (shape, dtype) in batch_buffers(n).items():
            setattr(self, k, np.zeros(shape, dtype))
        # pair list
        self.nstart = np.zeros(n + 1, np.int32)
        self.trs = np.zeros(n + 1, np.int32)
        self._alloc_pairs(pair_cap if pair_cap is not None else max(16, 5 * n))
        self._alloc_cross(max(64, n // 8))  # grows on demand (CROSS_FULL)
        # bodies
        self.bpos = np.zeros((nb, 3), f)
        self.bvel = np.zeros((nb, 3), f)
        self.bomg = np.zeros((nb, 3), f)
        self.bfrc = np.zeros((nb, 3), f)
        self.btrq = np.zeros((nb, 3), f)
        self.brad = np.zeros(nb, f)
        self.bmass = np.zeros(nb, f)
        self.binvm = np.zeros(nb, f)
        self.binvI = np.zeros(nb, f)
        self.bmat = np.zeros(nb, np.int64)
        self.bxref = np.zeros((nb, 3), f)
        self.bdv = np.zeros((nb, 3), f)
        self.bdw = np.zeros((nb, 3), f)
        self.bacc = np.zeros((nb, 2), f)
        self.bid = np.arange(nb, dtype=np.int64)
        self.bstart = np.zeros(nb + 1, np.int64)
        self.bold_start = np.zeros(nb + 1, np.int64)
        self._alloc_cands(cand_cap if nb else 1)

    def _alloc_pairs(self, cap: int):
        if cap >= 2 ** 31 or self.n >= 2 ** 31:
            from .errors import DeckError
            raise DeckError(f"{self.n} grains need a pair list of {cap} entries: more than the 2^31 that "
                            f"cratersim's int32 pair indices hold (also under MPI: the driver state holds "
                            f"every grain); fewer grains, or a smaller neighbour.skin")
        t = self.tangent
        self.pair_cap = cap
        # pair-sized index arrays are int32 (a list of up to 2^31 pairs): 12 bytes a pair less
        self.nj = np.zeros(cap, np.int32)
        self.trk = np.zeros(cap, np.int32)  # the list build's scratch (kernels.rebuild)
        self.hist = np.zeros((cap if t else 1, self.hw))

    def _alloc_walls(self, cap: int):
        t = self.tangent
        self.wall_cap = cap
        self.wgrain = np.zeros(cap, np.int32)
        self.whist = np.zeros((cap if t else 1, 6, self.hw))
        self.fdw = np.zeros((cap, 3))
        self.tdw = np.zeros((cap if t else 1, 3))

    def grow_walls(self, need: int):
        """Enlarge the wall slots, keeping those in use (the rebuild that asked transfers them)."""
        nw = int(self.wnum[0])
        keep = {k: getattr(self, k)[:nw].copy() for k in ("wgrain", "whist")}
        self._alloc_walls(int(need * 1.3) + 64)
        for k, v in keep.items():
            if getattr(self, k).shape[0] >= v.shape[0]:
                getattr(self, k)[: v.shape[0]] = v

    def wall_history(self) -> np.ndarray:
        """The wall history per grain, n x 6 walls x hw (zero for grains without a slot): a copy,
        for migration between MPI ranks."""
        out = np.zeros((self.n, 6, self.hw))
        nw = int(self.wnum[0])
        if self.tangent and nw:
            out[self.wgrain[:nw]] = self.whist[:nw]
        return out

    def set_wall_history(self, a: np.ndarray):
        """Slots for the grains with a nonzero wall history in a (n x 6 x 3, or x hw).  Only the
        next list build (which makes a slot for every grain within reach of a wall and carries
        these histories over) makes the state complete: call it before any force pass.  A
        history of another width (a bed without rolling resistance) fills the columns both have."""
        a = np.asarray(a)
        a = a.reshape(self.n, 6, a.size // (6 * self.n) if self.n else self.hw)
        g = np.flatnonzero(np.any(a != 0.0, axis=(1, 2))) if self.tangent else np.zeros(0, np.int64)
        if g.shape[0] > self.wall_cap:
            self._alloc_walls(int(g.shape[0] * 1.3) + 64)
        self.wslot[:] = -1
        self.wslot[g] = np.arange(g.shape[0], dtype=np.int32)
        self.wgrain[: g.shape[0]] = g
        if self.tangent:
            copy_history(self.whist[: g.shape[0]], a[g])
        self.wnum[0] = g.shape[0]

    def column(self, k: str) -> np.ndarray:
        """A per-grain array by name; "whist" is the wall history as a dense copy (wall_history)."""
        return self.wall_history() if k == "whist" else getattr(self, k)

    def set_column(self, k: str, v: np.ndarray):
        if k == "whist":
            self.set_wall_history(v)
        else:
            getattr(self, k)[...] = v

    def _alloc_cross(self, cap: int):
        # the threaded pair pass's cross pairs (kernels.pair_forces): their slots, pair and row
        self.cross_cap = cap
        self.xc = np.zeros((cap, 21 if self.coh else (20 if self.roll else 14)))  # kernels.NOF, NOF_ROLL, NOF_BASE
        self.xk = np.zeros(cap, np.int32)
        self.xr = np.zeros(cap, np.int32)

    def grow_cross(self, need: int):
        """Enlarge the cross-pair slots (rebuilt with the lists: nothing to keep)."""
        self._alloc_cross(int(need * 1.3) + 64)

    def grow_pairs(self, need: int):
        """Enlarge the pair arrays, keeping the live list (history included)."""
        npair = int(self.nstart[self.n])
        keep = {k: getattr(self, k)[:npair].copy() for k in ("nj", "hist")}
        self._alloc_pairs(int(need * 1.3) + 64)
        for k, v in keep.items():
            if getattr(self, k).shape[0] >= v.shape[0]:
                getattr(self, k)[: v.shape[0]] = v

    def _alloc_cands(self, cap: int):
        t = self.tangent
        self.cand_cap = cap
        self.bcand = np.zeros(cap, np.int32)
        self.bold_cand = np.zeros(cap, np.int32)
        self.bf = np.zeros((cap, 3))
        self.bdis = np.zeros((cap, 2))
        self.bovl = np.zeros(cap)
        self.bhist = np.zeros((cap if t else 1, self.hw))
        self.bold_hist = np.zeros((cap if t else 1, self.hw))
        self.bt = np.zeros((cap if t else 1, self.hw))  # n x g, and the rolling torque (roll)

    def grow_cands(self, need: int):
        ncand = int(self.bstart[self.nb]) if self.nb else 0
        keep = {k: getattr(self, k)[:ncand].copy() for k in ("bcand", "bhist")}
        self._alloc_cands(int(need * 1.5) + 64)
        for k, v in keep.items():
            if getattr(self, k).shape[0] >= v.shape[0]:
                getattr(self, k)[: v.shape[0]] = v

    def fill_cross_slots(self):
        """The threaded pair pass's cross slots for the current list (as a list build makes them)."""
        from .kernels import _cross_slots
        while (need := _cross_slots(self.nstart, self.nj, self.n, self.bsum, self.trs, self.xk,
                                    self.xr)) > self.cross_cap:
            self.grow_cross(int(need))

    def fixed_bytes(self) -> int:
        """Bytes of the pair pass's batch buffers: a fixed amount (at most 16 blocks), not per grain."""
        return batch_bytes(self.n)

    def bytes(self) -> int:
        """Bytes held by the state's arrays (an array shared under two names counted once)."""
        seen, total = set(), 0
        for v in vars(self).values():
            if isinstance(v, np.ndarray):
                b = v if v.base is None else v.base
                if id(b) not in seen:
                    seen.add(id(b))
                    total += b.nbytes
        return total


# ---- the kernel ABI: what the compiled loop takes, and how a State makes room ----------------

def capacity_statuses() -> dict:
    """Kernel statuses that ask for larger arrays, and the State method that makes room."""
    from . import kernels as K
    return {K.LIST_FULL: "grow_pairs", K.CAND_FULL: "grow_cands", K.CROSS_FULL: "grow_cross",
            K.WALL_FULL: "grow_walls"}


def grow_for(s: "State", status: int, need: int):
    """Enlarge what a LIST_FULL / CAND_FULL / CROSS_FULL / WALL_FULL status ran out of (need: ip[9])."""
    getattr(s, capacity_statuses()[status])(int(need))


def kernel_args(s: "State", t, fp, ip, info) -> tuple:
    """The arguments of kernels.advance, in its order (t: the material tables, physics.tables)."""
    return (s.pos, s.vel, s.omg, s.frc, s.trq, s.rad, s.mass, s.invm, s.invI, s.mat, s.pid, s.own, s.xref,
            s.wnum, s.wslot, s.wgrain, s.whist, s.fdw, s.tdw, s.acc, s.ovl, s.disp2, s.dv, s.dw,
            s.nstart, s.nj, s.hist, s.trs, s.trk, s.xk, s.xr, s.xc, s.colf, s.colt, s.batg, s.bato, s.bent, s.bsum,
            s.cellid, s.cell_start, s.order, s.counts, s.tmp, s.itmp,
            s.bpos, s.bvel, s.bomg, s.bfrc, s.btrq, s.brad, s.bmass, s.binvm, s.binvI, s.bmat, s.bxref, s.bdv, s.bdw,
            s.bstart, s.bcand, s.bhist, s.bf, s.bt, s.bdis, s.bacc, s.bovl, s.bold_start, s.bold_cand,
            s.bold_hist, s.mark,
            t.est, t.ktr, t.alph, t.mu, t.estw, t.ktrw, t.alphw, t.muw, fp, ip, info)
