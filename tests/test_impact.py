"""End to end: a tiny impact forms a crater, records ejecta, closes its energy budget, and its
output opens with the analysis and in ParaView (the XDMF points at datasets that exist)."""
import re
import subprocess
import sys

import h5py
import numpy as np
import pytest

from cratersim.verify.workprecision import SMALL_BED as BED, SMALL_IMPACT

EXE = [sys.executable, "-m", "cratersim.cli"]
IMPACT = SMALL_IMPACT.format(bed="bed.h5")  # the scene cratersim verify measures


def run(*args, cwd):
    return subprocess.run(EXE + [str(a) for a in args], capture_output=True, text=True, cwd=cwd, timeout=900)


@pytest.fixture(scope="module")
def impact_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("impact")
    (d / "bed.toml").write_text(BED)
    (d / "impact.toml").write_text(IMPACT)
    r = run("deposit", "bed.toml", "-o", "bed.h5", "-q", cwd=d)
    assert r.returncode == 0, r.stdout + r.stderr
    r = run("impact", "impact.toml", "-o", "run.h5", "-q", cwd=d)
    assert r.returncode == 0, r.stdout + r.stderr
    return d


def test_bed_settles_to_loose_packing(impact_run):
    with h5py.File(impact_run / "bed.h5") as f:
        b = f["bed"].attrs
        assert 0.38 <= b["porosity"] <= 0.46, b["porosity"]
        assert 3.0 < b["contacts_per_grain"] < 7.0


def test_crater_ejecta_and_energy(impact_run):
    from cratersim.analysis.report import analyse_run
    with h5py.File(impact_run / "run.h5") as f:
        assert f.attrs["complete"]
        assert abs(f.attrs["energy_error"]) < 0.01  # the budget closes within 1 % of the impact energy
        lt = f["ejecta/launch_time"][...]
        assert np.sum(np.isfinite(lt)) > 0  # ejecta recorded
        assert np.isfinite(f["impact"].attrs["t_contact"])
        e = f["energy"]
        for c in ("kinetic", "dissipated_normal", "dissipated_tangential", "total"):
            assert np.all(np.isfinite(e[c][...]))
        a = float(f["impact"].attrs["radius"])
    s = analyse_run(str(impact_run / "run.h5"))
    assert s["max_depth"] > 0
    assert s["transient_radius"] > a  # the crater is wider than the projectile
    assert s["pi_R"] > 0 and s["pi_2"] > 0


def test_paraview_sidecar_points_at_existing_datasets(impact_run):
    x = (impact_run / "run.xdmf").read_text()
    refs = set(re.findall(r"run\.h5:(/[\w/]+)", x))
    assert {"/grains/radius", "/grains/id"} <= refs
    assert "HyperSlab" not in x  # ParaView loads only the first of such grids (tests/io/test_xdmf.py)
    with h5py.File(impact_run / "run.h5") as f:
        for r in refs:
            assert r in f
        n = f["grains/id"].shape[0]
        S = len(set(f["snapshots/time"][...].tolist()))
        for k in f["xdmf"]:
            assert np.array_equal(f[f"xdmf/{k}/pos"][...], f["snapshots/pos"][int(k)], equal_nan=True)
    assert f'NumberOfElements="{n}"' in x
    assert x.count('<Grid Name="grains_') == S == len({r for r in refs if r.endswith("/pos")})
    assert x.count('<Grid Name="projectile_') == S


def test_bed_file_is_not_modified(impact_run):
    with h5py.File(impact_run / "bed.h5") as f:
        assert f.attrs["kind"] == "bed"
        assert "ejecta" not in f


def test_analyse_command(impact_run):
    r = run("analyse", "run.h5", "-d", "ana", cwd=impact_run)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (impact_run / "ana" / "summary.json").exists()


def test_unfinished_run_analyses_ejecta_from_its_checkpoint(impact_run):
    """A run stopped with --until has no /ejecta: the analysis reads the records from its
    checkpoint, and they are the uninterrupted run's records up to that time, bit for bit."""
    from cratersim.analysis.report import analyse_run
    from cratersim.analysis.ejecta import read_ejecta
    r = run("impact", "impact.toml", "-o", "part.h5", "-q", "--until", "0.006", cwd=impact_run)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (impact_run / "part.h5.ckpt").exists()
    with h5py.File(impact_run / "part.h5") as f:
        assert "ejecta" not in f
        part = read_ejecta(f, checkpoint=True)
    with h5py.File(impact_run / "run.h5") as f:
        full = read_ejecta(f)
        tc = float(f["impact"].attrs["t_contact"])
    assert 0.0059 < part["as_of"] <= 0.0061
    assert part["t_contact"] == tc
    assert part["id"].size > 0
    early = full["id"][full["launch_time"] <= part["as_of"] - 1e-9]
    assert set(early) <= set(part["id"]) <= set(full["id"])
    sel = np.isin(full["id"], part["id"])
    assert np.array_equal(full["launch_time"][sel], part["launch_time"])
    assert np.array_equal(full["launch_vel"][sel], part["launch_vel"])
    s = analyse_run(str(impact_run / "part.h5"))
    assert s["status"]["partial"]
    assert s["ejecta"] is not None and s["impact"]["t_contact"] == tc
    assert any("checkpoint" in n for n in s["notes"])
    # the cross sections colour the grains launched by each panel's time (none in the bed's)
    secs = s["figure_data"]["sections"]["sections"]
    assert sum(secs[0]["ejected"]) == 0 and sum(secs[-1]["ejected"]) > 0
