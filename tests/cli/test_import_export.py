"""`cratersim import` and `cratersim export`: a bed goes to a LAMMPS data file and back unchanged,
a LIGGGHTS dump becomes a bed that `cratersim impact` runs on, and every bad file exits 2 with
FILE:LINE: reason and writes nothing."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers.decks import TINY_BED

ROOT = Path(__file__).resolve().parents[2]
EXE = [sys.executable, "-m", "cratersim.cli"]


def run(*args, cwd=None):
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    return subprocess.run(EXE + [str(a) for a in args], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=600)


def by_id(f, name):
    s = f["state"]
    a = s[name][...]
    out = np.empty_like(a)
    out[s["pid"][...]] = a
    return out


def liggghts_dump(path, nx=5, nz=2, r=1e-3, gap=0.0, jitter=0.0, extra=""):
    """A small bed written as LIGGGHTS `dump custom ... id type x y z vx vy vz radius` writes it:
    nx x nx x nz grains on a square lattice in a 12 x 12 x 30 mm box centred on x = y = 0, ids
    shuffled."""
    rng = np.random.default_rng(5)
    s = 2.0 * r * (1.0 + gap)
    c = (np.arange(nx) - 0.5 * (nx - 1)) * s
    z = r + np.arange(nz) * s
    pos = np.array([(x, y, h) for h in z for y in c for x in c])
    pos[:, :2] += jitter * r * rng.uniform(-1, 1, (len(pos), 2))
    ids = rng.permutation(len(pos)) + 1
    rows = [f"{i} 1 {x!r} {y!r} {h!r} 0 0 0 {r!r}" for i, (x, y, h) in zip(ids.tolist(), pos.tolist())]
    path.write_text("ITEM: TIMESTEP\n120000\nITEM: NUMBER OF ATOMS\n" + f"{len(rows)}\n"
                    "ITEM: BOX BOUNDS ff ff ff\n-0.006 0.006\n-0.006 0.006\n0 0.03\n"
                    "ITEM: ATOMS id type x y z vx vy vz radius\n" + "\n".join(rows) + "\n" + extra)
    return path


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("import")
    (d / "bed.toml").write_text(TINY_BED)
    r = run("deposit", d / "bed.toml", "-o", d / "bed.h5", "-q")
    assert r.returncode == 0, r.stderr
    return d


def test_round_trip_through_lammps_data(work):
    r = run("export", work / "bed.h5", "--format", "lammps-data", "-o", work / "bed.data")
    assert r.returncode == 0, r.stderr
    r = run("import", work / "bed.data", "--deck", work / "bed.toml", "-o", work / "back.h5", "-q")
    assert r.returncode == 0, r.stderr
    with h5py.File(work / "bed.h5") as a, h5py.File(work / "back.h5") as b:
        for k in ("pos", "vel", "omg", "rad", "mat"):
            np.testing.assert_array_equal(by_id(a, k), by_id(b, k), err_msg=k)
        for k in ("id", "radius", "material"):
            np.testing.assert_array_equal(a["grains"][k][...], b["grains"][k][...], err_msg=k)
        np.testing.assert_array_equal(b["grains/source_id"][...], a["grains/id"][...] + 1)
        assert list(a["grains"].attrs["material_names"]) == list(b["grains"].attrs["material_names"])
        assert b["bed"].attrs["method"] == "import" and b["bed"].attrs["source_format"] == "lammps-data"
        for k in ("surface_height", "porosity", "bulk_porosity"):
            assert a["bed"].attrs[k] == b["bed"].attrs[k], k
    # and out again: the same file but for its title line
    r = run("export", work / "back.h5", "-o", work / "back.data")
    assert r.returncode == 0, r.stderr
    assert (work / "bed.data").read_text().splitlines()[1:] == (work / "back.data").read_text().splitlines()[1:]
    r = run("export", work / "back.h5", "-o", work / "back.data")
    assert r.returncode == 2 and "exists" in r.stderr


LMP_IN = """units si
{pre}
atom_style {style}
atom_modify map array
boundary f f f
read_data bed.data
pair_style {pair}
pair_coeff * *
{extra}
"""


@pytest.mark.skipif(shutil.which("lmp") is None, reason="LAMMPS (lmp) is not installed")
def test_lammps_reads_the_export_and_writes_it_back_unchanged(work, tmp_path):
    """LAMMPS's read_data takes the exported bed; its write_data, imported, is the same bed."""
    assert run("export", work / "bed.h5", "-o", tmp_path / "bed.data").returncode == 0
    (tmp_path / "in.lmp").write_text(LMP_IN.format(pre="", style="sphere", pair="zero 0.003", extra="write_data out.data"))
    r = subprocess.run(["lmp", "-in", "in.lmp", "-log", "none"], cwd=tmp_path, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and "200 atoms" in r.stdout, r.stdout + r.stderr
    r = run("import", tmp_path / "out.data", "--deck", work / "bed.toml", "-o", tmp_path / "back.h5", "-q")
    assert r.returncode == 0, r.stderr
    with h5py.File(work / "bed.h5") as a, h5py.File(tmp_path / "back.h5") as b:
        for k in ("pos", "vel", "omg", "rad", "mat"):
            np.testing.assert_array_equal(by_id(a, k), by_id(b, k), err_msg=k)


@pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS is not installed")
def test_liggghts_reads_the_export_and_its_dump_imports(work, tmp_path):
    assert run("export", work / "bed.h5", "-o", tmp_path / "bed.data").returncode == 0
    extra = ("fix m1 all property/global youngsModulus peratomtype 1e9\n"
             "fix m2 all property/global poissonsRatio peratomtype 0.17\n"
             "fix m3 all property/global coefficientRestitution peratomtypepair 1 0.4\n"
             "fix m4 all property/global coefficientFriction peratomtypepair 1 0.5\n"
             "timestep 1e-7\nfix integr all nve/sphere\n"
             "dump d all custom 1 out.dump id type x y z vx vy vz radius omegax omegay omegaz\nrun 0")
    (tmp_path / "in.lig").write_text(LMP_IN.format(pre="newton off\ncommunicate single vel yes", style="granular", pair="gran model hertz tangential history",
                                                   extra=extra))
    r = subprocess.run(["liggghts", "-in", "in.lig", "-log", "none"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and (tmp_path / "out.dump").exists(), r.stdout + r.stderr
    r = run("import", tmp_path / "out.dump", "--deck", work / "bed.toml", "-o", tmp_path / "back.h5", "-q")
    assert r.returncode == 0, r.stderr
    with h5py.File(work / "bed.h5") as a, h5py.File(tmp_path / "back.h5") as b:
        np.testing.assert_array_equal(by_id(a, "rad"), by_id(b, "rad"))
        for k in ("pos", "vel", "omg"):  # the dump's 6 significant digits
            np.testing.assert_allclose(by_id(b, k), by_id(a, k), rtol=1e-5, atol=1e-12, err_msg=k)


def test_a_liggghts_dump_becomes_a_bed_that_impact_runs_on(tmp_path, work):
    dump = liggghts_dump(tmp_path / "bed.dump")
    r = run("import", dump, "--deck", work / "bed.toml", "-o", tmp_path / "bed.h5", "-q")
    assert r.returncode == 0, r.stderr
    with h5py.File(tmp_path / "bed.h5") as f:
        assert f["bed"].attrs["surface_height"] == pytest.approx(4e-3, rel=1e-12)
        assert f["bed"].attrs["source_format"] == "lammps-dump"
        assert f["grains/radius"].shape == (50,)
        pos = by_id(f, "pos")
        assert pos[:, :2].min() == pytest.approx(2e-3) and pos[:, 2].min() == pytest.approx(1e-3)
    r = run("impact", ROOT / "inputs" / "impact_small.toml", "--set", f"impact.bed={tmp_path / 'bed.h5'}",
            "--set", "time.end=2e-4", "-o", tmp_path / "run.h5", "-q")
    assert r.returncode == 0, r.stderr
    with h5py.File(tmp_path / "run.h5") as f:
        assert f.attrs["complete"] and f["snapshots/pos"].shape[1] == 50
    r = run("export", tmp_path / "run.h5", "--format", "text", "--time", "0", "-o", tmp_path / "t0.txt")
    assert r.returncode == 0 and "snapshot 0" in r.stdout, r.stderr
    r = run("export", tmp_path / "run.h5", "--time", "1", "-o", tmp_path / "t1.data")
    assert r.returncode == 2 and "--time 1" in r.stderr and not (tmp_path / "t1.data").exists()


def test_relax_settles_a_loosened_bed(tmp_path, work):
    """The deposited bed stretched by 2 % in z: --relax lets it fall back and settle."""
    from cratersim.io import foreign
    r = run("export", work / "bed.h5", "--format", "text", "-o", tmp_path / "bed.txt")
    assert r.returncode == 0, r.stderr
    g = foreign.read(tmp_path / "bed.txt")
    g.pos[:, 2] *= 1.02
    n = len(g.ids)
    foreign.write_text(tmp_path / "loose.txt", "loosened", g.ids, g.types, g.radius, g.density, g.pos, g.vel,
                       np.zeros((n, 3)), g.box, ["quartz"])
    r = run("import", tmp_path / "loose.txt", "--deck", work / "bed.toml", "--relax", "-o", tmp_path / "bed.h5",
            "-q")
    assert r.returncode == 0, r.stderr
    with h5py.File(work / "bed.h5") as f:
        h0 = f["bed"].attrs["surface_height"]
    with h5py.File(tmp_path / "bed.h5") as f:
        b = f["bed"].attrs
        assert b["settled"] and b["relaxed"] and b["settle_time"] > 0
        # back down by most of the 2 % it was lifted
        assert abs(b["surface_height"] - h0) < 0.005 * h0, (b["surface_height"], h0)


def test_text_in_mm_with_named_columns_and_the_floor_shifted(tmp_path, work):
    src = tmp_path / "bench.txt"
    src.write_text("benchmark bed, mm\n1.0 2 2 3.5\n1.0 6 6 3.0\n1.2 9 9 4.0\n")
    r = run("import", src, "--deck", work / "bed.toml", "--columns", "radius,x,y,z", "--skip", "1", "--scale", "1e-3",
            "--shift-floor", "-o", tmp_path / "bed.h5", "-q")
    assert r.returncode == 0, r.stderr
    with h5py.File(tmp_path / "bed.h5") as f:
        pos, rad = by_id(f, "pos"), by_id(f, "rad")
        np.testing.assert_allclose(pos[:, 2] - rad, [0.5e-3, 0.0, 0.8e-3], atol=1e-15)
        np.testing.assert_allclose(pos[:, :2], [[2e-3, 2e-3], [6e-3, 6e-3], [9e-3, 9e-3]], rtol=1e-15)
        assert f["grains/source_id"][...].tolist() == [1, 2, 3]


GOOD = "radius x y z\n0.001 0.002 0.002 0.001\n0.001 0.006 0.006 0.001\n"
BAD = {
    "missing column": ("radius x y\n0.001 0.002 0.002\n", 1, "no column z"),
    "non-numeric": (GOOD + "0.001 0.004 O.O04 0.004\n", 4, "y = 'O.O04' is not a number"),
    "nan": (GOOD + "0.001 0.004 0.004 nan\n", 4, "z = nan"),
    "radius <= 0": (GOOD + "-0.001 0.004 0.004 0.004\n", 4, "radius -0.001: must be > 0"),
    "duplicate id": ("id radius x y z\n1 0.001 0.002 0.002 0.001\n1 0.001 0.006 0.006 0.001\n", 3,
                     "duplicate id 1 (also on line 2)"),
    "outside the box": (GOOD + "0.001 0.004 0.013 0.004\n", 4, "lies outside the box"),
    "overlap": (GOOD + "0.001 0.0065 0.006 0.001\n", 4, "overlaps grain id 2 (line 3) by 1.5 of the smaller"),
    "wall overlap": (GOOD + "0.001 0.0004 0.006 0.002\n", 4, "overlaps the wall x = 0 by 0.6 of its radius"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_files_exit_2_with_file_line_reason_and_write_nothing(tmp_path, work, name):
    text, line, reason = BAD[name]
    src = tmp_path / "bed.txt"
    src.write_text(text)
    out = tmp_path / "bed.h5"
    r = run("import", src, "--deck", work / "bed.toml", "-o", out)
    assert r.returncode == 2, r.stdout + r.stderr
    msg = r.stderr.strip()
    assert len(msg.splitlines()) == 1 and "Traceback" not in msg, msg
    assert f"{src}:{line}: " in msg and reason in msg, msg
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bed.txt"]


def test_bad_options_exit_2(tmp_path, work):
    src = tmp_path / "bed.txt"
    src.write_text(GOOD)
    for args, expect in ((["--types", "1=basalt"], "basalt"), (["--format", "vtk"], "--format 'vtk'"),
                         (["--scale", "0"], "--scale"), (["--columns", "r,x,y,z", "--format", "lammps-data"],
                                                         "--columns")):
        r = run("import", src, "--deck", work / "bed.toml", "-o", tmp_path / "bed.h5", *args)
        assert r.returncode == 2 and expect in r.stderr, (args, r.stderr)
    assert not (tmp_path / "bed.h5").exists()
