"""The cost of a polydisperse bed: particle-steps per second of a settled bed whose largest grain
is `--ratio` times its smallest (particles.distribution = "sieve", log-spaced classes of equal
mass) against a monodisperse bed of as many grains of the same mean volume, in the same box,
each stacked by the sequential packing, relaxed under gravity at its own automatic time step,
then timed in alternating chunks (which bed goes first alternating); the median of the paired
ratios is printed, from this one run.

The cells are sized by the largest grain (2 r_max + skin, the skin a fraction of r_max), so a
cell holds about ratio^3 / <(r/r_max)^3> times the small grains it would at r_max alone, and
every one of them is a candidate in the search; the list holds each pair within
r_i + r_j + skin.  Cost per simulated second also pays the smaller grains' shorter time step
(printed as its own ratio).

    python bench/size_ratio.py                    # 20,000 grains, size ratio 3
    python bench/size_ratio.py --ratio 5 --grains 10000
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

MATERIAL = {"density": 2650.0, "youngs_modulus": 1.0e9, "poisson_ratio": 0.17}  # inputs/bed_small.toml's quartz


def sieve_edges(ratio: float, classes: int, r_mean_volume: float) -> list[float]:
    """Log-spaced diameter edges from d to ratio d, scaled so that the grains' mean volume is that
    of a sphere of radius r_mean_volume (equal mass fractions)."""
    from cratersim.deck import Sieve
    unit = [ratio ** (k / classes) for k in range(classes + 1)]
    s = Sieve(diameters=unit, mass_fractions=[1.0 / classes] * classes)
    lo, hi, p = s.bins()
    d3 = sum(w * (b ** 4 - a ** 4) / (4.0 * (b - a)) for a, b, w in zip(lo, hi, p))
    scale = 2.0 * r_mean_volume / d3 ** (1.0 / 3.0)
    return [x * scale for x in unit]


def make_deck(n: int, particles: dict, L: float, depth: float):
    from cratersim.deck import validate
    return validate({
        "box": {"size": [L, L, depth]},
        "particles": {"count": n, "material": "quartz", "seed": 5, **particles},
        "materials": {"quartz": MATERIAL},
        "contact": {"restitution": 0.4, "friction": 0.5},
        "walls": {"restitution": 0.0, "friction": 0.5},
        "gravity": {"g": 9.8},
    }, "bench")


def build(deck, settle_steps: int):
    """The deck's grains stacked (deposit.method sequential), as a Simulation at the real modulus
    and the deposit's automatic dt, relaxed settle_steps steps under gravity."""
    from cratersim.scene import grain_radii, initial_positions, make_simulation
    from cratersim.stages.deposit import plan
    pl = plan(deck)
    rad = grain_radii(deck, pl["n"])
    pos, _ = initial_positions(deck, pl["n"], rad)
    sim = make_simulation(deck, pos, rad, tables=pl["tables_real"],
                          grid_top=max(deck.box.size[2], float(np.max(pos[:, 2] + rad)) + 2 * float(rad.max())))
    sim.set_dt(pl["limits_real"].dt)
    sim.prime()
    sim.advance(settle_steps)
    return sim


def rate(sim, steps: int) -> float:
    t = time.perf_counter()
    sim.advance(steps)
    return sim.state.n * steps / (time.perf_counter() - t)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grains", type=int, default=20_000)
    ap.add_argument("--ratio", type=float, default=3.0, help="largest over smallest grain radius")
    ap.add_argument("--classes", type=int, default=4, help="sieve classes (log-spaced, equal mass)")
    ap.add_argument("--radius", type=float, default=1e-3, help="the monodisperse radius (m)")
    ap.add_argument("--settle", type=int, default=1500, help="untimed relaxation steps")
    ap.add_argument("--steps", type=int, default=300, help="steps per timed chunk")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    import numba
    r, n = args.radius, args.grains
    L = 40 * r
    depth = 3.0 * n * 4.0 / 3.0 * math.pi * r ** 3 / (0.58 * L * L)
    edges = sieve_edges(args.ratio, args.classes, r)
    decks = {"monodisperse": make_deck(n, {"radius": r}, L, depth),
             f"size ratio {args.ratio:g}": make_deck(
                 n, {"distribution": "sieve", "sieve": {"diameters": edges,
                                                        "mass_fractions": [1.0 / args.classes] * args.classes}},
                 L, depth)}
    t0 = time.perf_counter()
    sims = {k: build(d, args.settle) for k, d in decks.items()}
    t_build = time.perf_counter() - t0
    a, b = list(sims)
    for s in sims.values():
        s.advance(20)  # untimed: caches, the thread pool
    res = {k: [] for k in sims}
    ratios = []
    for i in range(args.repeat):
        order = (a, b) if i % 2 == 0 else (b, a)
        got = {k: rate(sims[k], args.steps) for k in order}
        for k in sims:
            res[k].append(got[k])
        ratios.append(got[a] / got[b])  # cost per particle-step: polydisperse / monodisperse
    print(f"{n} grains in a {L * 100:g} x {L * 100:g} cm box, {args.steps} steps x {args.repeat} chunks "
          f"(median), {numba.get_num_threads()} thread(s); built and relaxed in {t_build:.0f} s")
    print(f"{'bed':<22}{'r_max/r_min':>12}{'dt (s)':>11}{'cell/r_max':>11}{'pairs/grain':>12}"
          f"{'contacts/grain':>15}{'ns per particle-step':>22}")
    for k, s in sims.items():
        st = s.state
        rad = st.rad
        c = 2 * s.energies()["contacts"] / st.n
        print(f"{k:<22}{rad.max() / rad.min():>12.3f}{s.dt:>11.3g}{s.fp[3] / rad.max():>11.2f}"
              f"{st.nstart[st.n] / st.n:>12.2f}{c:>15.2f}{1e9 / statistics.median(res[k]):>22.1f}")
    q = statistics.median(ratios)
    dt_ratio = sims[a].dt / sims[b].dt
    print(f"cost per particle-step, size ratio {args.ratio:g} / monodisperse: {q:.2f}x "
          f"(paired chunks: {min(ratios):.2f} .. {max(ratios):.2f})")
    print(f"time step, monodisperse / size ratio {args.ratio:g}: {dt_ratio:.2f}x; cost per simulated second: "
          f"{q * dt_ratio:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
