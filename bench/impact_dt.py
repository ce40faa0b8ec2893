"""How far the peers' impact is from converged at the time step the speed comparison uses:
the projectile's height and speed after its first T ms at 300 m/s (bench/peers.py's scene:
a 3 mm aluminium sphere onto the peers' 25k settled bed) with dt = 1.7845e-7 s (impact.in's
dtfrac 0.2, about 11 steps per projectile-grain contact at 300 m/s) divided by 1, 2, 4, 8,
in cratersim (from the data file, not relaxed: the same bed at every dt) and, where it is
installed, in LIGGGHTS (impact.in from its restart, dtfrac 0.2 and 0.05, 2 ranks).  The
error of each run is its difference to the finest run of the same code.

    python bench/impact_dt.py                 # 0.25 ms (80 s on 2 cores, 2026-12-18)
    python bench/impact_dt.py --ms 0.5 --divs 1,2,4
    python bench/impact_dt.py --mu 0 --divs 1,2,8     # other contact constants: cratersim only
    python bench/impact_dt.py --cap elastic           # the paper's Coulomb limit (cratersim only)

Both codes compare at equal dt in peers.py.  Measured 2026-12-18, 11:00 (the peers' Coulomb
limit, --cap normal): cratersim 0.080 mm from its dt/8 run at dt, LIGGGHTS 0.176 mm from its
dt/4 run, so the equal-dt comparison does not favour cratersim (README, Speed).  Before
89832de (slip decided on spring + dashpot, the paper's cap) cratersim was 0.44 mm off.
"""
from __future__ import annotations

import argparse
import re
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

DT = 1.7845e-7


def liggghts(dtfrac: float, steps: int, vimp: float) -> tuple[float, float] | None:
    """(z, vz) of LIGGGHTS' projectile after `steps` steps of impact.in at dtfrac, 2 ranks
    (peers.liggghts_impact_rate); None where LIGGGHTS or its restart is missing."""
    from peers import PEERS, liggghts_impact_rate
    if shutil.which("liggghts") is None or not (PEERS / "beds" / "bed_stiff.restart").exists():
        return None
    _, end = liggghts_impact_rate(steps, 2, vimp, dtfrac)
    m = re.search(r"zproj (\S+) vzproj (\S+)", end)
    return (float(m.group(1)), float(m.group(2))) if m else None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ms", type=float, default=0.25, help="simulated time, ms")
    ap.add_argument("--vimp", type=float, default=300.0)
    ap.add_argument("--divs", default="1,2,4,8", help="dt divided by these (cratersim)")
    ap.add_argument("--mu", type=float, default=0.5, help="friction of every contact (impact.in: 0.5)")
    ap.add_argument("--e", type=float, default=0.4, help="restitution of every contact (impact.in: 0.4)")
    ap.add_argument("--cap", choices=("elastic", "normal"), default="normal",
                    help="contact.friction_cap (normal: the peers' Coulomb limit; elastic: the paper's)")
    args = ap.parse_args(argv)
    from bed_throughput import DEFAULT_BED, read_lammps_data
    from peers import build_impact
    bed = read_lammps_data(DEFAULT_BED)
    base = round(args.ms * 1e-3 / DT)
    rows = []
    for f in (int(x) for x in args.divs.split(",")):
        sim = build_impact(bed, args.vimp, args.e, args.mu, args.cap)
        sim.set_dt(DT / f)
        sim.advance(base * f)
        rows.append(("cratersim", f, float(sim.state.bpos[0, 2]), float(sim.state.bvel[0, 2])))
        print(f"cratersim dt/{f}: z {rows[-1][2] * 1e3:.3f} mm, vz {rows[-1][3]:.2f} m/s", flush=True)
    for f in (1, 4) if (args.mu, args.e, args.cap) == (0.5, 0.4, "normal") else ():  # impact.in's model only
        r = liggghts(0.2 / f, base * f, args.vimp)
        if r is None:
            print("LIGGGHTS: not installed, or its restart is missing: skipped")
            break
        rows.append(("LIGGGHTS", f, r[0], r[1]))
        print(f"LIGGGHTS dt/{f}: z {r[0] * 1e3:.3f} mm, vz {r[1]:.2f} m/s", flush=True)
    print(f"\nprojectile after {base} steps of dt = {DT:.4g} s ({base * DT * 1e3:.3f} ms) at {args.vimp:g} m/s, "
          f"mu {args.mu:g}, e {args.e:g}, cap {args.cap}; error = the difference to the same code's finest run")
    for code in ("cratersim", "LIGGGHTS"):
        mine = [r for r in rows if r[0] == code]
        if not mine:
            continue
        ref = mine[-1]
        for _, f, z, vz in mine:
            print(f"  {code:10s} dt/{f:<3d} z {z * 1e3:8.3f} mm (error {abs(z - ref[2]) * 1e3:6.3f} mm)  "
                  f"vz {vz:7.2f} m/s (error {abs(vz - ref[3]):5.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
