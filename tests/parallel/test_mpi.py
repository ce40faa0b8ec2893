"""The same physics on 1 and 2 MPI ranks (run under mpiexec -n 2 from here).

Serial and parallel runs agree by particle id (positions to round-off over a horizon short
enough for chaos not to matter, contact counts equal); no grain is lost or duplicated over
many migrations; checkpoints restart on another rank count; a failing rank aborts the job.
"""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers.decks import MPI_BED as DECK

HERE = Path(__file__).parent
SCENE = HERE / "mpi_scene.py"
BIN = Path(sys.executable).parent
MPIEXEC = shutil.which("mpiexec", path=str(BIN)) or shutil.which("mpiexec")

pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install -e '.[mpi]')")


def _env():
    env = dict(os.environ)
    for k in list(env):
        if k.startswith(("PMI_", "OMPI_", "PMIX_")):
            del env[k]
    return env


def run(args, ranks, cwd, timeout=600, env=None):
    cmd = ([MPIEXEC, "-n", str(ranks)] if ranks > 1 else []) + [str(a) for a in args]
    extra = env or {}
    env = _env()
    if ranks > 2:
        env["NUMBA_NUM_THREADS"] = "1"  # more ranks than cores on a CI machine
    env.update(extra)
    return subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=timeout, env=env)


def scene(name, steps, ranks, tmp):
    out = tmp / f"{name}_{ranks}.npz"
    r = run([sys.executable, SCENE, name, steps, out], ranks, tmp)
    assert r.returncode == 0, r.stdout + r.stderr
    return np.load(out)


@pytest.mark.parametrize("name,steps,ranks", [("pile", 2000, 2), ("body", 3000, 2), ("body", 3000, 4),
                                              ("pile_roll", 2000, 2), ("body_roll", 3000, 2),
                                              ("pile_coh", 2000, 2), ("body_coh", 3000, 2)])
def test_one_and_n_ranks_agree_by_id(name, steps, ranks, tmp_path):
    """2 ranks: two slabs; 4 ranks: 2 x 2 bricks (ghosts through edges and corners); _roll:
    with rolling resistance; _coh: with JKR adhesion."""
    a = scene(name, steps, 1, tmp_path)
    b = scene(name, steps, ranks, tmp_path)
    assert int(a["roll"]) == int(b["roll"]) == int(name.endswith("_roll"))
    assert int(a["coh"]) == int(b["coh"]) == int(name.endswith("_coh"))
    assert int(b["ranks"]) == ranks and int(a["ranks"]) == 1
    assert np.array_equal(a["pid"], np.arange(a["pid"].shape[0]))
    assert np.array_equal(b["pid"], a["pid"])
    assert int(b["migrated"]) > 0  # grains did change owner
    assert np.abs(a["pos"] - b["pos"]).max() < 1e-9  # m; grains of radius 1 mm
    assert np.abs(a["vel"] - b["vel"]).max() < 1e-6
    assert np.array_equal(a["cpg"], b["cpg"])
    assert int(a["contacts"]) == int(b["contacts"]) > 100
    assert float(b["e1"]) == pytest.approx(float(a["e1"]), rel=1e-9)
    if name.startswith("body"):
        assert np.allclose(a["bpos"], b["bpos"], rtol=0, atol=1e-10)
        assert np.allclose(a["bvel"], b["bvel"], rtol=0, atol=1e-7)
        assert np.abs(a["bfrc"]).max() > 0  # the projectile is in contact across the cut


def test_grains_exactly_on_the_rank_cut(tmp_path):
    a = scene("edge", 3000, 1, tmp_path)
    b = scene("edge", 3000, 2, tmp_path)
    assert np.array_equal(b["pid"], np.arange(12))
    assert int(a["contacts"]) == int(b["contacts"])
    r = 1e-3
    x = b["pos"][:11, 0] - 0.012
    # the pressed row spread (it started 1.99 r apart), the grain on the cut stayed on it
    assert x[0] < -5 * 1.99 * r - 0.1 * r and x[10] > 5 * 1.99 * r + 0.1 * r
    assert abs(x[5]) < 1e-12
    # the dropped grain hit the grain on the cut and bounced (it started at z = 3.2 r, falling)
    assert b["pos"][11, 2] > 3.2 * r and abs(b["pos"][11, 0] - 0.012) < 1e-12
    assert np.abs(a["pos"] - b["pos"]).max() < 1e-12
    assert np.abs(a["vel"] - b["vel"]).max() < 1e-9


def test_no_grain_lost_or_duplicated_over_many_migrations(tmp_path):
    a = scene("gas", 8000, 1, tmp_path)
    b = scene("gas", 8000, 2, tmp_path)
    assert int(b["migrated"]) > 100
    assert np.array_equal(b["pid"], np.arange(400))
    assert np.all(np.isfinite(b["pos"]))
    # fast grains in a dilute gas: every collision amplifies the round-off of the other sum
    # order across the cut (5.9e-6 m after 8000 steps on one CPU, under 1e-6 on another; the
    # same on both for stops 4 and 5's kernels), while a force lost or doubled at the cut
    # changes whole collisions (deviations of the order of a radius): 0.1 radius tells them apart
    assert np.abs(a["pos"] - b["pos"]).max() < 1e-4


def test_failing_rank_aborts_the_job(tmp_path):
    r = run([sys.executable, SCENE, "fail", 400, tmp_path / "x.npz"], 2, tmp_path, timeout=180)
    assert r.returncode != 0
    assert "rank 1 fails on purpose" in r.stderr
    assert "[rank 1]" in r.stderr


def test_stability_guard_under_mpi_stops_every_rank(tmp_path):
    r = run([sys.executable, SCENE, "blowup", 2000, tmp_path / "x.npz"], 2, tmp_path, timeout=180)
    assert r.returncode == 3, (r.returncode, r.stderr)
    assert "stability guard" in r.stderr and ", rank " in r.stderr
    assert r.stderr.count("stability guard") == 1, r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "x.npz").exists()


CLI = [sys.executable, "-m", "cratersim.cli"]


def _by_id(path, name):
    with h5py.File(path) as f:
        g = f["state"]
        a = g[name][...]
        out = np.empty_like(a)
        out[g["pid"][...]] = a
        return out


def test_deposit_under_mpiexec_matches_serial(tmp_path):
    (tmp_path / "bed.toml").write_text(DECK)
    r1 = run(CLI + ["deposit", "bed.toml", "-o", "one.h5"], 1, tmp_path)
    assert r1.returncode == 0, r1.stderr
    r2 = run(CLI + ["deposit", "bed.toml", "-o", "two.h5"], 2, tmp_path)
    assert r2.returncode == 0, r2.stderr
    # rank 0 alone speaks: the summary table once
    assert r2.stdout.count("deposit:") == 1, r2.stdout
    assert not list(tmp_path.glob("*.part")) and not list(tmp_path.glob("*.ckpt"))
    p1, p2 = _by_id(tmp_path / "one.h5", "pos"), _by_id(tmp_path / "two.h5", "pos")
    assert np.abs(p1 - p2).max() < 1e-9
    with h5py.File(tmp_path / "one.h5") as a, h5py.File(tmp_path / "two.h5") as b:
        assert a["snapshots/pos"].shape == b["snapshots/pos"].shape
        assert np.allclose(a["energy/total"][...], b["energy/total"][...], rtol=1e-9, atol=0)


@pytest.mark.parametrize("first,second", [(2, 1), (1, 2)])
def test_restart_on_another_rank_count(first, second, tmp_path):
    (tmp_path / "bed.toml").write_text(DECK)
    r = run(CLI + ["deposit", "bed.toml", "-o", "ref.h5", "-q"], 1, tmp_path)
    assert r.returncode == 0, r.stderr
    r = run(CLI + ["deposit", "bed.toml", "-o", "run.h5", "-q", "--until", "0.006"], first, tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "run.h5.ckpt").exists()
    r = run(CLI + ["restart", "run.h5.ckpt", "-q"], second, tmp_path)
    assert r.returncode == 0, r.stderr
    pa, pb = _by_id(tmp_path / "ref.h5", "pos"), _by_id(tmp_path / "run.h5", "pos")
    assert np.abs(pa - pb).max() < 1e-9
    with h5py.File(tmp_path / "ref.h5") as a, h5py.File(tmp_path / "run.h5") as b:
        assert a["snapshots/time"].shape == b["snapshots/time"].shape
        assert np.allclose(a["energy/total"][...], b["energy/total"][...], rtol=1e-9, atol=0)


def test_bad_deck_under_mpiexec_exits_2_with_one_message(tmp_path):
    (tmp_path / "bad.toml").write_text(DECK.replace("count = 300", "count = -3"))
    r = run(CLI + ["deposit", "bad.toml", "-o", "x.h5"], 2, tmp_path, timeout=120)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert r.stderr.count("particles.count") == 1, r.stderr
    assert "Traceback" not in r.stderr


def test_serial_run_never_loads_mpi(tmp_path):
    code = ("import sys; from cratersim.parallel.comm import world; c = world(); "
            "print(c.size, 'mpi4py' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env())
    assert r.stdout.split() == ["1", "False"], r.stdout + r.stderr


@pytest.fixture(scope="module")
def small_bed(tmp_path_factory):
    from cratersim.verify.workprecision import SMALL_BED
    d = tmp_path_factory.mktemp("mpibed")
    (d / "bed.toml").write_text(SMALL_BED)
    r = run(CLI + ["deposit", "bed.toml", "-o", "bed.h5", "-q"], 1, d)
    assert r.returncode == 0, r.stderr
    return d


def test_impact_across_ranks_and_restart_2_to_1(small_bed):
    """The projectile meets grains of both ranks; a 2-rank run stopped halfway finishes on 1."""
    from cratersim.verify.workprecision import SMALL_IMPACT
    d = small_bed
    (d / "impact.toml").write_text(SMALL_IMPACT.format(bed="bed.h5"))
    r = run(CLI + ["impact", "impact.toml", "-o", "one.h5", "-q"], 1, d)
    assert r.returncode == 0, r.stderr
    r = run(CLI + ["impact", "impact.toml", "-o", "two.h5", "-q", "--until", "0.004"], 2, d)
    assert r.returncode == 0, r.stderr
    r = run(CLI + ["restart", "two.h5.ckpt", "-q"], 1, d)
    assert r.returncode == 0, r.stderr
    with h5py.File(d / "one.h5") as a, h5py.File(d / "two.h5") as b:
        pa, pb = a["projectile/pos"][...], b["projectile/pos"][...]
        assert pa.shape == pb.shape
        # the projectile sinks through the bed and slows: a chaotic granular flow, so compare
        # to a fraction of a grain radius, the energy budget to 1e-3 of the impact energy
        assert np.abs(pa - pb).max() < 1e-4
        assert b.attrs["energy_error"] == pytest.approx(a.attrs["energy_error"], abs=1e-3)
        na = int(np.sum(~np.isnan(a["ejecta/launch_time"][...])))
        nb = int(np.sum(~np.isnan(b["ejecta/launch_time"][...])))
        assert na > 10 and abs(na - nb) <= max(2, na // 10)
