"""The cost of parallel.reproducible on one process: the MPI engine's time loop (one step per
call, the rebuild decided in Python, ids sorted within cells, the projectile's sums exactly
rounded) against the serial kernel loop, on the peers' settled 25k bed (bench/bed_throughput.py),
with the resting projectile of its large-body path, alternating, medians of --repeat rounds.

    python bench/reproducible.py                  # 25k grains, this process's threads
    python bench/reproducible.py --tile 2         # 100k grains
    NUMBA_NUM_THREADS=1 python bench/reproducible.py
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def rate(step, n, steps):
    t = time.perf_counter()
    step.advance(steps)
    return n * steps / (time.perf_counter() - t)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tile", type=int, default=1)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    import numba
    from bed_throughput import DEFAULT_BED, build, read_lammps_data
    from cratersim.parallel.comm import SerialComm
    from cratersim.parallel.engine import Engine
    bed = read_lammps_data(DEFAULT_BED)
    fast = build(bed, args.tile, projectile=True)
    exact_sim = build(bed, args.tile, projectile=True)
    exact = Engine(exact_sim, SerialComm())
    n = fast.state.n
    fast.advance(50)
    exact.advance(50)  # the engine starts, its kernels load
    rf, re_ = [], []
    for r in range(args.repeat):
        rf.append(rate(fast, n, args.steps))
        re_.append(rate(exact, n, args.steps))
        print(f"round {r + 1}: serial {rf[-1]:.3e}, reproducible {re_[-1]:.3e} particle-steps/s", flush=True)
    mf, me = statistics.median(rf), statistics.median(re_)
    print(f"{n} grains, {numba.get_num_threads()} thread(s), {args.steps} steps a round: medians serial "
          f"{mf:.3e}, reproducible {me:.3e} particle-steps/s; reproducible / serial = {me / mf:.3f}")


if __name__ == "__main__":
    main()
