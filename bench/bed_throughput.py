"""Throughput on a settled frictional Hertz bed: particle-steps per second, thread scaling,
the saving of each feature a scene can leave out (friction and rotation, gravity, walls, the
large-body path, output), and memory per grain.

The bed is the peers' settled stiff bed (../shared/peers/liggghts/beds/bed_stiff.data:
25,000 quartz grains of radius 1 mm, 4 x 4 cm box, E = 9.4e10 Pa), so that the same grains can
be timed in LIGGGHTS and LAMMPS; --tile 2 puts four copies side by side (100,000 grains).
Every configuration is timed `--repeat` times, alternating, and the median is printed, with
ratios measured in this one run.

    python bench/bed_throughput.py                 # 25k grains
    python bench/bed_throughput.py --tile 2        # 100k grains
    python bench/bed_throughput.py --sizes 0.4,1,2,4,9  # cost per particle-step, 10k to 2M grains
"""
from __future__ import annotations

import argparse
import importlib
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT_BED = HERE.parent.parent / "shared" / "peers" / "liggghts" / "beds" / "bed_stiff.data"


def read_lammps_data(path):
    """atom_style sphere data file: id type diameter density x y z."""
    lines = Path(path).read_text().splitlines()
    box = {}
    start = None
    for k, ln in enumerate(lines):
        p = ln.split()
        if len(p) >= 4 and p[2:4] in (["xlo", "xhi"], ["ylo", "yhi"], ["zlo", "zhi"]):
            box[p[2][0]] = (float(p[0]), float(p[1]))
        if ln.startswith("Atoms"):
            start = k + 2
            break
    rows = []
    for ln in lines[start:]:
        p = ln.split()
        if len(p) < 7:
            if rows:
                break
            continue
        rows.append([float(x) for x in p[:7]])
    a = np.array(rows)
    order = np.argsort(a[:, 0])
    a = a[order]
    return dict(id=a[:, 0].astype(np.int64) - 1, radius=0.5 * a[:, 2], density=a[:, 3], pos=a[:, 4:7], box=box)


def make_deck(L, friction=True, gravity=True, walls=True, dt=1.7845e-7, package="cratersim", friction_cap=None,
              skin=0.3, adaptive=None, rolling=None, surface_energy=None):
    """The peers' bed constants; friction_cap: contact.friction_cap ("normal": the peers' Coulomb
    limit), None: the deck's default (and a tree from before the key, for ab_inproc.py); skin:
    neighbour.skin (0.3: the peers' 0.3 mm); adaptive: neighbour.adaptive (None: the default);
    rolling: contact.rolling_friction (None: the default, and a tree from before the key);
    surface_energy: contact.surface_energy (likewise)."""
    validate = importlib.import_module(package + ".deck").validate
    mu = 0.5 if friction else 0.0
    contact = {"restitution": 0.4, "friction": mu}
    if friction_cap is not None:
        contact["friction_cap"] = friction_cap
    if rolling is not None:
        contact["rolling_friction"] = rolling
    if surface_energy is not None:
        contact["surface_energy"] = surface_energy
    neighbour = {"skin": skin}
    if adaptive is not None:
        neighbour["adaptive"] = adaptive
    return validate({
        "box": {"size": list(L)},
        "particles": {"radius": 1e-3, "count": 1, "material": "quartz"},
        "materials": {"quartz": {"density": 2650.0, "youngs_modulus": 9.4e10, "poisson_ratio": 0.17}},
        "contact": contact,
        "walls": {"restitution": 0.4, "friction": mu, "enabled": walls},
        "gravity": {"g": 9.8 if gravity else 0.0},
        "time": {"dt": dt},
        "neighbour": neighbour,
    }, "bench")


def build(bed, tile, projectile=False, package="cratersim", **kw):
    """The bed as a primed Simulation: tiled tile x tile times, or for tile < 1 the lowest
    fraction tile of its grains (0.4: 10,000 grains).  projectile: a 3 mm quartz sphere resting on the surface
    in the middle of the box (the large-body path: candidate lists and body contacts).
    package: the name the cratersim package to use was imported under (ab_inproc.py loads two
    trees' in one process)."""
    make_simulation = importlib.import_module(package + ".scene").make_simulation
    (x0, x1), (y0, y1) = bed["box"]["x"], bed["box"]["y"]
    Lx, Ly = x1 - x0, y1 - y0
    pos = bed["pos"] - np.array([x0, y0, 0.0])
    if tile < 1:
        # a shallower bed: its lowest fraction `tile` of grains (the layers above taken off; a
        # strip cut out sideways instead lost 80 % of its contacts in 1.7 ms, as the cut face
        # relaxed and nothing held it)
        keep = pos[:, 2] <= np.quantile(pos[:, 2], tile)
        pos, rad = pos[keep], bed["radius"][keep]
        L = (Lx, Ly, max(0.02, float(pos[:, 2].max()) * 1.5))
    else:
        P, R = [], []
        for i in range(tile):
            for j in range(tile):
                P.append(pos + np.array([i * Lx, j * Ly, 0.0]))
                R.append(bed["radius"])
        pos = np.concatenate(P)
        rad = np.concatenate(R)
        L = (tile * Lx, tile * Ly, max(0.02, float(pos[:, 2].max()) * 1.5))
    deck = make_deck(L, package=package, **kw)
    bodies = None
    if projectile:
        rb = 3e-3
        mid = np.array([L[0] / 2, L[1] / 2])
        d = np.linalg.norm(pos[:, :2] - mid, axis=1)
        near = d < rb + rad
        # the height at which the sphere just touches the highest grain under it
        zb = float(np.max(pos[near, 2] + np.sqrt((rb + rad[near]) ** 2 - d[near] ** 2)))
        bodies = [dict(pos=(mid[0], mid[1], zb), vel=(0.0, 0.0, 0.0), radius=rb, material=0)]
    sim = make_simulation(deck, pos, rad, grid_top=L[2], bodies=bodies)
    sim.set_dt(deck.time.dt)
    sim.prime()
    return sim


#: the output configuration's schedule, in steps: an energy-budget row every OUT_ENERGY steps
#: (the energies pass over all contacts, serial) and a snapshot every OUT_SNAPSHOT steps,
#: far denser than any deck's default (impact_small: energies every 0.5 ms, ~2,800 steps here)
OUT_ENERGY, OUT_SNAPSHOT = 100, 600


def time_run(sim, steps, out=None):
    """Particle-steps per second over `steps` steps; with out (an Output), writing energy rows
    and snapshots on the OUT_ENERGY / OUT_SNAPSHOT schedule as the stages do."""
    t = time.perf_counter()
    if out is None:
        sim.advance(steps)
    else:
        done = 0
        while done < steps:
            k = min(OUT_ENERGY, steps - done)
            sim.advance(k)
            done += k
            out.energy(sim.energies())
            if done % OUT_SNAPSHOT == 0:
                out.snapshot(sim.time, sim.step, sim.by_id("pos"), sim.by_id("vel"))
    return sim.state.n * steps / (time.perf_counter() - t)


def open_output(sim, folder):
    """An impact-kind output file for sim in folder (the bench's output configuration)."""
    from cratersim.io.files import Output
    return Output(Path(folder) / "bench_out.h5", "impact", "# bench", sim.state.n, sim.by_id("rad"),
                  sim.by_id("mat"), ["quartz"], force=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bed", default=str(DEFAULT_BED), help="LAMMPS data file of a settled bed")
    ap.add_argument("--tile", type=int, default=1, help="tile the bed t x t (t=2: 100k grains)")
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--sizes", default="",
                    help="comma-separated tile counts (e.g. 0.4,1,2,4,9: 10k to 2M grains; a fraction: the bed's lowest part): time the full "
                         "model at each size instead, cost per particle-step and bytes per grain")
    args = ap.parse_args(argv)
    if not Path(args.bed).exists():
        print(f"bench: settled bed {args.bed} not found (the peers' bed_stiff.data); pass --bed", file=sys.stderr)
        return 2
    import numba
    from rich.console import Console
    from rich.table import Table
    bed = read_lammps_data(args.bed)
    if args.sizes:
        return sizes(bed, [float(t) if "." in t else int(t) for t in args.sizes.split(",")], args)
    maxthreads = numba.config.NUMBA_NUM_THREADS
    configs = [("full model", dict()), ("no friction/rotation (mu=0)", dict(friction=False)),
               ("no gravity", dict(gravity=False)), ("no walls", dict(walls=False)),
               ("with a projectile (3 mm, resting)", dict(projectile=True)),
               (f"with output (energies / {OUT_ENERGY} steps, snapshot / {OUT_SNAPSHOT})", dict(output=True))]
    sims, outs = {}, {}
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tmp = tempfile.TemporaryDirectory(prefix="cratersim-bench-")
    for name, kw in configs:
        kw = dict(kw)
        output = kw.pop("output", False)
        sims[name] = build(bed, args.tile, **kw)
        if output:
            outs[name] = open_output(sims[name], tmp.name)
    n = sims["full model"].state.n
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # warm-up (compile + caches), then alternate configurations and thread counts
    for s in sims.values():
        s.advance(20)
    threads = sorted({1, maxthreads})
    res = {(name, t): [] for name, _ in configs for t in threads}
    for _ in range(args.repeat):
        for t in threads:
            numba.set_num_threads(t)
            sims["full model"].advance(20)  # the thread pool's first loops after a change, untimed
            for name, _ in configs:
                res[(name, t)].append(time_run(sims[name], args.steps, outs.get(name)))
    med = {k: statistics.median(v) for k, v in res.items()}
    con = Console(width=max(120, Console().width))  # one line a row, also when piped
    tb = Table(title=f"settled Hertz bed, {n} grains, {args.steps} steps x {args.repeat} (median), "
                     f"dt = {sims['full model'].dt:.4g} s")
    tb.add_column("configuration")
    for t in threads:
        tb.add_column(f"{t} thread{'s' if t > 1 else ''}: particle-steps/s")
    tb.add_column("ratio to full model")
    tb.add_column("contacts/grain at end")
    for name, _ in configs:
        c = 2 * sims[name].energies()["contacts"] / n
        tb.add_row(name, *[f"{med[(name, t)]:.3g}" for t in threads],
                   f"{med[(name, threads[-1])] / med[('full model', threads[-1])]:.2f}x", f"{c:.2f}")
    con.print(tb)
    con.print("(a configuration that loses contacts, e.g. a bed freed of its walls relaxing, is cheaper "
              "for that reason too: compare the contacts column; the projectile row is the cost of the "
              "large-body path, candidate lists and body contacts, that a deposit leaves out; the "
              "output row is the full model writing energy rows and snapshots to an HDF5 file)")
    for o in outs.values():
        o.close()
    tmp.cleanup()
    print_paper_prediction(con.print, med[("full model", threads[-1])], threads[-1])
    if len(threads) > 1:
        con.print(f"thread scaling, full model: {threads[-1]} threads / 1 thread = "
                  f"{med[('full model', threads[-1])] / med[('full model', 1)]:.2f}x")
    s = sims["full model"].state
    con.print(f"contacts per grain {2 * sims['full model'].energies()['contacts'] / n:.2f}, "
              f"pairs in the Verlet list per grain {s.nstart[n] / n:.2f}")
    con.print(f"state arrays: {(s.bytes() - s.fixed_bytes()) / n:.0f} bytes per grain + {s.fixed_bytes() / 1e6:.2f} MB "
              f"fixed (the pair pass's batch buffers); peak RSS growth for the "
              f"{len(configs)} simulations: {(rss - rss0) * 1024 / (len(configs) * n):.0f} bytes per grain "
              f"(peak RSS {rss / 1024:.0f} MB)")
    return 0


def print_paper_prediction(say, rate, threads):
    """The paper's impact from a measured rate (the impact's rate per particle-step is the bed's
    within a few per cent: bench/peers.py --impact)."""
    from cratersim.verify.workprecision import paper_impact_cost
    dt, psteps = paper_impact_cost()
    say(f"predicted wall time of the paper's impact (384,000 grains, 40 ms, 300 m/s, dt {dt:.3g} s "
        f"automatic): {psteps:.3g} particle-steps / {rate:.3g} per s ({threads} thread"
        f"{'s' if threads > 1 else ''}) = {psteps / rate / 3600:.2f} h")


def sizes(bed, tiles, args):
    """Cost per particle-step against the grain count (one simulation alive at a time)."""
    import gc

    import numba
    rows = []
    for t in tiles:
        sim = build(bed, t)
        sim.advance(10)
        n = sim.state.n
        steps = max(20, int(args.steps * 25_000 / n))
        rates = {}
        for k in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(k)
            rates[k] = statistics.median(time_run(sim, steps) for _ in range(args.repeat))
        rows.append((n, steps, rates, (sim.state.bytes() - sim.state.fixed_bytes()) / n,
                     2 * sim.energies()["contacts"] / n))
        del sim
        gc.collect()
    base = rows[0][2]
    print(f"{'grains':>9s} {'steps':>6s} " + " ".join(f"{f'{k} thr p-steps/s':>17s} {'ns/p-step':>9s} {'vs first':>8s}"
                                                     for k in base) + f" {'bytes/grain':>11s} {'contacts/grain':>14s}")
    for n, steps, rates, b, c in rows:
        cells = " ".join(f"{r:17.3g} {1e9 / r:9.1f} {base[k] / r:8.2f}" for k, r in rates.items())
        print(f"{n:9d} {steps:6d} {cells} {b:11.0f} {c:14.2f}")
    print("(vs first: cost per particle-step relative to the smallest bed; flat = 1.00.  bytes/grain: the state "
          "less the fixed batch buffers, at most 1.7 MB.  The tiled beds are "
          "not settled at the seams: compare the contacts at the end)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
