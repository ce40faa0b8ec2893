"""ParaView itself (pvbatch under xvfb-run) loads every snapshot of the sidecar: all grains with
radius, velocity and id, and the projectile, at the stored positions (slow; skipped without
ParaView: `apt-get install paraview xvfb`)."""
import json
import shutil
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest

from cratersim.analysis import synthetic
from cratersim.io.xdmf import write_xdmf

SCRIPT = Path(__file__).with_name("paraview_open.py")

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(shutil.which("pvbatch") is None or shutil.which("xvfb-run") is None,
                                 reason="needs ParaView's pvbatch and xvfb-run")]


def test_paraview_loads_every_snapshot_with_both_readers(tmp_path):
    p = tmp_path / "run.h5"
    synthetic.write_synthetic_impact(p, n_side=10, nz=5, crater_radius=5.0, n_snapshots=6)
    with h5py.File(p, "a") as f:  # the last snapshot written twice, as a run's end does
        s = f["snapshots"]
        for name in ("time", "step", "pos", "vel"):
            d = s[name][...]
            del s[name]
            s.create_dataset(name, data=np.concatenate([d, d[-1:]]), chunks=(1,) + d.shape[1:] if d.ndim > 1 else None)
    x = write_xdmf(p)
    r = subprocess.run(["xvfb-run", "-a", "pvbatch", str(SCRIPT), str(x), "--all"], capture_output=True, text=True,
                       timeout=600, cwd=tmp_path)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("PARAVIEW_REPORT ")]
    assert line, r.stdout[-3000:] + r.stderr[-3000:]
    rep = json.loads(line[0].split(" ", 1)[1])
    with h5py.File(p, "r") as f:
        times = f["snapshots/time"][:-1]
        pos = f["snapshots/pos"][:-1]
        n = f["grains/id"].shape[0]
    for reader in ("XDMFReader", "Xdmf3ReaderS"):
        res = rep[reader]
        assert "error" not in res, res
        assert res["times"] == pytest.approx(times.tolist(), rel=1e-12), reader
        assert len(res["at"]) == len(times)
        for k, (t, blocks) in enumerate(sorted(res["at"].items(), key=lambda kv: float(kv[0]))):
            counts = sorted(b[0] for b in blocks.values())
            assert counts == [1, n], (reader, t, blocks)
            grains = next(b for b in blocks.values() if b[0] == n)
            proj = next(b for b in blocks.values() if b[0] == 1)
            assert grains[1] == ["id", "radius", "velocity"], (reader, t)
            assert proj[1] == ["radius", "velocity"], (reader, t)
            ok = np.all(np.isfinite(pos[k]), axis=1)  # grains that left the box are nan in the file
            assert grains[2] == pytest.approx(pos[k][ok].mean(axis=0).tolist(), rel=1e-9, abs=1e-12), (reader, t)
        means = [next(b for b in blocks.values() if b[0] == n)[2][2] for _, blocks in res["at"].items()]
        assert len(set(means)) == len(means), "each time shows its own snapshot"
