"""The rolling resistance's closed forms as a figure (docs/verification.md): a sphere rolling
on the floor against dv/dt = -(5/7) mu_r g, and a sphere resting on a fixed support sphere,
how far it moved in 40 ms against tan(theta) / (mu_r R* / R), the angle where it should start
to roll.  The scenes are tests/physics/test_rolling.py's.

    python bench/rolling_figure.py [-o docs/rolling_resistance.png]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests"), str(ROOT / "tests" / "physics")]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", type=Path, default=ROOT / "docs" / "rolling_resistance.png")
    a = ap.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import test_rolling as T

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    v0 = 0.1
    for mur in (0.05, 0.1, 0.2):
        sim, m = T._floor_roller(mur, v0)
        t_stop = v0 / (5.0 / 7.0 * mur * T.G)
        ts, vs, ws, xs = T._track(sim, 1.2 * t_stop)
        ax1.plot(ts, vs, lw=2, label=f"mu_r = {mur:g}")
        ax1.plot(ts, np.maximum(0.0, v0 - 5.0 / 7.0 * mur * T.G * ts), "k--", lw=0.8)
        print(f"mu_r {mur}: v at t_stop/2 {np.interp(t_stop / 2, ts, vs):.6f} m/s (closed form {v0 / 2:.6f})")
    ax1.set_xlabel("t (s)")
    ax1.set_ylabel("v (m/s)")
    ax1.set_title("rolling on the floor: v0 - (5/7) mu_r g t (dashed)")
    ax1.legend()
    mur, R = 0.4, 1e-3
    f = np.array([0.5, 0.7, 0.8, 0.9, 0.95, 0.98, 1.02, 1.05, 1.1, 1.2, 1.4])
    for support, Rs in (("grain", 1e-3), ("body", 4e-3)):
        crit = mur * (R * Rs / (R + Rs)) / R
        moved = []
        for k in f:
            sim, p = T._on_support(k * crit, mur, support, R, Rs)
            moved.append(T._moved(sim, p, 0.04) / R)
        ax2.semilogy(f, moved, "o-", label=f"on a fixed {support}, R_s = {Rs * 1e3:g} mm")
        print(support, " ".join(f"{k:g}:{d:.3g}" for k, d in zip(f, moved)))
    ax2.axvline(1.0, color="k", lw=0.8, ls="--")
    ax2.set_xlabel("tan(theta) / (mu_r R* / R)")
    ax2.set_ylabel("displacement in 40 ms / R")
    ax2.set_title(f"resting on a support sphere, mu_r = {mur:g}")
    ax2.legend()
    fig.tight_layout()
    fig.savefig(a.output, dpi=110)
    print(f"wrote {a.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
