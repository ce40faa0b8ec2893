"""The analysis of a paper-sized file (384,000 grains, tens of snapshots) takes under 10 s."""
import time

import pytest

from cratersim.analysis import report, synthetic


@pytest.mark.slow
def test_paper_sized_file_analyses_in_under_ten_seconds(tmp_path):
    p = tmp_path / "big.h5"
    truth = synthetic.write_synthetic_impact(p, n_side=98, nz=40, crater_radius=49.5, n_snapshots=24)
    assert truth["n_grains"] >= 384_000
    t0 = time.perf_counter()
    s = report.analyse_files([p], tmp_path / "out", plots=False)
    elapsed = time.perf_counter() - t0
    assert elapsed < 10.0, f"analysis took {elapsed:.1f} s"
    r = s["runs"][0]
    assert abs(r["transient_radius"] - truth["transient_radius"]) <= truth["grain_radius"]
    assert r["zmodel"]["Z"] == pytest.approx(3.0, abs=0.02)
