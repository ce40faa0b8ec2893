"""cratersim against LIGGGHTS and LAMMPS on the peers' settled stiff bed, alternating, in one run.

The peers are run with their own script (../shared/peers/liggghts/run_bench.sh) on 1 and 2 MPI
ranks: LIGGGHTS case lig_stiff (the 25,000-grain bed_stiff.restart, Hertz + tangential history,
e 0.4, mu 0.5, walls, g, dt = 0.2 Rayleigh time), LAMMPS case lmp_stiff (lammps_bed.in:
pair_style granular, Hertz, Mindlin tangential, damping tuned to LIGGGHTS' e = 0.4, on
bed_stiff.data after 200 untimed steps); cratersim loads the same grains from bed_stiff.data
(same materials, epsilon, mu, walls, dt, skin 0.3 mm, and the peers' Coulomb limit: mu times
the total normal force, `contact.friction_cap = "normal"`) on 1 and 2 threads.  cratersim runs
with its default adaptive skin (neighbour.adaptive: the settled bed's lists shrink it to a sixth,
the impact keeps 0.3 mm); the peers keep theirs fixed.  All are timed over
the same number of steps, `--repeat` times alternately; medians and the ratios are printed with
each peer's CPU use.  A peer that is not installed is skipped (`apt-get install liggghts lammps
openmpi-bin`); --tile and --impact run LIGGGHTS only (the peers have no LAMMPS deck for them).

Caveat: the data file rounds positions to ~1e-8 m, the size of the static overlaps at
E = 9.4e10 Pa, so a bed read from it has fewer real contacts than LIGGGHTS' restart and
compacts as it runs, and cost grows with contacts (on one thread 7.5e6 particle-steps/s at 3.2
contacts a grain, 6.0e6 at 3.9, 2026-12-18).  cratersim's bed is therefore first run
`--relax` steps (16,000: 3.9-4.0 contacts a grain, about LIGGGHTS' 4; the count is printed);
LAMMPS starts from the data file in each run (200 untimed steps, the peers' script), so its
bed holds fewer contacts while timed, in LAMMPS' favour.

    python bench/peers.py [--steps 2000] [--repeat 2] [--impact [--vimp 300 --impact-steps 11200]]
    python bench/peers.py --tile 2 --steps 1000   # 100k grains: 2 x 2 copies of the bed

--tile T writes T x T copies of bed_stiff.data side by side into one data file and runs both
codes from it (LIGGGHTS with bench/liggghts_tiled_bed.in: bed.in's model, walls at the new box
sides): 100 untimed steps, then the timed ones, each run from the file anew.  Neither code has
contact history from a data file, and the tiled bed is not settled (it relaxes over the first
thousand steps in both codes: compare the contact counts printed beside the rates).
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
PEERS = HERE.parent.parent / "shared" / "peers" / "liggghts"


#: contact.friction_cap of cratersim's scenes here: the peers' Coulomb limit (LIGGGHTS: xmu *
#: fabs(Fn) in tangential_model_history.h; LAMMPS' granular mindlin: mu times the total normal force)
CAP = "normal"

#: LIGGGHTS on the settled stiff bed on this machine while it was idle (issue #6: 5.6-5.7 million
#: particle-steps/s on 1 core, 10.6-10.8 million on 2 ranks), by rank count: the host's speed
LIGGGHTS_IDLE = {1: 5.65e6, 2: 10.7e6}

#: the peers on the settled bed: name, executable, run_bench.sh case
PEER_CODES = (("LIGGGHTS", "liggghts", "lig_stiff"), ("LAMMPS", "lmp", "lmp_stiff"))


def liggghts_rate(steps: int, np_: int, case: str = "lig_stiff") -> tuple[float, str]:
    """(particle-steps/s, cpu_util) of one run_bench.sh case (lig_* LIGGGHTS, lmp_* LAMMPS)."""
    env = dict(os.environ, CASES=case, NPS=str(np_))
    r = subprocess.run(["bash", str(PEERS / "run_bench.sh"), str(steps)], capture_output=True, text=True,
                       env=env, timeout=900)
    code = "lammps" if case.startswith("lmp") else "liggghts"
    m = re.search(rf"{code} bed .*particle_steps_per_s=([0-9.e+]+).*cpu_util=(\S+)", r.stdout)
    if not m:
        return float("nan"), r.stdout[-400:] + r.stderr[-400:]
    return float(m.group(1)), m.group(2)


def _ranks(cmd: list, np_: int) -> list:
    """cmd under mpirun on np_ ranks (as run_bench.sh launches the peers), or as is for one."""
    return ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(np_)] + cmd if np_ > 1 else cmd


def liggghts_impact_rate(steps: int, np_: int, vimp: float, dtfrac: float = 0.2) -> tuple[float, str]:
    """(particle-steps/s, its IMPACT_END line) of LIGGGHTS' impact: run_bench.sh's lig_impact
    case (impact.in on bed_stiff.restart, the same variables) with the projectile at vimp m/s
    and dt = dtfrac Rayleigh times, run here so that those can be set (run_bench.sh keeps
    impact.in's 100 m/s and dtfrac 0.2)."""
    restart = PEERS / "beds" / "bed_stiff.restart"
    if not restart.exists():
        return float("nan"), f"no {restart}"
    with tempfile.TemporaryDirectory(prefix="cratersim-peers-impact-") as tmp:
        shutil.copy(PEERS / "impact.in", tmp)
        os.symlink(restart, Path(tmp) / "bed_stiff.restart")
        cmd = ["liggghts", "-in", "impact.in", "-var", "tag", "stiff", "-var", "E", "9.4e10", "-var", "Ep", "7.0e10",
               "-var", "dtfrac", repr(float(dtfrac)), "-var", "nsteps", str(steps), "-var", "vimp", repr(float(vimp)),
               "-var", "thevery", "500", "-log", "none"]
        r = subprocess.run(_ranks(cmd, np_), capture_output=True, text=True, cwd=tmp, timeout=150 + steps // 20,
                           env=dict(os.environ, OMP_NUM_THREADS="1"))
    m = re.search(r"IMPACT_START.*?Loop time of ([0-9.e+]+) on \d+ procs for (\d+) steps with (\d+) atoms",
                  r.stdout, re.S)
    end = re.search(r"^IMPACT_END.*$", r.stdout, re.M)
    if not m:
        return float("nan"), r.stdout[-400:] + r.stderr[-400:]
    return int(m.group(3)) * int(m.group(2)) / float(m.group(1)), end.group(0) if end else ""


def write_tiled(bed, tile: int, path: Path):
    """T x T copies of the bed side by side, centred on x = y = 0 (LAMMPS atom_style sphere /
    LIGGGHTS granular data lines: id type diameter density x y z).  Returns the half width."""
    (x0, x1), (y0, y1) = bed["box"]["x"], bed["box"]["y"]
    Lx, Ly = x1 - x0, y1 - y0
    assert abs(Lx - Ly) < 1e-12, "the tiled deck has a square box"
    n = bed["radius"].shape[0]
    lines = []
    for i in range(tile):
        for j in range(tile):
            p = bed["pos"] - np.array([x0, y0, 0.0]) + np.array([i * Lx - tile * Lx / 2, j * Ly - tile * Ly / 2, 0.0])
            base = (i * tile + j) * n
            lines += [f"{base + q + 1} 1 {2 * bed['radius'][q]:.9g} {bed['density'][q]:.9g} "
                      f"{p[q, 0]:.9g} {p[q, 1]:.9g} {p[q, 2]:.9g}" for q in range(n)]
    head = (f"LAMMPS data: bed_stiff.data tiled {tile} x {tile}\n\n{n * tile * tile} atoms\n2 atom types\n\n"
            f"{-tile * Lx / 2:g} {tile * Lx / 2:g} xlo xhi\n{-tile * Ly / 2:g} {tile * Ly / 2:g} ylo yhi\n"
            f"0.0 0.26 zlo zhi\n\nAtoms\n\n")
    path.write_text(head + "\n".join(lines) + "\n")
    return tile * Lx / 2


def liggghts_tiled_rate(data: Path, half: float, steps: int, np_: int) -> tuple[float, float]:
    """(particle-steps/s, contacts per particle at the end) of LIGGGHTS on a tiled data file."""
    cmd = ["liggghts", "-in", str(HERE / "liggghts_tiled_bed.in"), "-var", "data", str(data), "-var", "half",
           repr(half), "-var", "bench", str(steps), "-log", "none"]
    r = subprocess.run(_ranks(cmd, np_), capture_output=True, text=True, timeout=900, cwd=data.parent,
                       env=dict(os.environ, OMP_NUM_THREADS="1"))
    m = re.search(rf"BENCH_START.*?Loop time of ([0-9.e+]+) on \d+ procs for {steps} steps with (\d+) atoms",
                  r.stdout, re.S)
    c = re.search(r"BENCH_END contacts/particle ([0-9.e+]+)", r.stdout)
    if not m:
        return float("nan"), float("nan")
    return int(m.group(2)) * steps / float(m.group(1)), float(c.group(1)) if c else float("nan")


def tiled(bed, args) -> int:
    import numba
    from bed_throughput import build, read_lammps_data
    with tempfile.TemporaryDirectory(prefix="cratersim-peers-") as tmp:
        data = Path(tmp) / "bed_tiled.data"
        half = write_tiled(bed, args.tile, data)
        tb = read_lammps_data(data)
        res = {(c, k): [] for c in ("cratersim", "liggghts") for k in (1, 2)}
        cont = {}
        for _ in range(args.repeat):
            for k in (1, 2):
                numba.set_num_threads(k)
                sim = build(tb, 1, friction_cap=CAP)
                sim.advance(100)
                t0 = time.perf_counter()
                sim.advance(args.steps)
                n = sim.state.n
                res[("cratersim", k)].append(n * args.steps / (time.perf_counter() - t0))
                cont["cratersim"] = 2 * sim.energies()["contacts"] / n
                del sim
                rate, cont["liggghts"] = liggghts_tiled_rate(data, half, args.steps, k)
                res[("liggghts", k)].append(rate)
    med = {key: statistics.median(v) for key, v in res.items()}
    print(f"tiled bed {args.tile} x {args.tile} ({n} grains, from one data file, no contact history), "
          f"100 + {args.steps} steps, medians of {args.repeat} alternating runs")
    print(f"{'':12s} {'1 core':>14s} {'2 cores':>14s}")
    for c in ("cratersim", "liggghts"):
        print(f"{c:12s} {med[(c, 1)]:14.3e} {med[(c, 2)]:14.3e}   contacts per grain at the end {cont[c]:.2f}")
    print(f"{'ratio':12s} {med[('cratersim', 1)] / med[('liggghts', 1)]:14.2f} "
          f"{med[('cratersim', 2)] / med[('liggghts', 2)]:14.2f}")
    return 0


def build_impact(bed, vimp=100.0, restitution=0.4, friction=0.5, cap=CAP, skin=0.3, adaptive=True):
    """The peers' impact.in: a 3 mm aluminium projectile (E 7e10, nu 0.33, rho 2700) at vimp
    straight down onto the box centre, its centre R + Rp + 0.2 mm above the top grain centre
    (restitution and friction: every contact's, walls' too; impact.in's 0.4 and 0.5; cap:
    contact.friction_cap; skin, adaptive: neighbour.skin (the peers' 0.3 mm) and .adaptive)."""
    from cratersim.deck import validate
    from cratersim.scene import make_simulation
    from cratersim.physics.tables import build_tables
    (x0, x1), (y0, y1) = bed["box"]["x"], bed["box"]["y"]
    pos = bed["pos"] - np.array([x0, y0, 0.0])
    L = (x1 - x0, y1 - y0, max(0.02, float(pos[:, 2].max()) * 1.5))
    deck = validate({
        "box": {"size": list(L)},
        "particles": {"radius": 1e-3, "count": 1, "material": "quartz"},
        "materials": {"quartz": {"density": 2650.0, "youngs_modulus": 9.4e10, "poisson_ratio": 0.17},
                      "projectile": {"density": 2700.0, "youngs_modulus": 7.0e10, "poisson_ratio": 0.33}},
        "contact": {"restitution": restitution, "friction": friction, "friction_cap": cap},
        "walls": {"restitution": restitution, "friction": friction},
        "gravity": {"g": 9.8},
        "time": {"dt": 1.7845e-7},
        "neighbour": {"skin": skin, "adaptive": adaptive},
    }, "bench")
    tables = build_tables(deck, ["quartz", "projectile"])
    top = float(pos[:, 2].max())
    body = dict(pos=[L[0] / 2, L[1] / 2, top + 1e-3 + 3e-3 + 2e-4], vel=[0.0, 0.0, -vimp], radius=3e-3, material=1)
    sim = make_simulation(deck, pos, bed["radius"], tables=tables, bodies=[body], grid_top=L[2])
    sim.set_dt(deck.time.dt)
    sim.prime()
    return sim


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--relax", type=int, default=16000,
                    help="untimed steps of cratersim's bed first (from the rounded data file it compacts: "
                         "about 3.2 contacts a grain at the start, 3.9-4.0 after 16,000 steps, as LIGGGHTS' restart)")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--tile", type=int, default=1,
                    help="T x T copies of the bed from one data file (2: 100k grains), both codes")
    ap.add_argument("--impact", action="store_true",
                    help="also the first steps of the peers' impact (a 3 mm aluminium projectile, 100 m/s)")
    ap.add_argument("--vimp", type=float, default=100.0, help="the impact's projectile speed, m/s (impact.in: 100)")
    ap.add_argument("--impact-steps", type=int, default=None,
                    help="the impact's timed steps (default STEPS; 11200: its first 2 ms)")
    args = ap.parse_args(argv)
    peers = [p for p in PEER_CODES if shutil.which(p[1]) is not None]
    if not peers or not (PEERS / "run_bench.sh").exists():
        print("bench/peers.py: neither LIGGGHTS nor LAMMPS, or not the peers' scripts, is here (apt-get install "
              "liggghts lammps openmpi-bin; ../shared/peers/liggghts): skipped")
        return 0
    for name, exe, _ in PEER_CODES:
        if (name, exe, _) not in peers:
            print(f"bench/peers.py: {name} ({exe}) is not installed: its rows are skipped")
    lig = any(p[0] == "LIGGGHTS" for p in peers)
    if (args.tile > 1 or args.impact) and not lig:
        print("bench/peers.py: --tile and --impact compare with LIGGGHTS, which is not installed: skipped")
        return 0
    import numba
    sys.path.insert(0, str(HERE))
    from bed_throughput import DEFAULT_BED, build, read_lammps_data
    bed = read_lammps_data(DEFAULT_BED)
    if args.tile > 1:
        return tiled(bed, args)
    sim = build(bed, 1, friction_cap=CAP)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    sim.advance(20)
    n = sim.state.n
    c0 = 2 * sim.energies()["contacts"] / n
    sim.advance(args.relax)
    print(f"cratersim's bed relaxed for {args.relax} steps: {c0:.2f} -> {2 * sim.energies()['contacts'] / n:.2f} "
          f"contacts per grain")
    # the impact goes into the relaxed bed (its positions; LIGGGHTS' impact starts from its restart)
    relaxed = dict(bed, pos=sim.by_id("pos") + np.array([bed["box"]["x"][0], bed["box"]["y"][0], 0.0]))
    res = {(c, t): [] for c in ["cratersim"] + [p[0] for p in peers] for t in (1, 2)}
    util = {p[0]: {} for p in peers}
    for _ in range(args.repeat):
        for k in (1, 2):
            for name, _, case in peers:
                numba.set_num_threads(k)
                t0 = time.perf_counter()
                sim.advance(args.steps)
                res[("cratersim", k)].append(n * args.steps / (time.perf_counter() - t0))
                rate, u = liggghts_rate(args.steps, k, case)
                res[(name, k)].append(rate)
                util[name][k] = u
    med = {key: statistics.median(v) for key, v in res.items()}
    import resource
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"settled stiff bed, {n} grains, {args.steps} steps, medians of {args.repeat} alternating runs "
          f"(cratersim runs before each peer's run)")
    print(f"{'':12s} {'1 core':>14s} {'2 cores':>14s}")
    print(f"{'cratersim':12s} {med[('cratersim', 1)]:14.3e} {med[('cratersim', 2)]:14.3e}   (numba threads)")
    for name, _, _ in peers:
        print(f"{name:12s} {med[(name, 1)]:14.3e} {med[(name, 2)]:14.3e}   (MPI ranks; cpu_util {util[name]})")
    for name, _, _ in peers:
        print(f"{'ratio ' + name:12s} {med[('cratersim', 1)] / med[(name, 1)]:14.2f} "
              f"{med[('cratersim', 2)] / med[(name, 2)]:14.2f}")
    if lig:
        # the host is shared: how fast it ran, by LIGGGHTS against its rates on the idle machine
        f1, f2 = med[("LIGGGHTS", 1)] / LIGGGHTS_IDLE[1], med[("LIGGGHTS", 2)] / LIGGGHTS_IDLE[2]
        print(f"host speed: LIGGGHTS at {f1:.2f} / {f2:.2f} of its idle rates ({LIGGGHTS_IDLE[1]:.3g} / "
              f"{LIGGGHTS_IDLE[2]:.3g}, issue #6); cratersim's rates scaled to the idle host (its rate over that "
              f"fraction: an estimate, not a measurement): {med[('cratersim', 1)] / f1:.3e} / "
              f"{med[('cratersim', 2)] / f2:.3e} (targets 8.5e6 / 1.6e7)")
    print(f"cratersim contacts per grain {2 * sim.energies()['contacts'] / n:.2f} (LIGGGHTS' restart: about 4; "
          f"LAMMPS starts from the same data file as cratersim); cratersim peak RSS {rss:.0f} MB")
    from bed_throughput import print_paper_prediction
    best = max(med[("cratersim", 2)], med[("cratersim", 1)])
    print_paper_prediction(print, best, 2 if best == med[("cratersim", 2)] else 1)
    if args.impact:
        isteps = args.impact_steps or args.steps
        ires = {(c, k): [] for c in ("cratersim", "liggghts") for k in (1, 2)}
        for _ in range(args.repeat):
            for k in (1, 2):
                numba.set_num_threads(k)
                isim = build_impact(relaxed, args.vimp)
                t0 = time.perf_counter()
                isim.advance(isteps)
                ires[("cratersim", k)].append(n * isteps / (time.perf_counter() - t0))
                rate, lig_end = liggghts_impact_rate(isteps, k, args.vimp)
                ires[("liggghts", k)].append(rate)
        im = {key: statistics.median(v) for key, v in ires.items()}
        print(f"impact at {args.vimp:g} m/s, first {isteps} steps ({isteps * isim.dt * 1e3:.2f} ms; projectile "
              f"contacts {isim.energies()['body_contacts']} at the end)")
        print(f"  projectile at the end: cratersim z {isim.state.bpos[0, 2] * 1e3:.2f} mm, vz "
              f"{isim.state.bvel[0, 2]:.2f} m/s; LIGGGHTS {lig_end}")
        print(f"{'cratersim':12s} {im[('cratersim', 1)]:14.3e} {im[('cratersim', 2)]:14.3e}")
        print(f"{'LIGGGHTS':12s} {im[('liggghts', 1)]:14.3e} {im[('liggghts', 2)]:14.3e}")
        r1 = im[("cratersim", 1)] / im[("liggghts", 1)]
        r2 = im[("cratersim", 2)] / im[("liggghts", 2)]
        print(f"{'ratio':12s} {r1:14.2f} {r2:14.2f}   (impact ratio / bed ratio: "
              f"{r1 / (med[('cratersim', 1)] / med[('LIGGGHTS', 1)]):.2f}, "
              f"{r2 / (med[('cratersim', 2)] / med[('LIGGGHTS', 2)]):.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
