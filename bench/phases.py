"""Where a step's time goes: each kernel of the step timed alone on the peers' settled 25k bed,
on 1 and 2 threads (best of 5 x 20 calls, 3 x 3 with --tile; the kernels run with dt = 0, so the state does not
move).  The pair pass does the walls too (pairs+walls; walls = the difference to the pass with the walls masked
off) and, on 2 threads, the pairs across its row blocks.  A step = the whole velocity-Verlet step through Simulation.advance, in chunks of
20 steps.

    python bench/phases.py            # the 25k bed
    python bench/phases.py --tile 8   # 8 x 8 copies side by side: 1.6 million grains
    python bench/phases.py --blocks   # also the row blocks of the threaded pair pass, timed one by one

--blocks: the pair pass in its threaded form (row blocks) on 1 and on 2 threads, 200 calls each;
each block stamps its start and end with the CPU's cycle counter (kernels.pair_forces, bsum
columns 10 and 11), calibrated here against the clock.  A block that runs slower beside the
other than alone shares something with it (cache, memory, the host's cores); blocks that
differ in length leave a thread waiting; the rest of a call (start, end, the serial copy of the
cross pairs' histories) is the call less its longest thread.
"""
import sys, time
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parent))
import numba
from bed_throughput import DEFAULT_BED, build, read_lammps_data
from cratersim import kernels as K
from cratersim.kernels import precompile
import argparse
ap = argparse.ArgumentParser()
ap.add_argument("--tile", type=int, default=1, help="tile the bed t x t (8: 1.6M grains)")
ap.add_argument("--blocks", action="store_true",
                help="also the threaded pair pass block by block (each block's start and end by the cycle counter)")
ARGS = ap.parse_args()
TILE = ARGS.tile
STEPS = 20 if TILE == 1 else 2
CALLS, BEST = (20, 5) if TILE == 1 else (3, 3)
sim = build(read_lammps_data(DEFAULT_BED), TILE)
sim.advance(50)
s, t, fp, ip = sim.state, sim.tables, sim.fp, sim.ip
pair_forces = precompile.bound_kernel("pair_forces", sim._args(s))  # its cross-pair and wall kernels bound
integrate = precompile.python_kernel("integrate")  # (a copy with a Python wrapper: the kernel has none)
for thr in (1, 2):
    numba.set_num_threads(thr)
    ip[6] = 2 if thr == 1 else 0
    direct = thr == 1
    g = fp[1]
    one = int(fp[11]) - 1  # the grains' one material (set by the list build), or -1
    def pairs(walls=True):
        # the pair pass does each row block's wall contacts too: timed with (ip[5], the wall
        # mask) and without them; walls = the difference
        mask = ip[5]
        if not walls:
            ip[5] = 0
        pair_forces(s.pos, s.vel, s.omg, s.dv, s.dw, s.frc, s.trq, s.rad, s.mass, s.mat, s.own, s.nstart, s.nj,
                    s.hist, s.trs, s.xk, s.xr, s.xc, s.colf, s.colt, s.batg, s.bato, s.bent, s.bsum, s.acc, s.ovl, t.est,
                    t.ktr, t.alph, t.mu, 0.0, 1, g, False, direct, one, s.wnum, s.wgrain, s.whist, s.fdw, s.tdw, fp,
                    ip, t.estw, t.ktrw, t.alphw, t.muw)
        ip[5] = mask
    def pairs_only():
        pairs(False)
    def kd():
        integrate(K.KICK_DRIFT, s.pos, s.vel, s.omg, s.dv, s.dw, s.frc, s.trq, s.invm, s.invI, s.xref, 0.0, True,
                    True, s.wslot, s.fdw, s.tdw, s.acc, s.disp2, fp, ip)
    def kk():
        integrate(K.KICK, s.pos, s.vel, s.omg, s.dv, s.dw, s.frc, s.trq, s.invm, s.invI, s.xref, 0.0, True,
                    True, s.wslot, s.fdw, s.tdw, s.acc, s.disp2, fp, ip)
    def whole():
        sim._advance(STEPS)  # a chunk of steps, as runs make them (the closing kick fuses with the next step)
    res = {}
    for name, f in (("pairs", pairs_only), ("pairs+walls", pairs), ("kick_drift", kd), ("kick", kk), ("step", whole)):
        f()
        best = 1e9
        for _ in range(BEST):
            t0 = time.perf_counter()
            for _ in range(CALLS):
                f()
            best = min(best, (time.perf_counter() - t0) / CALLS)
        res[name] = best * 1e3 / (STEPS if name == "step" else 1)
    res["walls"] = res["pairs+walls"] - res["pairs"]
    print(f"{thr} thread(s), {s.n} grains: " + ", ".join(f"{k} {v:.2f} ms" for k, v in res.items()))


def _block_profile():
    import numpy as np
    @numba.njit
    def busy(n):  # cycles over n square roots (the counter is calibrated on a busy core: on this
        c0 = K._cycles()  # VM it ticked 7 % slower across a sleep than across work)
        x = 0.0
        for i in range(n):
            x += np.sqrt(float(i))
        return K._cycles() - c0, x
    busy(10)
    t0 = time.perf_counter()
    cyc = busy(100_000_000)[0]
    hz = cyc / (time.perf_counter() - t0)
    if hz <= 0:
        print("--blocks: this CPU has no cycle counter that numba reads")
        return
    ip[6] = 0  # the threaded form, on any number of threads
    g = fp[1]
    one = int(fp[11]) - 1
    nb = s.bsum.shape[0]  # the state's row blocks (kernels.nblocks)
    print(f"pair pass by row block ({nb} blocks, cycle counter {hz / 1e9:.2f} GHz), medians of 200 calls:")
    for thr in (1, 2):
        numba.set_num_threads(thr)
        dur = np.zeros((200, nb))
        wall = np.zeros(200)
        starts = np.zeros((200, nb))
        for r in range(201):
            a = time.perf_counter()
            pair_forces(s.pos, s.vel, s.omg, s.dv, s.dw, s.frc, s.trq, s.rad, s.mass, s.mat, s.own, s.nstart, s.nj,
                        s.hist, s.trs, s.xk, s.xr, s.xc, s.colf, s.colt, s.batg, s.bato, s.bent, s.bsum, s.acc, s.ovl,
                        t.est, t.ktr, t.alph, t.mu, 0.0, 1, g, False, False, one, s.wnum, s.wgrain, s.whist,
                        s.fdw, s.tdw, fp, ip, t.estw, t.ktrw, t.alphw, t.muw)
            if r == 0:
                continue  # the first call wakes the threads
            wall[r - 1] = time.perf_counter() - a
            dur[r - 1] = (s.bsum[:, 11] - s.bsum[:, 10]) / hz
            starts[r - 1] = (s.bsum[:, 10] - s.bsum[:, 10].min()) / hz
        md = np.median(dur, 0) * 1e3
        print(f"  {thr} thread(s): call {np.median(wall) * 1e3:.3f} ms; blocks {np.round(md, 3)} ms "
              f"(sum {md.sum():.3f}); starts {np.round(np.median(starts, 0) * 1e3, 3)} ms")


if ARGS.blocks:
    _block_profile()
