"""analyse_run / analyse_files / print_summary on synthetic files; file-format errors; the
synthetic writer against the schema."""
import io
import json
import sys

import h5py
import numpy as np
import pytest

from cratersim.analysis import report, synthetic
from cratersim.errors import FileFormatError
from cratersim.io.schema import ENERGY_COLUMNS, FORMAT, FORMAT_VERSION

R_G = 1e-3


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("runs")
    t1 = synthetic.write_synthetic_impact(d / "u300.h5")
    t2 = synthetic.write_synthetic_impact(d / "u100.h5", velocity=100.0, crater_radius=19.0, n_side=32,
                                          Z=4.0, zmodel_depth=3.0, seed=1)
    # 45 ms: at 600 m/s the transient crater is expected at 40 ms x 1.12 (report: Partial runs)
    t3 = synthetic.write_synthetic_impact(d / "u600.h5", velocity=600.0, crater_radius=13.0, n_side=26,
                                          nz=12, seed=2, t_end=0.045)
    tb = synthetic.write_synthetic_bed(d / "bed.h5")
    return d, (t1, t2, t3), tb


def test_synthetic_impact_file_follows_the_schema(files):
    d, _, _ = files
    with h5py.File(d / "u300.h5", "r") as f:
        assert f.attrs["format"] == FORMAT and f.attrs["format_version"] == FORMAT_VERSION
        assert f.attrs["kind"] == "impact"
        for a in ("code_version", "created", "deck"):
            assert a in f.attrs
        N = f["grains/id"].shape[0]
        assert np.array_equal(f["grains/id"][:], np.arange(N))
        assert f["grains/radius"].shape == f["grains/material"].shape == (N,)
        assert "material_names" in f["grains"].attrs
        S = f["snapshots/time"].shape[0]
        assert f["snapshots/step"].shape == (S,)
        assert f["snapshots/pos"].shape == f["snapshots/vel"].shape == (S, N, 3)
        assert f["snapshots/pos"].chunks == (1, N, 3)
        E = f["energy/time"].shape[0]
        for c in ENERGY_COLUMNS:
            assert f["energy"][c].shape == (E,)
        assert "state" in f
        for a in ("surface_height", "porosity", "bulk_density", "contacts_per_grain", "region", "settled",
                  "settle_time", "youngs_modulus_fall"):
            assert a in f["bed"].attrs
        for k in ("youngs_modulus", "dt", "time", "surface_height", "contacts_per_grain", "max_speed"):
            assert k in f["deposit"]
        for a in ("velocity", "angle", "radius", "mass", "density", "material", "g", "surface_height",
                  "impact_point", "bulk_density", "grain_radius", "t_contact", "bed_file"):
            assert a in f["impact"].attrs
        P = f["projectile/time"].shape[0]
        for k in ("pos", "vel", "force"):
            assert f["projectile"][k].shape == (P, 3)
        assert f["ejecta/launch_time"].shape == (N,)
        for k in ("launch_pos", "launch_vel", "initial_pos"):
            assert f["ejecta"][k].shape == (N, 3)
        assert "surface_level" in f["ejecta"].attrs
        M = f["escaped/id"].shape[0]
        assert f["escaped/time"].shape == (M,) and f["escaped/pos"].shape == f["escaped/vel"].shape == (M, 3)


def test_analyse_run_recovers_the_synthetic_truth(files):
    d, (t1, t2, _), _ = files
    r = report.analyse_run(d / "u300.h5")
    assert r["kind"] == "impact" and r["label"] == "u300"
    assert abs(r["transient_radius"] - t1["transient_radius"]) <= 1.0 * R_G
    assert abs(r["max_depth"] - t1["max_depth"]) <= 1.0 * R_G
    assert r["t_max_depth"] == pytest.approx(t1["t_max_depth"])
    assert r["pi_2"] == pytest.approx(t1["pi_2"])
    assert r["pi_R"] == pytest.approx(r["transient_radius"] * (t1["bulk_density"] / t1["mass"]) ** (1 / 3))
    assert r["ejecta"]["n_ejecta"] == t1["n_ejecta"]
    assert r["ejecta"]["angle"]["mean"] == pytest.approx(45.0, abs=1.5)
    assert r["zmodel"]["Z"] == pytest.approx(3.0, abs=0.02)
    assert r["zmodel"]["depth"] < 0.2 * R_G
    r2 = report.analyse_run(d / "u100.h5")
    assert r2["zmodel"]["Z"] == pytest.approx(4.0, abs=0.05)
    assert r2["zmodel"]["depth"] == pytest.approx(t2["zmodel_depth"], abs=0.3 * R_G)


def test_analyse_files_writes_summary_and_figures(files, tmp_path):
    d, truths, tb = files
    paths = [d / "u300.h5", d / "u100.h5", d / "u600.h5", d / "bed.h5"]
    out = tmp_path / "analysis"
    s = report.analyse_files(paths, out, plots=True)
    on_disk = json.loads((out / "summary.json").read_text(),
                         parse_constant=lambda c: pytest.fail(f"non-JSON constant {c} in summary.json"))
    assert on_disk == s
    for k in ("format", "format_version", "code_version", "created", "files", "runs", "beds", "scaling",
              "figures", "notes"):
        assert k in s
    assert [f["kind"] for f in s["files"]] == ["impact", "impact", "impact", "bed"]
    assert [r["label"] for r in s["runs"]] == ["u300", "u100", "u600"]
    for r in s["runs"]:
        for k in ("impact", "crater", "transient_radius", "max_depth", "t_max_depth", "pi_2", "pi_R",
                  "ejecta", "zmodel"):
            assert k in r
        for k in ("time", "radius", "depth", "max_depth", "transient", "criterion"):
            assert k in r["crater"]
        for k in ("v", "V", "C", "e", "e_err", "fit_lo", "fit_hi", "angle"):
            assert k in r["ejecta"]
    sc = s["scaling"]
    fit = sc["fit"]
    assert fit["n"] == 3
    # the fit goes through the three measured points as a least-squares line does
    x, y = np.log(sc["pi_2"]), np.log(sc["pi_R"])
    slope, icpt = np.polyfit(x, y, 1)
    assert fit["beta"] == pytest.approx(-slope) and fit["K"] == pytest.approx(np.exp(icpt))
    assert fit["beta_err"] is not None and fit["beta_err"] > 0
    names = [row["name"] for row in sc["comparison"]]
    assert names == ["this fit", "Wada et al. DEM", "quartz sand", "dry sand", "wet sand"]
    bed = s["beds"][0]
    assert bed["kind"] == "bed"
    assert bed["surface_height"] == pytest.approx(tb["surface_height"])
    assert bed["porosity"] == pytest.approx(tb["porosity"])
    assert bed["bulk_density"] == pytest.approx(tb["bulk_density"])
    assert bed["contacts_per_grain"] == pytest.approx(tb["contacts_per_grain"])
    assert bed["surface_height_measured"] == pytest.approx(tb["surface_height"])
    pytest.importorskip("matplotlib")
    expected = {"pi_scaling.png", "ejecta_velocity.png"} | {
        f"{lab}_{kind}.png" for lab in ("u300", "u100", "u600") for kind in ("crater", "bed", "cross_sections", "zmodel")}
    assert {p.split("/")[-1] for p in s["figures"]} == expected
    for name in expected:
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_everything_but_figures_works_without_matplotlib(files, tmp_path, monkeypatch):
    d, _, _ = files
    for mod in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setitem(sys.modules, "matplotlib", None)          # import matplotlib -> ImportError
    s = report.analyse_files([d / "u300.h5"], tmp_path, plots=True)
    assert (tmp_path / "summary.json").exists()
    assert s["figures"] == [] and not list(tmp_path.glob("*.png"))
    assert any("matplotlib" in n for n in s["notes"])
    assert s["scaling"]["fit"] is None                            # one run: no fit ...
    assert len(s["scaling"]["comparison"]) == 4                   # ... but the law comparison


def test_print_summary_draws_rich_tables(files, tmp_path):
    from rich.console import Console

    d, _, _ = files
    s = report.analyse_files([d / "u300.h5", d / "u600.h5", d / "bed.h5"], tmp_path, plots=False)
    buf = io.StringIO()
    report.print_summary(s, Console(file=buf, width=200, color_system=None))
    text = buf.getvalue()
    for word in ("u300", "u600", "bed", "quartz sand", "wet sand", "this fit", "porosity"):
        assert word in text
    buf = io.StringIO()
    report.print_summary(report.analyse_run(d / "bed.h5"), Console(file=buf, width=200, color_system=None))
    assert "bed" in buf.getvalue()


def test_analyse_run_on_a_bed_gives_the_bed_summary(files):
    d, _, tb = files
    b = report.analyse_run(d / "bed.h5")
    assert b["kind"] == "bed" and b["n_grains"] == tb["n_grains"]


def _h5(path, **attrs):
    with h5py.File(path, "w") as f:
        for k, v in attrs.items():
            f.attrs[k] = v
    return path


def test_bad_files_raise_file_format_error(tmp_path, files):
    d, _, _ = files
    txt = tmp_path / "notes.h5"
    txt.write_text("this is not HDF5\n")
    with pytest.raises(FileFormatError, match="not an HDF5 file"):
        report.analyse_files([txt], tmp_path / "out")
    assert not (tmp_path / "out").exists()                       # nothing written
    with pytest.raises(FileFormatError, match="no such file"):
        report.analyse_run(tmp_path / "missing.h5")
    with pytest.raises(FileFormatError, match="not a cratersim file"):
        report.analyse_run(_h5(tmp_path / "foreign.h5", format="netcdf", format_version=1, kind="impact"))
    with pytest.raises(FileFormatError, match="not a cratersim file"):
        report.analyse_run(_h5(tmp_path / "bare.h5"))
    with pytest.raises(FileFormatError, match="newer"):
        report.analyse_run(_h5(tmp_path / "future.h5", format=FORMAT, format_version=FORMAT_VERSION + 1,
                               kind="impact"))
    with pytest.raises(FileFormatError, match="kind"):
        report.analyse_run(_h5(tmp_path / "odd.h5", format=FORMAT, format_version=FORMAT_VERSION, kind="movie"))
    with pytest.raises(FileFormatError, match="checkpoint"):
        report.analyse_files([_h5(tmp_path / "run.h5.ckpt", format=FORMAT, format_version=FORMAT_VERSION,
                                  kind="checkpoint")], tmp_path / "out2")
    with pytest.raises(FileFormatError, match="impact"):
        report.analyse_run(_h5(tmp_path / "empty.h5", format=FORMAT, format_version=FORMAT_VERSION, kind="impact"))
    # a good file followed by a bad one: refused before any output
    with pytest.raises(FileFormatError):
        report.analyse_files([d / "u300.h5", txt], tmp_path / "out3")
    assert not (tmp_path / "out3").exists()


def test_unfinished_run_without_ejecta_still_gives_the_crater(files, tmp_path):
    import shutil

    d, (t1, _, _), _ = files
    p = tmp_path / "unfinished.h5"
    shutil.copy(d / "u300.h5", p)
    with h5py.File(p, "a") as f:
        del f["ejecta"]
    r = report.analyse_run(p)
    assert r["ejecta"] is None and r["zmodel"] is None
    assert any("ejecta" in n for n in r["notes"])
    assert abs(r["transient_radius"] - t1["transient_radius"]) <= 1.0 * R_G
