"""parallel.reproducible: one deck, one answer, bitwise, on any number of ranks and threads.

The MPI engine orders the grains of a cell by particle id, books a pair's dissipation on the
rank that owns its row grain, sums the projectile's contacts exactly rounded (math.fsum) and
builds a scattered state's lists at the positions of the last build, so that 1 process (with
parallel.reproducible), 2 ranks (two slabs) and 4 ranks (2 x 2 bricks) give the same bits,
through a deposit, an impact and restarts across rank counts.
"""
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers.decks import MPI_BED
from test_mpi import CLI, MPIEXEC, SCENE, run  # noqa: F401  (MPIEXEC: the module's skip)

pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install -e '.[mpi]')")

EXACT = "\n[parallel]\nreproducible = true\n"


def exact_scene(name, steps, ranks, tmp, threads=None):
    out = tmp / f"{name}_{ranks}_{threads}.npz"
    env_threads = {} if threads is None else {"NUMBA_NUM_THREADS": str(threads)}
    r = run([sys.executable, SCENE, name, steps, out, "exact"], ranks, tmp, env=env_threads)
    assert r.returncode == 0, r.stdout + r.stderr
    return np.load(out)


def assert_same_bits(a, b):
    keys = [k for k in a.files if k not in ("ranks", "migrated", "rebuilds")]
    bad = [k for k in keys if not np.array_equal(a[k], b[k])]
    assert bad == [], bad


@pytest.mark.parametrize("name,steps", [("body", 1200), ("pile", 1500), ("body_roll", 1200)])
def test_one_two_and_four_ranks_give_the_same_bits(name, steps, tmp_path):
    one = exact_scene(name, steps, 1, tmp_path, threads=1)
    two = exact_scene(name, steps, 2, tmp_path, threads=1)
    assert int(two["migrated"]) > 0  # grains changed owner
    assert_same_bits(one, two)
    if name == "body":
        assert np.abs(one["bfrc"]).max() > 0  # the projectile touches grains of both ranks
        assert_same_bits(one, exact_scene(name, steps, 4, tmp_path, threads=1))
        assert_same_bits(one, exact_scene(name, steps, 1, tmp_path, threads=2))


def _datasets(path):
    out = {}
    with h5py.File(path) as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and obj.dtype.kind in "fiu":
                out[name] = obj[()]
        f.visititems(visit)
    # ip's flags slot records this process's thread count (one thread or several), nothing else
    from cratersim.kernels import IP_FLAGS
    out["state/ip"] = np.delete(out["state/ip"], IP_FLAGS)
    return out


def assert_same_files(a, b):
    da, db = _datasets(a), _datasets(b)
    assert sorted(da) == sorted(db)
    assert len(da) > 20
    # (never-launched grains' ejecta rows are NaN: equal where both are)
    bad = [k for k in da if not np.array_equal(da[k], db[k], equal_nan=da[k].dtype.kind == "f")]
    assert bad == [], bad


def test_deposit_serial_and_two_ranks_write_the_same_file(tmp_path):
    (tmp_path / "bed.toml").write_text(MPI_BED + EXACT)
    for ranks, name in ((1, "one.h5"), (2, "two.h5")):
        r = run(CLI + ["deposit", "bed.toml", "-o", name, "-q"], ranks, tmp_path)
        assert r.returncode == 0, r.stderr
    assert_same_files(tmp_path / "one.h5", tmp_path / "two.h5")


def test_small_bed_through_settling_on_one_and_four_ranks(tmp_path):
    """inputs/bed_small.toml (3,300 grains, placed and relaxed until settled): 2 x 2 bricks."""
    deck = Path(__file__).resolve().parents[2] / "inputs" / "bed_small.toml"
    (tmp_path / "bed.toml").write_text(deck.read_text() + EXACT)
    for ranks, name in ((1, "one.h5"), (4, "four.h5")):
        r = run(CLI + ["deposit", "bed.toml", "-o", name, "-q"], ranks, tmp_path)
        assert r.returncode == 0, r.stderr
    with h5py.File(tmp_path / "one.h5") as f:
        assert bool(f["bed"].attrs["settled"])  # it met the settling criterion
    assert_same_files(tmp_path / "one.h5", tmp_path / "four.h5")


@pytest.fixture(scope="module")
def exact_impact(tmp_path_factory):
    """The small bed (serial), and the small impact on one process with parallel.reproducible."""
    from cratersim.verify.workprecision import SMALL_BED, SMALL_IMPACT
    d = tmp_path_factory.mktemp("exact")
    (d / "bed.toml").write_text(SMALL_BED)
    r = run(CLI + ["deposit", "bed.toml", "-o", "bed.h5", "-q"], 1, d)
    assert r.returncode == 0, r.stderr
    (d / "impact.toml").write_text(SMALL_IMPACT.format(bed="bed.h5") + EXACT)
    r = run(CLI + ["impact", "impact.toml", "-o", "one.h5", "-q"], 1, d)
    assert r.returncode == 0, r.stderr
    return d


def _runs(d, steps):
    for args, ranks in steps:
        r = run(CLI + args, ranks, d)
        assert r.returncode == 0, (args, r.stderr)


def test_impact_on_two_ranks_and_a_restart_2_to_1_give_the_same_file(exact_impact):
    d = exact_impact
    _runs(d, [(["impact", "impact.toml", "-o", "two.h5", "-q"], 2),
              (["impact", "impact.toml", "-o", "r21.h5", "-q", "--until", "0.005"], 2),
              (["restart", "r21.h5.ckpt", "-q"], 1)])
    for other in ("two.h5", "r21.h5"):
        assert_same_files(d / "one.h5", d / other)


@pytest.mark.slow
def test_impact_on_four_ranks_and_a_restart_1_to_2_give_the_same_file(exact_impact):
    d = exact_impact
    _runs(d, [(["impact", "impact.toml", "-o", "four.h5", "-q"], 4),
              (["impact", "impact.toml", "-o", "r12.h5", "-q", "--until", "0.005"], 1),
              (["restart", "r12.h5.ckpt", "-q"], 2)])
    for other in ("four.h5", "r12.h5"):
        assert_same_files(d / "one.h5", d / other)
