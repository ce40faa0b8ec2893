"""Time `cratersim analyse` of one paper-sized run, figures and page included (issue 23: <= 15 s).

    python bench/analysis_speed.py [--snapshots 46] [--dir /tmp/cratersim_analysis_bench] [--keep]
                                   [--profile]

Writes a synthetic impact file of 384,160 grains (cratersim.analysis.synthetic, a 98 x 98 x 40
lattice, the paper's 20 cm-class bed of 1 mm grains; transient radius 4.95 cm) with --snapshots
snapshots over 45 ms (46: every 1 ms, as the issue asks of the paper's run), its grains stored
in random order (as a deposited bed's ids are: the lattice order would make the analysis' sorts
look cheaper than they are on a real run), then times

1. the command a user runs, ``cratersim analyse big.h5 -d out -q`` (a fresh process: Python
   start, imports, the analysis, the per-run summary with its figure data, summary.json, all
   figures and the reproduction page), the number the limit is about;
2. the same in this process, phase by phase (crater series, cross-section data, ejecta and
   Z-model, figures, page), with --profile also the top of a cProfile listing.

Prints the times, the size of the per-run summary (the issue: under about 3 MB) and whether
the 15 s limit holds.  Needs some 1.7 GB of disk for the file at 46 snapshots (the synthetic
writer holds positions and velocities of all snapshots in memory: about 1.7 GB of RAM too).
Do not run it while a long measured run shares the machine (its time would be wrong).

Measured (this 2-core VM, 46 snapshots, another session's pytest on one core):
  at 986250a (binned stack check v1, disc-image sections), before 0c66c4f and bbf4a72: 14.48 s
    (in-process: crater series 5.60 s, Z-model fit 2.39 s, figures 3.57 s);
  after: 10.88 s (crater series 3.90 s, Z-model fit 1.02 s, figures 3.30 s, cross-section
    data 0.16 s); per-run summary 0.81 MB.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

LIMIT_S = 15.0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--snapshots", type=int, default=46)
    ap.add_argument("--dir", default="/tmp/cratersim_analysis_bench")
    ap.add_argument("--keep", action="store_true", help="keep the synthetic file (reused next time)")
    ap.add_argument("--profile", action="store_true")
    a = ap.parse_args(argv)
    d = Path(a.dir)
    d.mkdir(parents=True, exist_ok=True)
    big = d / f"big_{a.snapshots}.h5"
    from cratersim.analysis import synthetic

    if not big.exists():
        t0 = time.perf_counter()
        truth = synthetic.write_synthetic_impact(big, n_side=98, nz=40, crater_radius=49.5,
                                                 n_snapshots=a.snapshots, t_end=0.045, shuffle=True)
        print(f"wrote {big} ({truth['n_grains']} grains, {a.snapshots} snapshots, "
              f"{big.stat().st_size / 1e6:.0f} MB) in {time.perf_counter() - t0:.1f} s")
    else:
        print(f"reusing {big} ({big.stat().st_size / 1e6:.0f} MB)")
    # warm the page cache the same way for both timings (a run just written is in it anyway)
    with open(big, "rb") as fh:
        while fh.read(1 << 24):
            pass

    out1 = d / "out_cli"
    shutil.rmtree(out1, ignore_errors=True)
    exe = shutil.which("cratersim")
    cmd = [exe, "analyse", str(big), "-d", str(out1), "-q"] if exe else \
        [sys.executable, "-m", "cratersim.cli", "analyse", str(big), "-d", str(out1), "-q"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    t_cli = time.perf_counter() - t0
    if r.returncode != 0:
        print(r.stdout, r.stderr)
        raise SystemExit(f"cratersim analyse failed with status {r.returncode}")
    js = out1 / f"{big.stem}.json"
    figs = sorted(p.name for p in out1.glob("*.png"))
    print(f"cratersim analyse (fresh process, figures and page): {t_cli:.2f} s "
          f"[limit {LIMIT_S:.0f} s: {'ok' if t_cli <= LIMIT_S else 'OVER'}]")
    print(f"  per-run summary {js.name}: {js.stat().st_size / 1e6:.2f} MB; {len(figs)} figures: {', '.join(figs)}")

    # phases, in this process
    import cProfile
    import pstats

    from cratersim.analysis import crater, figdata, report, zmodel

    timers = {}

    def timed(mod, name, key):
        f = getattr(mod, name)

        def w(*args, **kw):
            t = time.perf_counter()
            try:
                return f(*args, **kw)
            finally:
                timers[key] = timers.get(key, 0.0) + time.perf_counter() - t
        setattr(mod, name, w)
        return f

    orig = [(crater, "crater_timeseries", timed(crater, "crater_timeseries", "crater series")),
            (figdata, "cross_sections", timed(figdata, "cross_sections", "cross-section data")),
            (figdata, "zmodel_points", timed(figdata, "zmodel_points", "Z-model points")),
            (zmodel, "fit_zmodel", timed(zmodel, "fit_zmodel", "Z-model fit"))]
    from cratersim.analysis import page as _page
    from cratersim.analysis import plots as _plots
    orig += [(_plots, "make_figures", timed(_plots, "make_figures", "figures")),
             (_page, "write_page", timed(_page, "write_page", "page"))]
    out2 = d / "out_inproc"
    shutil.rmtree(out2, ignore_errors=True)
    prof = cProfile.Profile() if a.profile else None
    t0 = time.perf_counter()
    if prof:
        prof.enable()
    report.analyse_files([big], out2, plots=True)
    if prof:
        prof.disable()
    t_in = time.perf_counter() - t0
    for mod, name, f in orig:
        setattr(mod, name, f)
    print(f"in-process analyse_files: {t_in:.2f} s; " +
          ", ".join(f"{k} {v:.2f} s" for k, v in timers.items()) +
          f"; rest {t_in - sum(timers.values()):.2f} s")
    if prof:
        pstats.Stats(prof).sort_stats("cumulative").print_stats(30)
    if not a.keep:
        big.unlink()
    print(f"machine: {os.uname().nodename}, {os.cpu_count()} cores")
    return 0 if t_cli <= LIMIT_S else 1


if __name__ == "__main__":
    raise SystemExit(main())
