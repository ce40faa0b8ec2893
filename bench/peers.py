"""cratersim against LIGGGHTS on the peers' settled stiff bed, alternating, in one run.

LIGGGHTS is run with the peers' own script (../shared/peers/liggghts/run_bench.sh, case
lig_stiff: the 25,000-grain bed_stiff.restart, Hertz + tangential history, e 0.4, mu 0.5,
walls, g, dt = 0.2 Rayleigh time) on 1 and 2 MPI ranks; cratersim loads the same grains from
bed_stiff.data (same materials, epsilon, mu, walls, dt, skin 0.3 mm) on 1 and 2 threads.
Both are timed over the same number of steps, `--repeat` times alternately; medians and the
ratio are printed with each side's CPU use.  Skips cleanly when LIGGGHTS is not installed
(`apt-get install liggghts openmpi-bin`).

Caveat: the data file rounds positions to ~1e-8 m, the size of the static overlaps at
E = 9.4e10 Pa, so cratersim's copy of the bed has fewer real contacts than LIGGGHTS' restart
(both counts are printed): cost grows with contacts, so the ratio favours cratersim somewhat
until the bed is relaxed in cratersim first.

    python bench/peers.py [--steps 2000] [--repeat 2]
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PEERS = HERE.parent.parent / "shared" / "peers" / "liggghts"


def liggghts_rate(steps: int, np_: int) -> tuple[float, str]:
    env = dict(os.environ, CASES="lig_stiff", NPS=str(np_))
    r = subprocess.run(["bash", str(PEERS / "run_bench.sh"), str(steps)], capture_output=True, text=True,
                       env=env, timeout=900)
    m = re.search(r"liggghts bed .*particle_steps_per_s=([0-9.e+]+).*cpu_util=(\S+)", r.stdout)
    if not m:
        return float("nan"), r.stdout[-400:] + r.stderr[-400:]
    return float(m.group(1)), m.group(2)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args(argv)
    if shutil.which("liggghts") is None or not (PEERS / "run_bench.sh").exists():
        print("bench/peers.py: LIGGGHTS or the peers' scripts are not here (apt-get install liggghts "
              "openmpi-bin; ../shared/peers/liggghts): skipped")
        return 0
    import numba
    sys.path.insert(0, str(HERE))
    from bed_throughput import DEFAULT_BED, build, read_lammps_data
    bed = read_lammps_data(DEFAULT_BED)
    sim = build(bed, 1)
    sim.advance(20)
    n = sim.state.n
    res = {("cratersim", t): [] for t in (1, 2)}
    res.update({("liggghts", p): [] for p in (1, 2)})
    util = {}
    for _ in range(args.repeat):
        for k in (1, 2):
            numba.set_num_threads(k)
            t0 = time.perf_counter()
            sim.advance(args.steps)
            res[("cratersim", k)].append(n * args.steps / (time.perf_counter() - t0))
            rate, u = liggghts_rate(args.steps, k)
            res[("liggghts", k)].append(rate)
            util[k] = u
    med = {key: statistics.median(v) for key, v in res.items()}
    import resource
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"settled stiff bed, {n} grains, {args.steps} steps, medians of {args.repeat} alternating runs")
    print(f"{'':12s} {'1 core':>14s} {'2 cores':>14s}")
    print(f"{'cratersim':12s} {med[('cratersim', 1)]:14.3e} {med[('cratersim', 2)]:14.3e}   (numba threads)")
    print(f"{'LIGGGHTS':12s} {med[('liggghts', 1)]:14.3e} {med[('liggghts', 2)]:14.3e}   (MPI ranks; cpu_util {util})")
    print(f"{'ratio':12s} {med[('cratersim', 1)] / med[('liggghts', 1)]:14.2f} {med[('cratersim', 2)] / med[('liggghts', 2)]:14.2f}")
    print(f"cratersim contacts per grain {2 * sim.energies()['contacts'] / n:.2f} (LIGGGHTS' restart: about 4); "
          f"cratersim peak RSS {rss:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
