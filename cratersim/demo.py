"""`cratersim demo`: deposit + impact + analyse on the small built-in scene (cratersim/decks)."""
from __future__ import annotations

import time
from pathlib import Path

from .deck import read_toml, to_toml
from .stages.check import load_runnable
from .errors import OutputExistsError

DECKS = Path(__file__).parent / "decks"


def run_demo(outdir: Path, console, force=False):
    from .parallel.comm import is_writer, world
    writer = is_writer()  # under mpiexec: rank 0 checks and writes files, all ranks simulate
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    bed, run = outdir / "bed.h5", outdir / "run.h5"
    for p in (bed, run):
        if writer and p.exists() and not force:
            raise OutputExistsError(f"{p} exists: not overwriting it (pass --force, or --outdir elsewhere)")
    t0 = time.perf_counter()
    from .stages.deposit import run_deposit
    deck, text = load_runnable(DECKS / "bed_small.toml")
    console.print(f"[1/3] deposit {DECKS / 'bed_small.toml'} -> {bed}")
    run_deposit(deck, text, bed, console, force=True)
    t1 = time.perf_counter()
    data = read_toml(DECKS / "impact_small.toml")
    data["impact"]["bed"] = str(bed.resolve())
    imp = outdir / "impact.toml"
    if writer:
        imp.write_text("# written by cratersim demo from cratersim/decks/impact_small.toml\n" + to_toml(data))
    world().barrier()  # the deck (and the bed file) are written before any rank reads them
    from .stages.impact import run_impact
    deck, text = load_runnable(imp)
    console.print(f"[2/3] impact {imp} -> {run}")
    run_impact(deck, text, run, console, force=True)
    t2 = time.perf_counter()
    from .analysis.report import analyse_files, print_summary
    console.print(f"[3/3] analyse {run} -> {outdir / 'analysis'}")
    if not writer:
        return {}
    summary = analyse_files([str(run)], str(outdir / "analysis"), plots=True)
    if not console.quiet:
        print_summary(summary, console.rc)
    t3 = time.perf_counter()
    console.print(f"demo done in {t3 - t0:.0f} s (deposit {t1 - t0:.0f} s, impact {t2 - t1:.0f} s, "
                  f"analysis {t3 - t2:.1f} s)")
    console.print(f"files in {outdir}/ (ParaView: {run.with_suffix('.xdmf')})")
    return dict(deposit=t1 - t0, impact=t2 - t1, analyse=t3 - t2, summary=summary)
