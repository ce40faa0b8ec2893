"""End to end: `cratersim impact` with projectile.height, a steel ball of ten grain radii dropped
onto a deposited bed: its recorded flight is the closed-form fall, v^2 = v0^2 + 2 g (z0 - z),
it first touches the bed when its lowest point reaches the grains' touching level (the
surface it was dropped the height above, as the grains lie just before), and /impact holds
the speed at the surface and the fall's time."""
import math
import subprocess
import sys

import h5py
import numpy as np
import pytest

EXE = [sys.executable, "-m", "cratersim.cli"]

BED = """
[box]
size = [0.024, 0.024, 0.03]
[particles]
radius = 1.0e-3
count = 200
material = "quartz"
seed = 3
[materials.quartz]
density = 2650.0
youngs_modulus = 1.0e9
poisson_ratio = 0.17
[materials.steel]
density = 7800.0
youngs_modulus = 2.0e11
poisson_ratio = 0.3
[time]
end = 0.05
[output]
interval = 0.01
checkpoint_wall = 0
[deposit]
settle_speed = 0.02
"""

H, V0, A, G = 0.01, 0.2, 0.01, 9.8
DROP = f"""
[impact]
bed = "bed.h5"
[projectile]
radius = {A}
material = "steel"
velocity = {V0}
height = {H}
[time]
end = 0.0300
[output]
interval = 0.029
energy_interval = 2e-5
checkpoint_wall = 0
"""


def run(*args, cwd):
    return subprocess.run(EXE + [str(a) for a in args], capture_output=True, text=True, cwd=cwd, timeout=900)


@pytest.mark.slow
def test_a_dropped_steel_ball_falls_its_height_onto_the_bed(tmp_path):
    (tmp_path / "bed.toml").write_text(BED)
    (tmp_path / "drop.toml").write_text(DROP)
    r = run("deposit", "bed.toml", "-o", "bed.h5", "-q", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    r = run("impact", "drop.toml", "-o", "run.h5", "-q", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    w = math.sqrt(V0 ** 2 + 2 * G * H)
    t_fall = 2 * H / (w + V0)
    with h5py.File(tmp_path / "run.h5") as f:
        a = f["impact"].attrs
        assert a["velocity"] == pytest.approx(w, rel=1e-12) and a["fall_time"] == pytest.approx(t_fall, rel=1e-12)
        assert a["drop_height"] == H and a["start_velocity"] == V0 and a["angle"] == 0.0
        m = float(a["mass"])
        assert m == pytest.approx(4 / 3 * math.pi * A ** 3 * 7800.0, rel=1e-12)
        z_start = float(a["surface_top"]) + A + H
        centre = np.asarray(a["impact_point"], dtype=float)
        p = f["projectile"]
        t, pos, vel, frc = p["time"][...], p["pos"][...], p["vel"][...], p["force"][...]
        ts = f["snapshots/time"][...]
        k = int(np.argmin(np.abs(ts - 0.029)))
        gpos, grad = f["snapshots/pos"][k], f["grains/radius"][...]
        ts = float(ts[k])
    assert 0.0285 < ts < t_fall
    free = np.all(frc[:, :2] == 0.0, axis=1) & (frc[:, 2] == -m * G)
    i = int(np.argmin(free))
    assert i > 100 and np.all(free[:i]), "free flight, then contact"
    # the flight: uniform acceleration from the start
    tf = t[:i]
    assert np.allclose(pos[:i, 2], z_start - V0 * tf - 0.5 * G * tf ** 2, rtol=0, atol=1e-9)
    assert np.allclose(vel[:i, 2], -(V0 + G * tf), rtol=0, atol=1e-9)
    assert vel[i - 1, 2] ** 2 == pytest.approx(V0 ** 2 + 2 * G * (z_start - pos[i - 1, 2]), rel=1e-9)
    # the first contact: when the lowest point reaches the touching level of the grains as they
    # lie just before (a bed still settling at deposit.settle_speed sinks by some 0.1 mm during
    # the fall; the level at t = 0, the surface it was dropped onto, gives t_fall)
    from cratersim.stages.impact import touch_level
    level = touch_level(gpos, grad, A, centre[0], centre[1], default=np.nan)
    d = z_start - V0 * ts - 0.5 * G * ts ** 2 - A - level  # the lowest point's height above it
    w_s = V0 + G * ts
    t_pred = ts + 2 * d / (w_s + math.sqrt(w_s ** 2 + 2 * G * d))
    assert t_fall <= t_pred < t_fall + 1e-3
    slack = 1e-5  # the grains' own motion over the last 0.2 ms
    assert t[i - 1] <= t_pred + slack and t[i] >= t_pred - slack
    assert -vel[i - 1, 2] <= w + G * (t_pred - t_fall) + 1e-9
