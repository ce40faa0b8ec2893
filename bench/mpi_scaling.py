"""MPI scaling on a 100k-grain settled bed: particle-steps per second for 1 rank x 1 thread,
1 rank x 2 threads and 2 ranks x 1 thread, the share of wall time spent communicating, and
the communication volume per step per rank; then the rank counts at which the paper's
384,000-grain impact and a 10-million-grain run would finish in a day, from the measured
per-rank rate.

The bed is the peers' settled stiff bed (bench/bed_throughput.py), tiled 2 x 2 (100,000
grains, 8 x 8 cm).  Each configuration runs `--repeat` times, alternating, medians printed.

    python bench/mpi_scaling.py                  # needs pip install -e '.[mpi]'
    python bench/mpi_scaling.py --tile 1 --steps 200 --repeat 1   # a quick look (25k)
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

PAPER_N = 384_000


def worker(args):
    from cratersim.parallel import stepper
    from cratersim.parallel.comm import world
    import numpy as np
    from bed_throughput import build, read_lammps_data
    comm = world()
    bed = read_lammps_data(args.bed)
    sim = build(bed, args.tile)
    step = stepper(sim)  # an Engine under mpiexec, as the stages advance a run
    step.advance(args.warm)  # the engine starts (scatter) and kernels load
    eng = step if step is not sim else None
    c0 = eng.comm_time if eng else 0.0
    t = time.perf_counter()
    step.advance(args.steps)
    wall = time.perf_counter() - t
    comm_t = (eng.comm_time - c0) if eng else 0.0
    out = dict(n=sim.state.n, steps=args.steps, wall=wall, rate=sim.state.n * args.steps / wall,
               comm_share=comm_t / wall, ranks=comm.size)
    if eng:
        nf = len(eng._fields) * 3 * 8
        sent = sum(len(v) for v in eng.send_idx.values())
        per = comm.allgather(dict(ghosts=eng.st.n - eng.nown, sent=sent, bytes_step=sent * nf))
        out["ghosts_per_rank"] = float(np.mean([p["ghosts"] for p in per]))
        out["bytes_per_step_per_rank"] = float(np.mean([p["bytes_step"] for p in per]))
    if comm.rank == 0:
        print("RESULT " + json.dumps(out), flush=True)


def run_config(args, ranks, threads):
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    cmd = [sys.executable, __file__, "--worker", "--tile", str(args.tile), "--steps", str(args.steps),
           "--warm", str(args.warm), "--bed", args.bed]
    if ranks > 1:
        mpiexec = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or "mpiexec"
        cmd = [mpiexec, "-n", str(ranks)] + cmd
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=3600)
    for ln in r.stdout.splitlines():
        if ln.startswith("RESULT "):
            return json.loads(ln[7:])
    raise SystemExit(f"{cmd} failed:\n{r.stdout}\n{r.stderr}")


def main(argv=None):
    from bed_throughput import DEFAULT_BED
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bed", default=str(DEFAULT_BED))
    ap.add_argument("--tile", type=int, default=2)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--warm", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--paper-psteps", type=float, default=1.74e11,
                    help="particle-steps of the paper's impact at the default dt (cratersim verify: "
                         "verify.json, paper_cost)")
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args)
    configs = [("1 rank x 1 thread", 1, 1), ("1 rank x 2 threads", 1, 2), ("2 ranks x 1 thread", 2, 1)]
    res = {c[0]: [] for c in configs}
    for _ in range(args.repeat):
        for name, ranks, threads in configs:
            res[name].append(run_config(args, ranks, threads))
    base = statistics.median(r["rate"] for r in res[configs[0][0]])
    n = res[configs[0][0]][0]["n"]
    print(f"{n} grains, {args.steps} steps, median of {args.repeat} (alternating runs)")
    print(f"{'configuration':22s} {'p-steps/s':>10s} {'vs 1x1':>7s} {'comm share':>10s} {'ghosts/rank':>11s} "
          f"{'kB sent/step/rank':>17s}")
    for name, _, _ in configs:
        rows = res[name]
        rate = statistics.median(r["rate"] for r in rows)
        cs = statistics.median(r["comm_share"] for r in rows)
        g = rows[0].get("ghosts_per_rank", 0)
        b = rows[0].get("bytes_per_step_per_rank", 0) / 1e3
        print(f"{name:22s} {rate:10.3g} {rate / base:7.2f} {cs:10.1%} {g:11.0f} {b:17.1f}")
    two = res["2 ranks x 1 thread"]
    r_rank = statistics.median(r["rate"] for r in two) / 2
    eff = r_rank / base
    print(f"\nper-rank rate at 2 ranks: {r_rank:.3g} p-steps/s ({eff:.0%} of one rank alone)")
    day = 86400.0
    for label, N in (("paper, 384,000 grains", PAPER_N), ("10 million grains", 10_000_000)):
        psteps = args.paper_psteps * N / PAPER_N  # same grains, same simulated time, a wider bed
        ranks = psteps / (day * r_rank)
        print(f"{label}: {psteps:.3g} particle-steps -> {max(1, int(ranks + 0.999))} ranks x 1 thread for one "
              f"day at the measured per-rank rate ({ranks:.2f} rank-days)")


if __name__ == "__main__":
    main()
