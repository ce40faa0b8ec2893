"""Periodic sides (box.periodic) through the commands: a small periodic deposit and an impact into it,
a restart bitwise, and the refusals (exit status 2, naming the key)."""
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers.decks import TINY_BED

EXE = [sys.executable, "-m", "cratersim.cli"]
PERIODIC_BED = TINY_BED.replace("[box]\n", "[box]\nperiodic = [\"x\", \"y\"]\n")
IMPACT = """
[impact]
bed = "bed.h5"
[projectile]
radius = 1.5e-3
velocity = 5.0
[time]
end = 0.004
[output]
interval = 0.001
checkpoint_wall = 0
"""


def run(*args, cwd):
    return subprocess.run(EXE + [str(a) for a in args], capture_output=True, text=True, cwd=cwd, timeout=900,
                          env=dict(os.environ))


def _state(path):
    with h5py.File(path) as f:
        g = f["state"]
        return {k: g[k][...] for k in g if isinstance(g[k], h5py.Dataset)}


@pytest.fixture(scope="module")
def periodic_bed(tmp_path_factory):
    d = tmp_path_factory.mktemp("periodic")
    (d / "bed.toml").write_text(PERIODIC_BED)
    r = run("deposit", "bed.toml", "-o", "bed.h5", "-q", cwd=d)
    assert r.returncode == 0, r.stdout + r.stderr
    return d


def test_a_periodic_deposit_and_impact_run(periodic_bed):
    d = periodic_bed
    from cratersim import kernels as K
    s = _state(d / "bed.h5")
    L = np.array([0.012, 0.012])
    assert np.all((s["pos"][:, :2] >= 0.0) & (s["pos"][:, :2] <= L))
    assert int(s["ip"][K.IP_WALLS]) == 0b10000 | K.PERIODIC_X | K.PERIODIC_Y, "the floor alone, both axes periodic"
    with h5py.File(d / "bed.h5") as f:
        assert 0.3 < f["bed"].attrs["porosity"] < 0.5
    (d / "impact.toml").write_text(IMPACT)
    r = run("impact", "impact.toml", "-o", "run.h5", "-q", cwd=d)
    assert r.returncode == 0, r.stdout + r.stderr
    s = _state(d / "run.h5")
    assert int(s["ip"][K.IP_WALLS]) & (K.PERIODIC_X | K.PERIODIC_Y) == K.PERIODIC_X | K.PERIODIC_Y
    assert np.all((s["pos"][:, :2] >= 0.0) & (s["pos"][:, :2] <= L))
    with h5py.File(d / "run.h5") as f:
        assert np.max(np.abs(f["projectile/force"][...])) > 0, "the projectile hit the bed"
    r = run("analyse", "run.h5", "-q", cwd=d)
    assert r.returncode == 0, r.stdout + r.stderr


def test_a_periodic_deposit_restarts_bitwise(periodic_bed, tmp_path):
    (tmp_path / "bed.toml").write_text(PERIODIC_BED)
    r = run("deposit", "bed.toml", "-o", "part.h5", "-q", "--until", "0.004", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    r = run("restart", "part.h5.ckpt", "-q", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    a, b = _state(periodic_bed / "bed.h5"), _state(tmp_path / "part.h5")
    assert sorted(a) == sorted(b)
    for k in a:
        assert np.array_equal(a[k], b[k]), k


@pytest.mark.parametrize("value,words", [('["z"]', ["box.periodic", "'z'", '"x" and "y"']),
                                         ('["x", "x"]', ["box.periodic", "twice"]),
                                         ('[1]', ["box.periodic", "list of axes"])])
def test_bad_periodic_axes_exit_2(tmp_path, value, words):
    (tmp_path / "bed.toml").write_text(TINY_BED)
    r = run("check", "bed.toml", "--set", f"box.periodic={value}", cwd=tmp_path)
    msg = r.stdout + r.stderr
    assert r.returncode == 2, msg
    assert "Traceback" not in msg
    for w in words:
        assert w in msg, (w, msg)


def test_a_periodic_edge_shorter_than_two_cells_exits_2(tmp_path):
    (tmp_path / "bed.toml").write_text(TINY_BED.replace("count = 200", "count = 20"))
    r = run("deposit", "bed.toml", "-o", "bed.h5", "--set", "box.size=[0.0045, 0.012, 0.03]",
            "--set", 'box.periodic=["x"]', cwd=tmp_path)
    msg = r.stdout + r.stderr
    assert r.returncode == 2, msg
    assert "box.periodic" in msg and "box.size[0]" in msg and "Traceback" not in msg
    # the same box without the periodic side runs its check
    r = run("check", "bed.toml", "--set", "box.size=[0.0045, 0.012, 0.03]", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr


def test_an_impact_deck_keeps_the_beds_periodic_sides(periodic_bed):
    (periodic_bed / "impact2.toml").write_text(IMPACT)
    r = run("impact", "impact2.toml", "-o", "other.h5", "-q", "--set", 'box.periodic=["x"]', cwd=periodic_bed)
    msg = r.stdout + r.stderr
    assert r.returncode == 2, msg
    assert "box.periodic" in msg and "Traceback" not in msg
