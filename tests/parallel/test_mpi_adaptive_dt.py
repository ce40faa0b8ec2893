"""The adaptive time step under MPI (kernels.DT_*, parallel/engine.py): every rank takes the
least of the ranks' targets at the same step, so 1 and 2 ranks change dt at the same steps to
the same values (to the round-off by which MPI runs differ from serial ones, issue #27) and
end at the same step and time."""
import sys

import numpy as np
import pytest

from test_mpi import HERE, MPIEXEC, run

pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install -e '.[mpi]')")


def _scene(ranks, steps, tmp):
    out = tmp / f"adaptive_{ranks}.npz"
    r = run([sys.executable, HERE / "mpi_adaptive_scene.py", steps, out], ranks, tmp)
    assert r.returncode == 0, r.stdout + r.stderr
    return np.load(out)


def test_one_and_two_ranks_change_dt_at_the_same_steps(tmp_path):
    a = _scene(1, 1600, tmp_path)
    b = _scene(2, 1600, tmp_path)
    assert int(a["ranks"]) == 1 and int(b["ranks"]) == 2
    sa, sb = a["seq"], b["seq"]
    assert sa.shape[0] >= 3, "the scene must change dt"
    assert sa.shape == sb.shape
    assert np.array_equal(sa[:, 0], sb[:, 0]), "the same steps"
    assert np.allclose(sa[:, 1], sb[:, 1], rtol=1e-9, atol=0), "the same dt"
    assert int(a["steps"]) == int(b["steps"]) == 1600
    assert float(b["time"]) == pytest.approx(float(a["time"]), rel=1e-12)
    assert np.abs(a["pos"] - b["pos"]).max() < 1e-9
    assert np.allclose(a["bpos"], b["bpos"], rtol=0, atol=1e-10)
