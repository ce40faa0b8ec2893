"""Two source trees of cratersim in one process, on the same settled bed: chunks of steps of the
one and the other, alternating (and which goes first alternating), and the median of the
paired ratios.  For differences of a few per cent on a shared, noisy host: ab_trees.py runs
each tree in processes of its own, minutes apart, and on a loaded host its rounds scattered by
+-15 %; here each pair of chunks runs within a second.  Each tree is imported under a name of
its own (cratersim_<hash of its path>: its kernels keep their own cache entries, by file).

    git worktree add /tmp/base <rev>                    # the baseline
    python bench/ab_inproc.py /tmp/base .               # 2 threads, the 25k bed
    python bench/ab_inproc.py /tmp/base . --threads 1
    python bench/ab_inproc.py /tmp/base . --tile 0.4    # the bed's lowest 10,000 grains
    python bench/ab_inproc.py . .                       # A/A: the method's own bias
    python bench/ab_inproc.py . . --rolling 0.2         # the cost of contact.rolling_friction = 0.2
    python bench/ab_inproc.py . . --surface-energy 0.1  # the cost of contact.surface_energy = 0.1 J/m^2

Run the A/A once beside an A/B: with two beds in memory the second built ran 0-4 % slower in
A/A runs on this host (2026-12-18), so a ratio within that of 1 is no difference.
"""
from __future__ import annotations

import argparse
import hashlib
import importlib.util
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bed_throughput import DEFAULT_BED, build, read_lammps_data  # noqa: E402


def load_tree(tree: Path, name: str):
    """The tree's cratersim package, imported as `name` (its modules import one another
    relatively, so they resolve within it)."""
    pkg = Path(tree).resolve() / "cratersim"
    spec = importlib.util.spec_from_file_location(name, pkg / "__init__.py", submodule_search_locations=[str(pkg)])
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def package_name(tree: Path, key: str, base: Path, new: Path) -> str:
    """cratersim_<hash of the tree's path>, with the key appended for an A/A run (one tree twice)."""
    tag = hashlib.sha1(str(Path(tree).resolve()).encode()).hexdigest()[:8]
    same = Path(base).resolve() == Path(new).resolve()
    return f"cratersim_{tag}" + (f"_{key}" if same else "")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("base", type=Path, help="the baseline tree")
    ap.add_argument("new", type=Path, help="the tree to compare")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--pairs", type=int, default=40, help="paired chunks")
    ap.add_argument("--chunk", type=int, default=100, help="steps per chunk at 25k grains (scaled by 25k / n)")
    ap.add_argument("--tile", type=float, default=1, help="as bed_throughput.py's (2: 100k grains, 0.4: 10k)")
    ap.add_argument("--bed", type=Path, default=DEFAULT_BED, help="LAMMPS data file of a settled bed")
    ap.add_argument("--rolling", type=float, default=None,
                    help="contact.rolling_friction of the new tree's bed (the base's keeps the default)")
    ap.add_argument("--surface-energy", type=float, default=None,
                    help="contact.surface_energy (J/m^2) of the new tree's bed (the base's keeps the default)")
    args = ap.parse_args(argv)
    if not args.bed.exists():
        print(f"no bed at {args.bed} (../shared/peers/ beside the checkout)", file=sys.stderr)
        return 2
    import numba
    numba.set_num_threads(args.threads)
    bed = read_lammps_data(args.bed)
    tile = int(args.tile) if args.tile >= 1 else args.tile
    # each tree under a name of its own that stays the same from run to run (numba's cache
    # entries, by file, name the module their types came from: a tree imported as the other's
    # name next time failed to load its cached kernels), both imported before any kernel is
    # compiled or loaded
    names = {key: package_name(tree, key, args.base, args.new) for key, tree in (("base", args.base), ("new", args.new))}
    for key, tree in (("base", args.base), ("new", args.new)):
        load_tree(tree, names[key])
    kw = {"new": {} if args.rolling is None else {"rolling": args.rolling}, "base": {}}
    if args.surface_energy is not None:
        kw["new"]["surface_energy"] = args.surface_energy
    sims = {key: build(bed, tile, package=names[key], **kw[key]) for key in ("base", "new")}
    for sim in sims.values():
        if args.threads == 1:
            sim.ip[6] |= 2  # the one-thread pair pass, as Simulation.advance sets it
        else:
            sim.ip[6] &= ~2
        sim.advance(60)  # compiles (or loads) and leaves the start behind
    n = sims["new"].state.n
    chunk = max(20, int(args.chunk * 25_000 / n))
    ratios, times = [], {"base": [], "new": []}
    for r in range(args.pairs):
        t = {}
        for key in (("base", "new") if r % 2 == 0 else ("new", "base")):
            t0 = time.perf_counter()
            sims[key].advance(chunk)
            t[key] = time.perf_counter() - t0
            times[key].append(t[key])
        ratios.append(t["base"] / t["new"])
    q1, q3 = np.quantile(ratios, [0.25, 0.75])
    print(f"{n} grains, {args.threads} thread(s), {args.pairs} paired chunks of {chunk} steps")
    for key, tree in (("base", args.base), ("new", args.new)):
        print(f"  {key} {str(tree):30s} {n * chunk / statistics.median(times[key]):.3g} particle-steps/s (median chunk)")
    print(f"  new / base speed: median {statistics.median(ratios):.3f} of the paired ratios (quartiles {q1:.3f}, "
          f"{q3:.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
