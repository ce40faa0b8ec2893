"""`cratersim demo` (the README's main job) runs end to end on the built-in scene."""
import json
import subprocess
import sys

import h5py


def test_demo_runs(tmp_path):
    r = subprocess.run([sys.executable, "-m", "cratersim.cli", "demo", "-d", str(tmp_path / "demo"), "-q"],
                       capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stdout + r.stderr
    d = tmp_path / "demo"
    for f in ("bed.h5", "run.h5", "run.xdmf", "impact.toml", "analysis/summary.json"):
        assert (d / f).exists(), f
    s = json.loads((d / "analysis" / "summary.json").read_text())
    run = s["runs"][0] if "runs" in s else s
    assert run["transient_radius"] > 0
    with h5py.File(d / "run.h5") as f:
        assert abs(f.attrs["energy_error"]) < 0.01
    # a second demo into the same folder is refused without --force
    r = subprocess.run([sys.executable, "-m", "cratersim.cli", "demo", "-d", str(d), "-q"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--force" in r.stdout + r.stderr
