"""JKR adhesion's closed forms as a figure (docs/verification.md): the force-displacement curve
of a pair pulled apart at a fixed speed against JKR's (pull-off force 3/2 pi gamma R*, break at
-5/9 of it), and the rebound speed of a head-on collision without dashpot against
sqrt(v^2 - v_s^2), v_s = sqrt(2 W / m*).  The scenes are tests/physics/test_cohesion.py's.

    python bench/cohesion_figure.py [-o docs/cohesion.png]
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests"), str(ROOT / "tests" / "physics")]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", type=Path, default=ROOT / "docs" / "cohesion.png")
    a = ap.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import test_cohesion as T
    from helpers.scenes import sphere_mass

    reff, est, gam = 0.5 * T.R, T._estar(), T.GAMMA
    cf = T.jkr_closed_forms(reff, est, gam)
    dc = abs(cf["d_c"])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    # the pull: from 3 |d_c| of overlap to beyond the break, at a fixed speed
    dt = 1e-6
    v = dc / (2000 * dt)
    sim = T._pair(-v, -3.0 * dc, fixed=True)
    sim.set_dt(dt)
    ds, fs = [], []
    for _ in range(8500):
        sim.advance(1)
        ds.append(T._overlap(sim))
        fs.append(float(sim.by_id("frc")[1, 0]))
    ds, fs = np.array(ds), np.array(fs)
    held = fs != 0.0
    last = int(np.flatnonzero(held)[-1])
    dd = np.linspace(cf["d_c"], 3.0 * dc, 400)
    ax1.plot(dd / dc, T.jkr_force_at(dd, reff, est, gam) / cf["Fc"], "k-", lw=3, alpha=0.3, label="JKR")
    ax1.plot(ds / dc, fs / cf["Fc"], "C0.", ms=1.5, label="cratersim, pulled apart")
    ax1.axhline(-1.0, color="k", lw=0.6, ls="--")
    ax1.axhline(-5.0 / 9.0, color="k", lw=0.6, ls=":")
    ax1.axvline(-1.0, color="k", lw=0.6, ls=":")
    ax1.set_xlabel("overlap / |d_c|")
    ax1.set_ylabel("normal force / F_c")
    ax1.set_title("pull-off: F_c = 3/2 pi gamma R*, break at d_c")
    ax1.legend()
    print(f"pull-off: largest tension {-fs.min() / cf['Fc']:.8f} F_c; breaks between overlaps "
          f"{ds[last] / dc:.6f} and {ds[last + 1] / dc:.6f} |d_c| at {fs[last] / cf['Fc']:.4f} F_c "
          f"(F_c = {cf['Fc']:.6g} N, d_c = {cf['d_c']:.6g} m)")
    # the collisions
    m = sphere_mass(T.R, T.SOFT["density"])
    vs = math.sqrt(2.0 * cf["W"] / (0.5 * m))
    f = np.array([0.5, 0.8, 0.95, 1.02, 1.05, 1.1, 1.3, 1.6, 2.0, 3.0])
    out = []
    for k in f:
        sim, vout, e0, e1, ms = T._collide(k * vs)
        out.append(vout / vs if e1["contacts"] == 0 else 0.0)
    ff = np.linspace(0.0, 3.0, 600)
    ax2.plot(ff, np.sqrt(np.maximum(ff * ff - 1.0, 0.0)), "k-", lw=3, alpha=0.3, label="sqrt(v^2 - v_s^2)")
    ax2.plot(f, out, "C1o", label="cratersim (0: stuck)")
    ax2.set_xlabel("impact speed / v_s")
    ax2.set_ylabel("rebound speed / v_s")
    ax2.set_title(f"head-on, no dashpot: v_s = {vs * 1e3:.2f} mm/s")
    ax2.legend()
    print(f"v_s = {vs:.6g} m/s (W = {cf['W']:.6g} J); rebound / v_s: "
          + " ".join(f"{k:g}:{o:.4f}({math.sqrt(max(k * k - 1.0, 0.0)):.4f})" for k, o in zip(f, out)))
    fig.tight_layout()
    fig.savefig(a.output, dpi=110)
    print(f"wrote {a.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
