"""Start-up: seconds from `python` to the end of the first step of the peers' 25k bed, with an
empty kernel cache (cold: every kernel compiled, on two processes as cratersim/kernels/precompile.py
does) and with the cache that run left (warm), each in a fresh process.  Targets (issue #6):
cold at most 20 s, warm at most 2 s.

    python bench/startup.py                     # this tree, 2 rounds
    python bench/startup.py --serial            # also a cold compile on one process
    python bench/startup.py --trees /tmp/base . # two source trees alternating (git worktree add /tmp/base REV)

After the medians, each tree's last cold run: the kernels each of the two processes compiled,
in order, their seconds and when the process was done (CRATERSIM_PRECOMPILE_LOG: to balance
precompile.HELPER_KERNELS against MAIN_KERNELS).  Each cold run gets a new empty NUMBA_CACHE_DIR; the time includes importing numpy and numba
(about 1 s), reading the bed and priming it (list build and first forces).  Compiling is one
core's work per process: a loaded host stretches it, so compare trees alternating in one run.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

SNIPPET = """
import sys, time
t0 = time.perf_counter()
sys.path.insert(0, {bench!r})
from bed_throughput import DEFAULT_BED, build, read_lammps_data
sim = build(read_lammps_data(DEFAULT_BED), 1)  # builds, compiles (when cold) and primes
sim.advance(1)
"""


def _run(tree: Path, cache: Path, serial: bool, log: Path | None = None) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(tree))
    if serial:
        env["CRATERSIM_PRECOMPILE"] = "0"
    if log is not None:
        env["CRATERSIM_PRECOMPILE_LOG"] = str(log)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", SNIPPET.format(bench=str(tree / "bench"))], env=env, cwd=tree,
                       capture_output=True, text=True, timeout=900)
    if r.returncode != 0:
        raise SystemExit(f"bench/startup.py: the run in {tree} failed:\n{r.stderr[-2000:]}")
    return time.perf_counter() - t0


def _read_log(log: Path, t0: float) -> list:
    """precompile's CRATERSIM_PRECOMPILE_LOG lines as (role, kernel, seconds, end), the end in
    seconds from t0 (the run's start by time.time())."""
    if not log.exists():
        return []
    rows = []
    for line in log.read_text().splitlines():
        role, name, d, end = line.split()
        rows.append((role, name, float(d), float(end) - t0))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--serial", action="store_true", help="also a cold compile with CRATERSIM_PRECOMPILE=0")
    ap.add_argument("--trees", nargs="+", type=Path, default=[HERE.parent],
                    help="source trees (checkouts) to alternate; default: this one")
    args = ap.parse_args(argv)
    trees = [t.resolve() for t in args.trees]
    kinds = ["cold", "warm"] + (["serial cold"] if args.serial else [])
    res = {(t, k): [] for t in trees for k in kinds}
    logs = {}
    for r in range(args.rounds):
        for t in trees:
            with tempfile.TemporaryDirectory(prefix="cratersim-startup-") as tmp:
                cache = Path(tmp) / "cache"
                log = Path(tmp) / "compile.log"
                start = time.time()
                res[(t, "cold")].append(_run(t, cache, False, log))
                logs[t] = _read_log(log, start)
                res[(t, "warm")].append(_run(t, cache, False))
                if args.serial:
                    res[(t, "serial cold")].append(_run(t, Path(tmp) / "serial", True))
            print(f"round {r + 1} {t}: " + ", ".join(f"{k} {res[(t, k)][-1]:.1f} s" for k in kinds), flush=True)
    print(f"seconds to the end of the first step (25k bed), medians of {args.rounds} rounds "
          f"(targets: cold <= 20, warm <= 2)")
    for t in trees:
        print(f"  {str(t):40s} " + ", ".join(f"{k} {statistics.median(res[(t, k)]):.1f}" for k in kinds))
    for t in trees:
        if logs.get(t):
            print(f"  {t}, the last cold run: each kernel's compile (seconds) and its end (seconds from the start)")
            for role in ("helper", "main"):
                rows = [r for r in logs[t] if r[0] == role]
                print(f"    {role:6s} " + ", ".join(f"{k} {d:.1f}" for _, k, d, _e in rows)
                      + (f"; ends at {rows[-1][3]:.1f}" if rows else ""))
    if len(trees) == 2:
        a, b = trees
        print("  ratio (second / first): " + ", ".join(
            f"{k} {statistics.median(res[(b, k)]) / statistics.median(res[(a, k)]):.2f}" for k in kinds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
