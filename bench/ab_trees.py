"""Two source trees of cratersim against each other on the peers' settled 25k bed: whole
velocity-Verlet steps, each tree in processes of its own (its own kernel cache), alternating,
so that a loaded host slows both alike.  Prints each tree's rate per round (best and median of
8 chunks of 200 steps after 100 untimed ones; --impact: 8 x 250 after 10) and the ratio of the medians.

    git worktree add /tmp/base <rev>            # the baseline
    python bench/ab_trees.py /tmp/base .        # baseline first, then this checkout
    python bench/ab_trees.py /tmp/base . --threads 1 --rounds 5
    python bench/ab_trees.py /tmp/base . --tile 2   # 2 x 2 copies of the bed: 100k grains
    python bench/ab_trees.py /tmp/base . --impact   # the peers' impact: list builds every ~24 steps

Each tree's kernels compile into <tree>/.numba_cache_ab on its first run (a cold compile: the
first round's first process of a tree takes a minute more).
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
BED = HERE.parent.parent / "shared" / "peers" / "liggghts" / "beds" / "bed_stiff.data"

CHILD = r"""
import sys, time
tree, thr, bed, tile, impact = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4]), sys.argv[5] == "1"
sys.path.insert(0, tree); sys.path.insert(0, tree + "/bench")
import numba
from bed_throughput import build, read_lammps_data
numba.set_num_threads(thr)
if impact:  # the peers' impact (peers.py --impact): its first 2000 steps, list builds every ~24
    import peers
    sim = peers.build_impact(read_lammps_data(bed))
    sim.advance(10)
    chunk = 250
else:
    sim = build(read_lammps_data(bed), tile)
    sim.advance(100)
    chunk = 200
t = []
for _ in range(8):
    t0 = time.perf_counter(); sim.advance(chunk); t.append(time.perf_counter() - t0)
t.sort()
print(sim.state.n * chunk / t[0], sim.state.n * chunk / t[len(t) // 2])
"""


def rate(tree: Path, threads: int, bed: Path, tile: int, impact: bool = False) -> tuple[float, float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tree / ".numba_cache_ab"), PYTHONPATH=str(tree))
    r = subprocess.run([sys.executable, "-c", CHILD, str(tree), str(threads), str(bed), str(tile),
                        "1" if impact else "0"], env=env,
                       capture_output=True, text=True, timeout=1800)
    if r.returncode != 0:
        raise SystemExit(f"{tree}: the run failed:\n{r.stderr[-2000:]}")
    best, med = (float(x) for x in r.stdout.split()[-2:])
    return best, med


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", type=Path, help="the baseline tree")
    ap.add_argument("new", type=Path, help="the tree to compare")
    ap.add_argument("--threads", default="1,2", help="thread counts, comma separated")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--bed", type=Path, default=BED, help="LAMMPS data file of a settled bed")
    ap.add_argument("--tile", type=int, default=1, help="tile the bed t x t (2: 100k grains)")
    ap.add_argument("--impact", action="store_true",
                    help="the peers' 100 m/s impact into the 25k bed (its first 2000 steps) instead of the bed")
    a = ap.parse_args(argv)
    if not a.bed.exists():
        print(f"no bed file {a.bed}", file=sys.stderr)
        return 2
    trees = {"base": a.base.resolve(), "new": a.new.resolve()}
    for k, t in trees.items():
        if not ((t / "cratersim" / "kernels.py").exists() or (t / "cratersim" / "kernels").is_dir()):
            print(f"{k}: {t} is not a cratersim tree", file=sys.stderr)
            return 2
    threads = [int(x) for x in a.threads.split(",")]
    med = {(k, th): [] for k in trees for th in threads}
    for rnd in range(a.rounds):
        for th in threads:
            for k, t in trees.items():
                best, m = rate(t, th, a.bed, a.tile, a.impact)
                med[(k, th)].append(m)
                print(f"round {rnd + 1} {th} thread(s) {k:4s}: {best:.3e} best, {m:.3e} median particle-steps/s",
                      flush=True)
    for th in threads:
        b = statistics.median(med[("base", th)])
        n = statistics.median(med[("new", th)])
        print(f"{th} thread(s): new / base = {n / b:.2f} (medians {n:.3e} / {b:.3e})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
