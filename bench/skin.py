"""The Verlet skin's trade-off, measured: the peers' settled 25k bed (relaxed first, as in
peers.py) and, with --impact, the peers' 300 m/s impact, each built at several values of
neighbour.skin (fractions of the grain radius) and timed in alternating chunks on 1 and 2
threads, with the listed pairs and the list builds counted.  A smaller skin lists fewer pairs
(the pair pass walks them all) and rebuilds more often (a build costs several steps).

    python bench/skin.py                        # skins 0.3, 0.1, 0.05 on the settled bed
    python bench/skin.py --skins 0.3,0.15 --impact
    python bench/skin.py --skins 0.3,0.3a --impact   # "a": neighbour.adaptive on (else off)

Measured 2026-12-18, 12:00 (bed, 2 x 300 steps x 6 rounds after 16,000 relaxing steps):
listed pairs 98,866 / 78,919 / 71,668 at 0.3 / 0.1 / 0.05; rates 1.037 and 1.054 times 0.3's on
one thread, 1.035 and 1.100 on two (0 or 1 list builds in 1,800 steps at any skin).  The bed
built first here is the baseline (0.3); in ab_inproc.py's A/A runs the second bed built ran
0-4 % slower, so these ratios may be low by that much.  The impact's first 2,000 steps
(`--impact --skins 0.3,0.15,0.6 --rounds 4 --chunk 250`, 12:05): 0.15 ran 0.874 / 0.903 times
0.3's (1 / 2 threads; 187 against 103 list builds in its first 1,000 steps), 0.6 ran 0.891 /
1.024 (54 builds).  So 0.3 (the peers' skin, and the default) suits the impact, a third of it
the settled bed: hence neighbour.adaptive (kernels.SKIN_*, from 3c9ac28).  Measured with it,
12:40 (`--skins 0.3,0.3a` and `0.3a,0.3`, both orders): the bed (its skin down to 0.05 R, listed
pairs 71,674 against 98,866) 1.029 and 1/0.965 on one thread, 1.061 and 1/0.959 on two; the
impact (`--impact --rounds 4 --chunk 250`: the skin stays 0.3 R, the same 103 / 81 builds)
0.971 and 1/1.009, 0.999 and 1/1.041: no difference beyond the method's bias.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numba

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bed_throughput import DEFAULT_BED, build, read_lammps_data  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--skins", default="0.3,0.1,0.05", help="neighbour.skin values, the first is the baseline")
    ap.add_argument("--relax", type=int, default=16000, help="untimed steps of each bed first (as peers.py)")
    ap.add_argument("--chunk", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--impact", action="store_true", help="the peers' 300 m/s impact instead (from the data file)")
    args = ap.parse_args(argv)
    skins = args.skins.split(",")  # "a" at the end: adaptive
    bed = read_lammps_data(DEFAULT_BED)
    sims = {}
    for sk in skins:
        value, adaptive = float(sk.rstrip("a")), sk.endswith("a")
        if args.impact:
            from peers import build_impact
            sim = build_impact(bed, 300.0, skin=value, adaptive=adaptive)
            sim.advance(10)
        else:
            sim = build(bed, 1, friction_cap="normal", skin=value, adaptive=adaptive)
            sim.advance(args.relax)
        sims[sk] = sim
        print(f"skin {sk}: listed pairs {sim.state.nstart[sim.state.n]}, skin now {sim.fp[2] / 1e-3:.3g} R", flush=True)
    base = skins[0]
    for thr in (1, 2):
        numba.set_num_threads(thr)
        rates = {k: [] for k in sims}
        builds = {k: sims[k].ip[7] for k in sims}
        for r in range(args.rounds):
            for k in (skins if r % 2 == 0 else skins[::-1]):
                s = sims[k]
                t = time.perf_counter()
                s.advance(args.chunk)
                rates[k].append(s.state.n * args.chunk / (time.perf_counter() - t))
        med = {k: statistics.median(v) for k, v in rates.items()}
        for k in skins:
            print(f"{thr} thread(s), skin {k}: {med[k]:.3e} particle-steps/s, {med[k] / med[base]:.3f} x skin {base}'s, "
                  f"{sims[k].ip[7] - builds[k]} list builds in {args.rounds * args.chunk} steps", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
