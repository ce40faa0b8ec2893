"""cratersim command line (typer).  Thin: each command imports its stage only when it runs,
so `cratersim --help` compiles no kernel and imports neither numpy nor h5py."""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import List, Optional

import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  pretty_exceptions_enable=False,
                  help="DEM simulation of impacts into granular beds (Wada, Senshu & Matsui): "
                       "deposit a bed, fire a projectile, analyse the crater and ejecta.")

SET_HELP = "override a deck key, e.g. --set contact.friction=0.3 (repeatable)"


def _setup(threads: Optional[int], quiet: bool):
    from .errors import CratersimError
    from .parallel.comm import launched_size, rank, set_default_threads, world
    if threads is not None:
        if threads < 1:
            _fail(f"--threads {threads}: must be >= 1", 2)
        os.environ["NUMBA_NUM_THREADS"] = str(threads)
    else:
        set_default_threads()
    from .console import Console
    if launched_size() > 1:
        try:
            world()  # MPI starts on every rank at once, so that a failing rank can abort the others
        except CratersimError as exc:
            _fail(str(exc), exc.exit_code)
    return Console(quiet=quiet, rank=rank())


def _fail(msg: str, code: int):
    """Print the message and exit with code; under mpiexec, abort the whole job (MPI_Abort)."""
    from .console import Console
    from .parallel.comm import launched_size, rank, world
    if launched_size() > 1:
        import time
        try:
            comm = world()
        except Exception:  # no mpi4py: nothing to abort
            comm = None
        r = rank()
        if r != 0 and comm is not None and comm.mpi:
            time.sleep(2.0)  # when rank 0 fails too, its abort ends the job first: one message
            msg = f"[rank {r}] {msg}"
        Console().error(msg)
        sys.stdout.flush()
        sys.stderr.flush()
        if comm is not None and comm.mpi:
            time.sleep(0.5)  # let mpiexec forward the message before the abort tears the job down
            comm.abort(code)
        os._exit(code)
    Console().error(msg)
    raise typer.Exit(code)


def run_guarded(fn):
    """Run fn, turning user errors into a message and an exit status, never a traceback."""
    from .errors import CratersimError
    try:
        return fn()
    except CratersimError as exc:
        _fail(str(exc), exc.exit_code)
    except KeyboardInterrupt:
        _fail("interrupted", 130)
    except typer.Exit:
        raise
    except Exception as exc:  # a bug, not a user error: say so briefly
        if os.environ.get("CRATERSIM_DEBUG"):
            raise
        _fail(f"internal error: {type(exc).__name__}: {exc} (this is a cratersim bug; "
              f"CRATERSIM_DEBUG=1 shows the traceback)", 1)


def _load(deck_path: Path, sets: List[str]):
    from .stages.check import load_runnable
    return load_runnable(deck_path, sets)


@app.command()
def check(deck: Path = typer.Argument(..., help="deck file (TOML)"),
          set_: List[str] = typer.Option([], "--set", help=SET_HELP),
          measure: Optional[bool] = typer.Option(
              None, "--measure/--no-measure",
              help="time a piece of the deck's scene now even if a run recorded a rate / never "
                   "(default: only without a recorded rate)"),
          json_: bool = typer.Option(False, "--json", help="print the plan as one JSON object, nothing else"),
          threads: Optional[int] = typer.Option(None, "--threads", help="predict for this many numba threads "
                                                                      "(default: all cores)"),
          quiet: bool = typer.Option(False, "--quiet", "-q", help="print only errors")):
    """Validate a deck; print the resolved deck and what it implies (time scales, dt, memory,
    wall time at a rate of this machine, and where that rate came from)."""
    con = _setup(threads, quiet or json_)

    def go():
        from .checkdeck import report
        d, text = _load(deck, set_)
        report(d, text, con, measure=measure, as_json=json_)
    run_guarded(go)


@app.command()
def deposit(deck: Path = typer.Argument(..., help="bed deck (TOML)"),
            output: Path = typer.Option(Path("bed.h5"), "--output", "-o", help="bed file to write"),
            set_: List[str] = typer.Option([], "--set", help=SET_HELP),
            force: bool = typer.Option(False, "--force", help="overwrite an existing output"),
            until: Optional[float] = typer.Option(None, "--until", help="stop at this simulated time (s), checkpointed"),
            threads: Optional[int] = typer.Option(None, "--threads", help="numba threads (default: all cores)"),
            quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress, no tables")):
    """Place grains, let them fall and settle into a bed; write OUTPUT (and OUTPUT.ckpt while running)."""
    con = _setup(threads, quiet)

    def go():
        d, text = _load(deck, set_)
        from .stages.deposit import run_deposit
        run_deposit(d, text, output, con, force=force, until=until)
    run_guarded(go)


@app.command()
def impact(deck: Path = typer.Argument(..., help="impact deck (TOML) naming a bed file in [impact].bed"),
           output: Path = typer.Option(Path("run.h5"), "--output", "-o", help="output file to write"),
           set_: List[str] = typer.Option([], "--set", help=SET_HELP),
           force: bool = typer.Option(False, "--force", help="overwrite an existing output"),
           until: Optional[float] = typer.Option(None, "--until", help="stop at this simulated time (s), checkpointed"),
           threads: Optional[int] = typer.Option(None, "--threads", help="numba threads (default: all cores)"),
           quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress, no tables")):
    """Fire the projectile into a settled bed; write snapshots, energy budget, ejecta record."""
    con = _setup(threads, quiet)

    def go():
        d, text = _load(deck, set_)
        from .stages.impact import run_impact
        run_impact(d, text, output, con, force=force, until=until)
    run_guarded(go)


@app.command("import")
def import_(file: Path = typer.Argument(..., help="LAMMPS/LIGGGHTS data or dump file, or a text file, one grain a line"),
            output: Path = typer.Option(Path("bed.h5"), "--output", "-o", help="bed file to write"),
            format_: Optional[str] = typer.Option(None, "--format", help="lammps-data | lammps-dump | liggghts-dump "
                                                                         "| text (default: guessed from the file)"),
            deck: Optional[Path] = typer.Option(None, "--deck", help="deck giving materials, contact law, walls, "
                                                                     "gravity, guard (default: the built-in small bed deck)"),
            set_: List[str] = typer.Option([], "--set", help=SET_HELP),
            columns: Optional[str] = typer.Option(None, "--columns", help="text: the column names, e.g. radius,x,y,z "
                                                                          "(default: the file's header line)"),
            skip: int = typer.Option(0, "--skip", help="text: lines to skip at the top"),
            scale: float = typer.Option(1.0, "--scale", help="multiply lengths and speeds by this (1e-3: mm to m)"),
            types: Optional[str] = typer.Option(None, "--types", help="materials of the file's types, e.g. "
                                                                      "1=quartz,2=quartz or '*=quartz' "
                                                                      "(default: the deck's particles.material)"),
            box: Optional[str] = typer.Option(None, "--box", help="file | deck: whose box (default: the file's "
                                                                  "when it has one)"),
            shift_floor: bool = typer.Option(False, "--shift-floor", help="move the grains so that the lowest "
                                                                          "touches z = 0"),
            relax: bool = typer.Option(False, "--relax", help="settle the grains under the deck's gravity (the "
                                                              "deposit's criterion) before writing"),
            force: bool = typer.Option(False, "--force", help="overwrite an existing output"),
            threads: Optional[int] = typer.Option(None, "--threads", help="numba threads (default: all cores)"),
            quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress, no tables")):
    """Read grains from another code's file into a bed file that `cratersim impact` takes."""
    con = _setup(threads, quiet)

    def go():
        from .stages.importbed import run_import
        run_import(file, output, con, fmt=format_, deck_path=deck, sets=set_, columns=columns, skip=skip,
                   scale=scale, types=types, box_from=box, shift_floor=shift_floor, relax=relax, force=force)
    run_guarded(go)


@app.command()
def export(file: Path = typer.Argument(..., help="bed or impact output file"),
           output: Path = typer.Option(..., "--output", "-o", help="file to write"),
           format_: str = typer.Option("lammps-data", "--format", help="lammps-data | text"),
           time: Optional[float] = typer.Option(None, "--time", help="the snapshot nearest this time (s) "
                                                                     "(default: the final state)"),
           force: bool = typer.Option(False, "--force", help="overwrite an existing output"),
           quiet: bool = typer.Option(False, "--quiet", "-q", help="print only errors")):
    """Write a bed's or run's grains as a LAMMPS/LIGGGHTS data file or text."""
    con = _setup(None, quiet)

    def go():
        from .io.foreign import export as do
        r = do(file, output, format_, time=time, force=force)
        con.print(f"export: {r['n']} grains, {r['what']} at t = {r['time']:.6g} s, written to {output}")
    run_guarded(go)


@app.command()
def restart(checkpoint: Path = typer.Argument(..., help="checkpoint file (OUTPUT.ckpt)"),
            until: Optional[float] = typer.Option(None, "--until", help="stop again at this simulated time (s)"),
            threads: Optional[int] = typer.Option(None, "--threads", help="numba threads"),
            quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress, no tables")):
    """Continue a run from its checkpoint (needs nothing else); continues its output file."""
    con = _setup(threads, quiet)

    def go():
        from .restart import restart as do
        do(checkpoint, con, until=until)
    run_guarded(go)


@app.command()
def analyse(files: List[Path] = typer.Argument(..., help="impact output files (one run or many), bed files, "
                                                          "and/or the JSON summaries an earlier analyse wrote"),
            outdir: Optional[Path] = typer.Option(None, "--outdir", "-d", help="where the summaries and figures go "
                                                  "(default: beside the first file; for JSON inputs their folder)"),
            plots: bool = typer.Option(True, "--plots/--no-plots", help="write PNG figures (needs matplotlib)"),
            page: Optional[Path] = typer.Option(None, "--page", help="the reproduction page to write "
                                                "(default: OUTDIR.md beside OUTDIR)"),
            no_page: bool = typer.Option(False, "--no-page", help="write no reproduction page"),
            quiet: bool = typer.Option(False, "--quiet", "-q", help="no tables")):
    """Crater depth and radius over time, pi-scaling, ejecta speeds, Z-model: tables, per-run JSON
    summaries, summary.json, figures and the reproduction page; JSON summaries alone rebuild them."""
    con = _setup(None, quiet)

    def go():
        from .parallel.comm import is_writer
        if not is_writer():
            return  # serial analysis: under mpiexec rank 0 does it alone
        from .analysis.report import analyse_files, print_summary
        first = files[0]
        if outdir is not None:
            od = outdir
        elif first.suffix.lower() == ".json":
            od = first.parent
        else:
            od = first.parent / (first.stem + "_analysis")
        summary = analyse_files([str(f) for f in files], str(od), plots=plots,
                                page=False if no_page else (str(page) if page is not None else True))
        if not quiet:
            print_summary(summary, con.rc)
        con.print(f"summary: {Path(od) / 'summary.json'}")
        if summary.get("page"):
            con.print(f"page: {summary['page']}")
    run_guarded(go)


@app.command()
def demo(outdir: Path = typer.Option(Path("demo"), "--outdir", "-d", help="where the demo files go"),
         force: bool = typer.Option(False, "--force", help="overwrite earlier demo files"),
         threads: Optional[int] = typer.Option(None, "--threads", help="numba threads"),
         quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress")):
    """Deposit + impact + analyse on the small built-in scene (a few minutes)."""
    con = _setup(threads, quiet)

    def go():
        from .demo import run_demo
        run_demo(outdir, con, force=force)
    run_guarded(go)


@app.command()
def verify(outdir: Path = typer.Option(Path("verify"), "--outdir", "-d", help="where verify.json and the figures go"),
           full: bool = typer.Option(False, "--full", help="more settings and a finer reference (longer)"),
           chung_ooi: bool = typer.Option(True, "--chung-ooi/--no-chung-ooi", help="also run the Chung & Ooi (2011) benchmarks"),
           threads: Optional[int] = typer.Option(None, "--threads", help="numba threads"),
           quiet: bool = typer.Option(False, "--quiet", "-q", help="no tables")):
    """Work-precision report: error against run time for dt, skin, softened modulus, elevated g."""
    con = _setup(threads, quiet)

    def go():
        from .parallel.comm import is_writer
        if not is_writer():
            return  # serial measurements: under mpiexec rank 0 does them alone
        from .verify.workprecision import print_report, run
        rep = run(outdir, quick=not full, console=con)
        if chung_ooi:
            try:
                from .verify import chung_ooi as co
            except ImportError:
                co = None
            if co is not None and hasattr(co, "run_all"):
                rep["chung_ooi"] = co.run_all(plots_dir=str(outdir))
        if not quiet:
            print_report(rep, con.rc)
        con.print(f"report: {Path(outdir) / 'verify.json'}; figure: {rep.get('figure')}")
    run_guarded(go)


def main():  # pragma: no cover
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
