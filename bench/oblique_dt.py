"""Convergence in dt of one oblique collision of two grains: the peers' quartz grains (R 1 mm,
E 9.4e10, nu 0.17) meeting at 78 m/s (the fastest grains of the 300 m/s impact,
bench/impact_dt.py) at an angle to the line of centres, with friction and damping as given,
no gravity, no walls.  Each run starts from the same state with dt = 1.7845e-7 s (the peers'
dt: about 13 steps per contact at this speed) divided by 1, 4, 8, 16, 32, 64 and prints grain
0's velocity and spin after the collision, and each run's difference to the finest.

    python bench/oblique_dt.py                        # e 0.9, mu 0.5, 30 degrees
    python bench/oblique_dt.py --e 0.4 --angle 10
    python bench/oblique_dt.py --mu 0                 # frictionless: the normal part alone
    python bench/oblique_dt.py --cap normal           # the Coulomb limit on the total normal force

Measured 2026-12-18 (e 0.9, mu 0.5, 30 degrees): with the slider that tested spring + dashpot
against the limit, grain 0's tangential velocity was 13.48 m/s at dt, 12.80 at dt/4, 11.36 at
dt/8, ... 9.99 at dt/64 (first order, 3.5 m/s off at the peers' dt); with slip decided on the
spring alone (kernels._hertz, from 89832de) 13.48, 13.61, 13.62, 13.63, 13.63, 13.63: 0.15 m/s
off at dt (--cap normal, the peers' limit: 0.08 m/s, to 13.59).
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

DT = 1.7845e-7
R = 1e-3


def run(v, angle, mu, e, div, cap="elastic"):
    """Grain 0's velocity and spin after the collision, dt = DT / div."""
    from cratersim.verify.workprecision import oblique_collision
    o = oblique_collision(v, angle, e, mu, cap, dt=DT / div, r=R, gap=0.2 * R)
    return o["vel"], o["omg"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--v", type=float, default=78.0, help="closing speed, m/s")
    ap.add_argument("--angle", type=float, default=30.0, help="degrees from the line of centres")
    ap.add_argument("--mu", type=float, default=0.5)
    ap.add_argument("--e", type=float, default=0.9)
    ap.add_argument("--cap", choices=("elastic", "normal"), default="elastic",
                    help="contact.friction_cap: Coulomb limit on the elastic or the total normal force")
    ap.add_argument("--divs", default="1,4,8,16,32,64")
    args = ap.parse_args(argv)
    divs = [int(x) for x in args.divs.split(",")]
    res = [(f, *run(args.v, args.angle, args.mu, args.e, f, args.cap)) for f in divs]
    ref = res[-1]
    print(f"two quartz grains at {args.v:g} m/s, {args.angle:g} degrees, e {args.e:g}, mu {args.mu:g}, cap {args.cap}; grain 0 after "
          f"the collision (its difference to the dt/{ref[0]} run)")
    for f, v, w in res:
        print(f"  dt/{f:<3d} v {np.array2string(v, precision=3)} m/s ({np.abs(v - ref[1]).max():.3f})  "
              f"spin z {w[2]:9.0f} rad/s ({abs(w[2] - ref[2][2]):.0f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
