"""Every table cratersim prints reads at 80 columns: no cell elided to an ellipsis, no line wider
than the terminal; the analysis table turns into one key/value block per run when narrow."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cratersim.analysis import synthetic
from cratersim.console import ELLIPSIS, fit_tables

ROOT = Path(__file__).resolve().parents[2]


def _cli(args, cwd, columns=80):
    env = dict(os.environ, COLUMNS=str(columns), NUMBA_NUM_THREADS="1")
    env.pop("LINES", None)
    return subprocess.run([sys.executable, "-m", "cratersim.cli", *args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=600)


def _bad_lines(text, width=80):
    return [ln for ln in text.splitlines() if len(ln) > width or ELLIPSIS in ln]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("tables")
    synthetic.write_synthetic_impact(d / "u300.h5", n_side=12, nz=6, crater_radius=6.0, n_snapshots=6)
    synthetic.write_synthetic_impact(d / "u100.h5", n_side=12, nz=6, crater_radius=5.0, n_snapshots=6,
                                     velocity=100.0, complete=False)
    synthetic.write_synthetic_bed(d / "bed.h5", nx=6, ny=6, nz=3)
    return d


def test_analyse_at_80_columns_elides_nothing(runs):
    r = _cli(["analyse", "u300.h5", "u100.h5", "bed.h5", "-d", "an80", "--no-plots"], runs)
    assert r.returncode == 0, r.stdout + r.stderr
    assert not _bad_lines(r.stdout), "\n".join(_bad_lines(r.stdout))
    # too wide for one table: a block per run, every number readable in it
    assert "run u300" in r.stdout and "run u100" in r.stdout
    assert "PARTIAL" in r.stdout and "pi_2" in r.stdout and "1.052e-06" in r.stdout
    wide = _cli(["analyse", "u300.h5", "u100.h5", "bed.h5", "-d", "an200", "--no-plots"], runs, columns=200)
    assert wide.returncode == 0, wide.stdout + wide.stderr
    assert not _bad_lines(wide.stdout, 200)
    assert "run u300" not in wide.stdout  # wide enough: the one table, a row per run


def test_check_at_80_columns_elides_nothing(tmp_path):
    r = _cli(["check", str(ROOT / "inputs" / "bed_small.toml"), "--no-measure"], tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "derived" in r.stdout
    assert not _bad_lines(r.stdout), "\n".join(_bad_lines(r.stdout))


def _render(items, width):
    from io import StringIO

    from rich.console import Console
    buf = StringIO()
    c = Console(file=buf, width=width, color_system=None)
    for it in items:
        c.print(it)
    return buf.getvalue()


@pytest.mark.parametrize("width", [40, 60, 80])
def test_fit_tables_never_elides(width):
    cols = ["setting", "wall s"] + [f"error in quantity {k}" for k in range(8)]
    rows = [[f"{s:g} (default)" if s == 0.2 else f"{s:g}", "12.34"] + [f"{1.2345e-6 * k:.3e}" for k in range(8)]
            for s in (0.1, 0.2, 0.4)]
    out = _render(fit_tables("a knob with many errors", cols, rows, width), width)
    assert not _bad_lines(out, width), out
    for r in rows:
        for cell in r:
            for word in cell.split():
                assert word in out, word   # every number whole


def test_fit_tables_keeps_a_table_that_fits():
    items = fit_tables("t", ["a", "b", "c"], [["1", "2", "3"]], 80)
    assert len(items) == 1 and type(items[0]).__name__ == "Table"


def test_verify_report_at_80_columns():
    from cratersim.verify.workprecision import print_report
    knob = {"errors": ["crater depth", "rebound speed", "energy budget", "peak force", "contact time"],
            "default": 0.2,
            "rows": [dict(setting=s, wall=1.5 * s, **{e: 1e-3 / s for e in
                                                     ["crater depth", "rebound speed", "energy budget",
                                                      "peak force", "contact time"]}) for s in (0.1, 0.2, 0.4)]}
    rep = {"knobs": {"dt safety": knob, "skin": knob},
           "paper_cost": {"rate": 1.3e7, "rows": [dict(safety=0.2, dt=1e-7, particle_steps=1.5e14, hours=3.2)]}}
    from io import StringIO

    from rich.console import Console
    buf = StringIO()
    print_report(rep, Console(file=buf, width=80, color_system=None))
    out = buf.getvalue()
    assert not _bad_lines(out), out
    assert "rebound" in out and "0.01" in out and "1.5e+14" in out
