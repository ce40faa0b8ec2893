"""Periodic sides (box.periodic) against mechanics, as a figure (docs/verification.md): a collision
across the seam against the same collision in the middle of the box, a grain sliding on a
frictionless floor across the seam ten times against (x0 + v t) mod L, and the total momentum of
a periodic gas through contacts across the seams.  The scenes are tests/physics/test_periodic_seam.py's.

    python bench/periodic_figure.py [-o docs/periodic.png]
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
    ap.add_argument("-o", "--output", type=Path, default=ROOT / "docs" / "periodic.png")
    a = ap.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import test_periodic_seam as T
    from helpers.scenes import make_deck, make_simulation

    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(15, 4))
    # 1. the collision across the corner of both seams and in the middle
    shift = np.array([0.5 * T.BOX[0], 0.5 * T.BOX[1], 0.0])
    mid, seam = T._pair(np.zeros(3), ("x", "y"), 0.5), T._pair(shift, ("x", "y"), 0.5)
    ts, vm, vs = [], [], []
    for _ in range(100):
        for sim in (mid, seam):
            sim.advance(25)
        ts.append(mid.step * T.DT)
        vm.append(mid.by_id("vel")[0])
        vs.append(seam.by_id("vel")[0])
    ts, vm, vs = np.array(ts), np.array(vm), np.array(vs)
    for k, c in zip(range(3), "xyz"):
        ax1.plot(ts * 1e3, vm[:, k], lw=3, alpha=0.4, label=f"v_{c}, in the middle")
        ax1.plot(ts * 1e3, vs[:, k], "k--", lw=1, label=f"v_{c}, across the seams" if k == 0 else None)
    err = np.abs(vs - vm).max() / np.abs(vm).max()
    print(f"collision across the seams: largest velocity difference {err:.2e} of the largest velocity")
    ax1.set_xlabel("t (ms)")
    ax1.set_ylabel("grain 0's velocity (m/s)")
    ax1.set_title(f"a collision across both seams (dashed) and in the middle\n(mu = 0.5, e = 0.6; largest difference {err:.1e})")
    ax1.legend(fontsize=7)
    # 2. a grain sliding across the x seam ten times
    v, R, L = 0.5, T.R, T.BOX[0]
    deck = make_deck(material=T.SOFT, radius=R, count=1, box=T.BOX, restitution=0.5, friction=0.0, walls=True,
                     wall_friction=0.0, wall_restitution=0.5, g=9.8, periodic=("x",))
    x0 = 0.3 * L
    sim = make_simulation(deck, np.array([[x0, 0.5 * T.BOX[1], R]]), np.array([R]), vel=np.array([[v, 0.0, 0.0]]))
    sim.set_dt(T.DT)
    steps = int(math.ceil(10.2 * L / v / T.DT))
    ts, xs = [], []
    for _ in range(400):
        sim.advance(steps // 400)
        ts.append(sim.step * T.DT)
        xs.append(float(sim.state.pos[0, 0]))
    ts = np.array(ts)
    ax2.plot(ts, np.array(xs) * 1e3, lw=3, alpha=0.4, label="x (wrapped)")
    ax2.plot(ts, ((x0 + v * ts) % L) * 1e3, "k--", lw=1, label="(x0 + v t) mod Lx")
    dev = np.abs(np.array(xs) - (x0 + v * ts) % L)
    dev = np.minimum(dev, L - dev).max()
    print(f"sliding grain: {int((x0 + v * ts[-1]) // L)} crossings, vx - v = {float(sim.state.vel[0, 0]) - v:g}, "
          f"largest |x - (x0 + v t) mod L| {dev:.2e} m")
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("x (mm)")
    ax2.set_title(f"sliding on a frictionless floor, x periodic:\n{int((x0 + v * ts[-1]) // L)} crossings, "
                  f"speed exact, largest deviation {dev:.1e} m")
    ax2.legend(fontsize=8, loc="lower right")
    # 3. the momentum of a periodic gas
    rng = np.random.default_rng(4)
    side = np.array([5, 4, 4])
    Lb = np.array(T.BOX)
    idx = np.array([(i, j, k) for i in range(5) for j in range(4) for k in range(4)])
    n = idx.shape[0]
    rad = R * (1.0 + 0.1 * (2 * rng.random(n) - 1))
    pos = (idx + 0.5) * (Lb / side) + 0.05 * R * (2 * rng.random((n, 3)) - 1)
    vel = rng.standard_normal((n, 3))
    vel[:, 2] *= 0.2
    deck = make_deck(material=T.SOFT, radius=R, count=n, box=T.BOX, restitution=0.7, friction=0.5, skin=0.3,
                     radius_spread=0.1, periodic=("x", "y"), walls=False)
    sim = make_simulation(deck, pos, rad, vel=vel)
    sim.set_dt(T.DT)
    m = sim.by_id("mass")
    p0 = (m[:, None] * sim.by_id("vel")).sum(0)
    scale = (m[:, None] * np.abs(sim.by_id("vel"))).sum(0)
    ts, dp, ke = [], [], []
    e0 = sim.energies()["kinetic"]
    for _ in range(120):
        sim.advance(50)
        ts.append(sim.step * T.DT)
        dp.append(np.abs((m[:, None] * sim.by_id("vel")).sum(0) - p0) / scale)
        ke.append(sim.energies()["kinetic"] / e0)
    dp = np.array(dp)
    for k, c in zip(range(3), "xyz"):
        ax3.semilogy(np.array(ts) * 1e3, np.maximum(dp[:, k], 1e-18), label=f"|p_{c} - p_{c}(0)| / sum m |v_{c}|")
    ax3b = ax3.twinx()
    ax3b.plot(np.array(ts) * 1e3, ke, "k:", lw=1)
    ax3b.set_ylabel("kinetic energy / initial (dotted)")
    print(f"periodic gas: largest momentum drift {dp.max():.2e} of sum m|v|; kinetic energy down to {ke[-1]:.3f}")
    ax3.set_xlabel("t (ms)")
    ax3.set_ylabel("momentum drift")
    ax3.set_ylim(1e-18, 1e-12)
    ax3.set_title("80 grains, periodic in x and y, no walls, no gravity:\nmomentum kept as the gas cools")
    ax3.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(a.output, dpi=100)
    print(f"wrote {a.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
