"""Make the small committed run summaries of tests/analysis/test_reproduction.py.

    python tests/analysis/data/make_data.py

Writes synthetic impact files (cratersim.analysis.synthetic: no simulation) in a temporary
folder, analyses them once with cratersim.analysis.report.analyse_files and copies the
per-run JSON summaries here (about 100 kB each).  The runs:

* synth_u300, synth_u300_seed2: U = 300 m/s, a = 3 mm on two bed seeds (one group: scatter);
  synth_u300 has a sidecar synth_u300.info.json (command, machine);
* synth_u100 (Z = 4, flow centre 3 mm deep), synth_u600: the pi-scaling runs;
* synth_partial: stopped at 12 ms without the root attribute complete (a partial run);
* synth_bed: a bed file's summary.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
RUNS = {
    "synth_u300": dict(),
    "synth_u300_seed2": dict(seed=1),
    "synth_u100": dict(velocity=100.0, crater_radius=19.0, n_side=32, Z=4.0, zmodel_depth=3.0, seed=1),
    "synth_u600": dict(velocity=600.0, crater_radius=13.0, n_side=26, nz=12, seed=2, t_end=0.045),
    "synth_partial": dict(complete=False, t_end=0.012, n_snapshots=5, seed=3),
}


def main():
    from cratersim.analysis import report, synthetic

    tmp = Path(tempfile.mkdtemp(prefix="cratersim_testdata_"))
    cwd = os.getcwd()
    try:
        os.chdir(tmp)                      # the summaries name the files relatively
        for name, kw in RUNS.items():
            synthetic.write_synthetic_impact(f"{name}.h5", title=f"synthetic {name}", **kw)
        (tmp / "synth_u300.info.json").write_text(json.dumps({
            "command": "python tests/analysis/data/make_data.py (synthetic file, no simulation)",
            "machine": "synthetic (write_synthetic_impact)"}))
        synthetic.write_synthetic_bed("synth_bed.h5")
        names = list(RUNS) + ["synth_bed"]
        report.analyse_files([f"{n}.h5" for n in names], "out", plots=False, page=False)
        for n in names:
            shutil.copy(tmp / "out" / f"{n}.json", HERE / f"{n}.json")
            print(f"{HERE / (n + '.json')}: {(HERE / (n + '.json')).stat().st_size / 1e3:.0f} kB")
    finally:
        os.chdir(cwd)
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
