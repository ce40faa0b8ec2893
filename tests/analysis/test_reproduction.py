"""docs/reproduction.md's machinery: the page's table and every figure are made from small committed
run summaries alone (tests/analysis/data/*.json, made by data/make_data.py), with no HDF5 file;
partial runs are labelled partial; JSON and HDF5 inputs mix; regenerating is stable."""
import json
import re
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest

from cratersim.analysis import figdata, page, report, synthetic

DATA = Path(__file__).parent / "data"
RUNS = ["synth_partial", "synth_u100", "synth_u300", "synth_u300_seed2", "synth_u600"]
SINGLE = ("crater", "bed", "cross_sections", "zmodel")
QUANTITY_NAMES = [q[1] for q in report.QUANTITIES]


def _copy_data(dest):
    dest.mkdir(parents=True)
    for p in sorted(DATA.glob("*.json")):
        shutil.copy(p, dest / p.name)
    return sorted(dest.glob("*.json"))


def tables(md):
    """Markdown tables of a page: [(header, rows)], each row a list of cells."""
    out, cur = [], None
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
            if cur is None:
                cur = (cells, [])
                out.append(cur)
            elif not all(set(c) <= {"-"} and c for c in cells):
                cur[1].append(cells)
        else:
            cur = None
    return out


def page_problems(page_path, outdir):
    """What is wrong with a reproduction page: empty or missing table cells, image links to
    missing or non-PNG files, missing figures."""
    md = Path(page_path).read_text()
    bad = []
    tabs = tables(md)
    if not tabs:
        bad.append("no table")
    for header, rows in tabs:
        if not rows:
            bad.append(f"table {header[:2]} has no rows")
        for r in rows:
            if len(r) != len(header):
                bad.append(f"row {r[:2]}: {len(r)} cells, header {len(header)}")
            bad += [f"row {r[:2]}: empty cell under {h!r}" for h, c in zip(header, r) if not c]
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    for rel in links:
        p = Path(page_path).parent / rel
        if not p.exists():
            bad.append(f"image {rel} missing")
            continue
        data = p.read_bytes()
        if data[:8] != b"\x89PNG\r\n\x1a\n" or len(data) < 5000:
            bad.append(f"image {rel} is not a drawn PNG")
        else:
            w, h = struct.unpack(">II", data[16:24])
            if w < 200 or h < 100:
                bad.append(f"image {rel} is {w} x {h}")
    names = {Path(l).name for l in links}
    for want in ("pi_scaling.png", "ejecta_velocity.png"):
        if want not in names:
            bad.append(f"{want} not shown on the page")
    return bad


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The page and figures built from the committed summaries, with h5py unable to open any file."""
    pytest.importorskip("matplotlib")
    import h5py

    root = tmp_path_factory.mktemp("docs")
    inputs = _copy_data(root / "reproduction")
    assert not list(root.rglob("*.h5"))
    real = h5py.File

    def refuse(*a, **k):
        raise AssertionError(f"an HDF5 file was opened: {a}")
    h5py.File = refuse
    try:
        s = report.analyse_files(inputs, root / "reproduction", plots=True)
    finally:
        h5py.File = real
    return root, s


def test_committed_summaries_are_small_and_hold_the_figure_data():
    for name in RUNS:
        p = DATA / f"{name}.json"
        assert p.stat().st_size < 300_000, p
        d = json.loads(p.read_text())
        assert d["format"] == report.RUN_FORMAT
        fd = d["run"]["figure_data"]
        assert [s["name"] for s in fd["sections"]["sections"]] == ["bed", "5 ms", "25 ms", "40 ms"]
        for s in fd["sections"]["sections"]:
            assert len(s["x"]) == len(s["z"]) == len(s["layer"]) == len(s["ejected"]) > 100
            assert all(round(v, 5) == v for v in s["x"][:50])
        assert fd["zmodel"]["n_shown"] == len(fd["zmodel"]["s"]) > 100


def test_page_table_and_all_figures_from_summaries_alone(built):
    root, s = built
    pg = root / "reproduction.md"
    assert s["page"] == str(pg) and pg.exists()
    assert page_problems(pg, root / "reproduction") == []
    figs = {Path(p).name for p in s["figures"]}
    want = {f"{r}_{k}.png" for r in RUNS for k in SINGLE} | {"pi_scaling.png", "ejecta_velocity.png"}
    assert figs == want
    for name in want:
        data = (root / "reproduction" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name
    md = pg.read_text()
    (header, rows), *_ = tables(md)
    assert header == ["quantity", "the paper", "run group", "cratersim", "difference", "scatter", "runs",
                      "wall time, particle-steps, machine"]
    groups = ["synth_partial", "synth_u100", "synth_u300", "synth_u600"]
    assert [(r[0], r[2]) for r in rows] == [(q, g) for q in QUANTITY_NAMES for g in groups]
    by = {(r[0], r[2]): r for r in rows}
    radius = by[("transient crater radius", "synth_u300")]
    assert radius[1].startswith("4.95 cm")
    assert "mean of 2" in radius[3] and "std of 2 seeds" in radius[5]
    assert by[("transient crater radius", "synth_u100")][5] == "n/a (one seed)"
    assert "0.89 pi_2^-0.165" in by[("pi_R at the run's pi_2", "synth_u600")][1]
    assert by[("fitted Z", "synth_u100")][3].startswith("4")
    assert by[("porosity", "synth_u300")][1] == "about 43 %"
    assert radius[7] == ("synth_u300: 100.0 s, 1.38e+08 particle-steps, synthetic (write_synthetic_impact); "
                         "synth_u300_seed2: 100.0 s, 1.38e+08 particle-steps, machine not recorded")
    # provenance: deck, command, wall time, particle-steps, machine for every run
    runs_tab = next(t for t in tables(md) if t[0][0] == "run" and "command" in t[0])
    cols = runs_tab[0]
    rows = {r[0]: dict(zip(cols, r)) for r in runs_tab[1]}
    assert sorted(rows) == RUNS
    assert rows["synth_u300"]["command"].startswith("`python tests/analysis/data/make_data.py")
    assert rows["synth_u300"]["machine"] == "synthetic (write_synthetic_impact)"
    assert rows["synth_u300"]["wall time"] == "100.0 s"
    assert rows["synth_u300"]["particle-steps"].startswith("1.38e+08 (11000 steps x 12544 grains)")
    for lab in RUNS:
        assert f'<a id="{page._anchor(lab)}"></a>' in md and f"deck of {lab}" in md
    # the fit over the four complete runs, with uncertainties, on the page
    fit = s["scaling"]["fit"]
    assert fit["n"] == 4 and fit["K_err"] > 0 and fit["beta_err"] > 0
    assert f"Fit over 4 complete runs" in md and "+-" in md.split("Fit over 4 complete runs")[1].split("\n")[0]


def test_partial_run_is_labelled_partial_everywhere(built, monkeypatch):
    root, s = built
    md = (root / "reproduction.md").read_text()
    comp = tables(md)[0][1]
    part = [r for r in comp if r[2] == "synth_partial"]
    assert part and all("PARTIAL" in r[3] for r in part)
    assert all("PARTIAL" not in r[3] for r in comp if r[2] != "synth_partial")
    runs_tab = next(t for t in tables(md) if t[0][0] == "run" and "status" in t[0])
    st = {r[0]: r[runs_tab[0].index("status")] for r in runs_tab[1]}
    assert st["synth_partial"].startswith("PARTIAL:") and "12.0 ms" in st["synth_partial"]
    assert all(v.startswith("complete") for k, v in st.items() if k != "synth_partial")
    assert "**PARTIAL runs: synth_partial.**" in md
    assert s["scaling"]["partial"] == [lab == "synth_partial" for lab in s["scaling"]["labels"]]
    # the figures' titles and legends
    pytest.importorskip("matplotlib")
    from cratersim.analysis import plots

    drawn = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: drawn.append(fig) or str(path))
    run = json.loads((DATA / "synth_partial.json").read_text())["run"]
    for fn in (plots.plot_crater_timeseries, plots.plot_bed_section, plots.plot_zmodel):
        fn(run, "x.png")
        assert drawn[-1].axes[0].get_title().startswith("PARTIAL RUN"), fn.__name__
    plots.plot_cross_sections(run, "x.png")
    assert drawn[-1]._suptitle.get_text().startswith("PARTIAL RUN")
    summ = json.loads((root / "reproduction" / "summary.json").read_text())
    full = [json.loads((DATA / f"{lab}.json").read_text())["run"] for lab in summ["scaling"]["labels"]]
    plots.plot_pi_scaling({"scaling": summ["scaling"], "runs": full}, "x.png")
    assert any("PARTIAL" in t for t in drawn[-1].axes[0].get_legend_handles_labels()[1])
    plots.plot_ejecta_velocity({"runs": full}, "x.png")
    assert any(t.startswith("synth_partial (PARTIAL)") for t in drawn[-1].axes[0].get_legend_handles_labels()[1])


def test_run_status_rules():
    run = json.loads((DATA / "synth_u300.json").read_text())["run"]
    assert not report.run_status(run)["partial"]
    short = json.loads(json.dumps(run))
    short["crater"]["time_since_contact"] = [0.5 * t for t in short["crater"]["time_since_contact"]]
    st = report.run_status(short)                                   # complete, but ends at 20 ms
    assert st["partial"] and "short of the transient crater" in st["reason"]
    unfinished = json.loads(json.dumps(run))
    unfinished["run_info"]["complete"] = False
    st = report.run_status(unfinished)
    assert st["partial"] and "did not reach its end" in st["reason"]
    # 4 g at equal pi_2: the transient crater is expected at 20 ms, so 20 ms is enough
    g4 = json.loads(json.dumps(short))
    g4["impact"]["g"] = 4 * 9.8
    g4["impact"]["velocity"] = 600.0
    assert report.run_status(g4)["time_scale"] == pytest.approx(0.5)
    assert not report.run_status(g4)["partial"]


def test_page_checker_catches_a_missing_cell_and_a_missing_figure(built, tmp_path):
    root, _ = built
    md = (root / "reproduction.md").read_text()
    shutil.copytree(root / "reproduction", tmp_path / "reproduction")
    pg = tmp_path / "reproduction.md"
    pg.write_text(md.replace("| about 43 % |", "|  |", 1))
    assert any("empty cell" in p for p in page_problems(pg, tmp_path / "reproduction"))
    pg.write_text(md)
    (tmp_path / "reproduction" / "synth_u300_zmodel.png").unlink()
    assert any("synth_u300_zmodel.png missing" in p for p in page_problems(pg, tmp_path / "reproduction"))


def test_a_summary_without_figure_data_loses_its_figures(tmp_path):
    pytest.importorskip("matplotlib")
    d = tmp_path / "rep"
    _copy_data(d)
    p = d / "synth_u100.json"
    j = json.loads(p.read_text())
    del j["run"]["figure_data"]
    p.write_text(json.dumps(j))
    s = report.analyse_files(sorted(d.glob("*.json")), d)
    figs = {Path(f).name for f in s["figures"]}
    assert "synth_u100_crater.png" in figs and "synth_u100_cross_sections.png" not in figs
    assert any("synth_u100: no cross-section data" in n for n in s["notes"])


def test_regenerating_from_its_own_output_is_stable(built, tmp_path):
    root, _ = built
    d = tmp_path / "reproduction"
    shutil.copytree(root / "reproduction", d)
    shutil.copy(root / "reproduction.md", tmp_path / "reproduction.md")
    before = {p.name: p.read_bytes() for p in d.glob("*.json") if p.name != "summary.json"}
    s = report.analyse_files(sorted(d.glob("*.json")), d, plots=False)   # summary.json included
    assert len(s["runs"]) == len(RUNS) and len(s["beds"]) == 1             # no duplicates
    after = {p.name: p.read_bytes() for p in d.glob("*.json") if p.name != "summary.json"}
    assert after == before
    assert (tmp_path / "reproduction.md").read_text().split("## Figures")[0] == \
        (root / "reproduction.md").read_text().split("## Figures")[0]


def test_mixed_hdf5_and_json_inputs(tmp_path):
    pytest.importorskip("matplotlib")
    d = tmp_path / "rep"
    inputs = _copy_data(d)
    h5 = tmp_path / "extra_u300_s3.h5"
    synthetic.write_synthetic_impact(h5, seed=4, n_side=20, nz=10, crater_radius=10.0)
    s = report.analyse_files(inputs + [h5], d)
    labels = [r["label"] for r in s["runs"]]
    assert sorted(labels) == sorted(RUNS + ["extra_u300_s3"])
    r = next(r for r in s["runs"] if r["label"] == "extra_u300_s3")
    assert r["group"] == "extra_u300"                        # the seed suffix is dropped
    assert (d / "extra_u300_s3.json").exists() and (d / "extra_u300_s3_cross_sections.png").exists()
    assert json.loads((d / "extra_u300_s3.json").read_text())["run"]["figure_data"]["sections"]
    assert page_problems(tmp_path / "rep.md", d) == []


def test_cli_rebuilds_in_place_from_json(tmp_path):
    from typer.testing import CliRunner

    import cratersim.cli

    d = tmp_path / "reproduction"
    inputs = _copy_data(d)
    res = CliRunner().invoke(cratersim.cli.app, ["analyse", *map(str, inputs), "-q", "--no-plots"])
    assert res.exit_code == 0, res.output
    assert (d / "summary.json").exists() and (tmp_path / "reproduction.md").exists()
    res = CliRunner().invoke(cratersim.cli.app, ["analyse", str(d / "synth_u300.json"), "-q", "--no-plots",
                                                 "--page", str(tmp_path / "p.md")])
    assert res.exit_code == 0 and (tmp_path / "p.md").exists()
    bad = tmp_path / "other.json"
    bad.write_text('{"format": "something-else"}')
    res = CliRunner().invoke(cratersim.cli.app, ["analyse", str(bad), "-q"])
    assert res.exit_code == 2 and "not a cratersim summary" in res.output


def test_zmodel_points_are_subsampled_above_the_limit():
    rng = np.random.default_rng(0)
    n = 500
    ip = np.column_stack([rng.uniform(0, 1, n), rng.uniform(0, 1, n), rng.uniform(-0.5, 0, n)])
    lp = ip.copy()
    lp[:, 2] = 0.0
    ej = {"initial_pos": ip, "launch_pos": lp}
    imp = {"impact_point": [0.5, 0.5]}
    z = figdata.zmodel_points(ej, imp, 0.0, 0.4, max_points=100)
    assert z["n_total"] == n and z["n_shown"] == len(z["s"]) == 100 and z["subsampled"]
    z = figdata.zmodel_points(ej, imp, 0.0, 0.4, max_points=1000)
    assert z["n_shown"] == n and not z["subsampled"]


def test_unfinished_run_gets_its_contact_time_from_the_trajectory(tmp_path):
    import h5py

    p = tmp_path / "part_u300.h5"
    synthetic.write_synthetic_impact(p, t_contact=0.002, complete=False, n_side=20, nz=10, crater_radius=10.0)
    with h5py.File(p, "a") as f:
        f["impact"].attrs["t_contact"] = np.nan          # written only when a run reaches its end
    r = report.analyse_run(p)
    assert r["impact"]["t_contact"] == pytest.approx(0.002) and r["impact"]["t_contact_estimated"]
    assert r["crater"]["transient"]["time_since_contact"] == pytest.approx(0.04)
    assert report.run_quantities(r)["t_transient"] == pytest.approx(0.04)
    assert r["status"]["partial"]
