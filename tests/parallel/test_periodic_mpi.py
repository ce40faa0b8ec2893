"""Periodic sides (box.periodic) under mpiexec: 1 process (parallel.reproducible) and 2 ranks write
the same file, with the two slabs across the periodic axis (each the other's neighbour on both
sides) or along it (one rank across the periodic axis, its own neighbour), and a checkpoint of 2
ranks restarts on 1."""
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers.decks import MPI_BED
from test_mpi import CLI, MPIEXEC, run  # noqa: F401  (MPIEXEC: the module's skip)
from test_reproducible import EXACT, assert_same_files

pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install -e '.[mpi]')")


@pytest.mark.parametrize("axes", ['["x"]', '["y"]', '["x", "y"]'])
def test_periodic_deposit_on_one_and_two_ranks_writes_the_same_file(axes, tmp_path):
    """MPI_BED's box is longer in x: 2 ranks are two slabs across x (x periodic: the slabs meet
    across the seam too; y periodic: each slab spans the periodic axis alone)."""
    (tmp_path / "bed.toml").write_text(_deck(axes))
    for ranks, name in ((1, "one.h5"), (2, "two.h5")):
        r = run(CLI + ["deposit", "bed.toml", "-o", name, "-q"], ranks, tmp_path)
        assert r.returncode == 0, r.stdout + r.stderr
    assert _seam_contacts(tmp_path / "two.h5", axes) > 5
    assert_same_files(tmp_path / "one.h5", tmp_path / "two.h5")


def _deck(axes):
    """MPI_BED stacked grain by grain (the default deposit.method): a bed in contact from the start,
    across the seams too, relaxed for time.end."""
    return MPI_BED.replace("[box]\n", f"[box]\nperiodic = {axes}\n").replace('method = "fall"\n', "") + EXACT


def _seam_contacts(path, axes):
    """Touching grain pairs across a periodic seam in a file's final state (its pair list)."""
    L = np.array([0.016, 0.012])  # MPI_BED's box
    with h5py.File(path) as f:
        g = f["state"]
        pos, rad, nstart, nj = (g[k][...] for k in ("pos", "rad", "nstart", "nj"))
    n = rad.shape[0]
    rows = np.repeat(np.arange(n), np.diff(nstart[: n + 1]))
    cols = nj[: nstart[n]]
    d = pos[cols] - pos[rows]
    raw = d.copy()
    for a in ("x", "y"):
        if a in axes:
            k = "xy".index(a)
            d[:, k] -= L[k] * np.round(d[:, k] / L[k])
    touch = np.sqrt((d ** 2).sum(1)) < rad[rows] + rad[cols]
    across = np.any(np.abs(raw[:, :2]) > 0.5 * L, axis=1)
    return int(np.sum(touch & across))


@pytest.mark.parametrize("first,second", [(2, 1), (1, 2)])
def test_periodic_checkpoint_restarts_on_another_rank_count(first, second, tmp_path):
    (tmp_path / "bed.toml").write_text(_deck('["x", "y"]'))
    r = run(CLI + ["deposit", "bed.toml", "-o", "full.h5", "-q"], 1, tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    r = run(CLI + ["deposit", "bed.toml", "-o", "part.h5", "-q", "--until", "0.001"], first, tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    r = run(CLI + ["restart", "part.h5.ckpt", "-q"], second, tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert_same_files(tmp_path / "full.h5", Path(tmp_path / "part.h5"))


IMPACT = """
[impact]
bed = "bed.h5"
[materials.projectile]
density = 2700.0
youngs_modulus = 7.0e10
poisson_ratio = 0.33
[projectile]
radius = 1.5e-3
velocity = 5.0
[time]
end = 0.003
[output]
interval = 0.001
checkpoint_wall = 0
[parallel]
reproducible = true
"""


def test_periodic_impact_on_one_and_two_ranks_writes_the_same_file(tmp_path):
    """The projectile's contacts summed over the ranks (x periodic: the slabs meet across the seam)."""
    (tmp_path / "bed.toml").write_text(_deck('["x"]'))
    (tmp_path / "impact.toml").write_text(IMPACT)
    r = run(CLI + ["deposit", "bed.toml", "-o", "bed.h5", "-q"], 1, tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    for ranks, name in ((1, "one.h5"), (2, "two.h5")):
        r = run(CLI + ["impact", "impact.toml", "-o", name, "-q"], ranks, tmp_path)
        assert r.returncode == 0, r.stdout + r.stderr
    with h5py.File(tmp_path / "two.h5") as f:
        assert np.max(np.abs(f["projectile/force"][...])) > 0, "the projectile hit the bed"
    assert_same_files(tmp_path / "one.h5", tmp_path / "two.h5")
