"""The adaptive time step (time.adaptive, kernels.DT_*) against the fixed one, measured:

* the small impact (inputs/impact_small.toml into a bed deposited from inputs/bed_small.toml,
  or --bed), run by the impact stage twice, time.adaptive = true and false: steps, wall time,
  crater radius and depth (analysis.report), the projectile's trajectory difference (height
  and vertical speed over the rows both runs record), the energy budget error, dt(t);
* with --peers, the peers' 300 m/s impact (bench/peers.py's scene: a 3 mm aluminium sphere
  onto the 25k bed of real quartz from its data file, not relaxed) for --peers-ms, driven
  here: the fixed step is the deck rule for U (time_step), the adaptive one starts there.

Both print the largest closing speed by kind of contact (grain-grain, grain-wall,
grain-projectile) at the trajectory rows, which is what the step follows, and the estimate
of the paper's step count (inputs/paper_impact.toml: 40 ms) from the measured dt(t) (see
paper_estimate).

    python bench/adaptive_dt.py                      # the small impact (deposits the bed first)
    python bench/adaptive_dt.py --bed out/bed_small.h5 --peers --peers-ms 1.0

Not while /tmp/cratersim_heavy exists (someone's measured run).

Measured 2026-12-22, 03:00-03:40, on the shared 2-core host (wall times there are not
comparable between runs: its load changed 6x between them; the steps are the measure):
* small impact (3,266 grains, bed_small by deposit.method = sequential; 20 m/s, 30 ms):
  fixed 47,938 steps (dt 6.26e-7 s), adaptive 24,284 (dt 6.26e-7 .. 1.30e-6 s): 49 % saved.
  Energy error 1.91e-3 fixed, 7.90e-4 adaptive.  Depth 9.448 / 9.445 mm; radius 9.93 / 8.63 mm
  (-13 %), and a fixed run at time.safety 0.19 instead of 0.2 (--control 0.19) gives 8.54 mm
  (-14 %) and 9.451 mm: the transient radius of this scene moves by that much under any small
  change of the step.  The projectile ends 112 um deeper (0.73 mm of travel; the 0.19 control:
  39 um), its vertical speed within 0.018 m/s (control 0.028).  Late in the run dt is held
  below the Rayleigh step (1.56e-6 s) by the projectile still ploughing at 0.5 m/s.
* the paper's impact (inputs/paper_impact.toml: real quartz, 3 mm aluminium at 300 m/s) into a
  15,360-grain 4 x 4 cm bed of the paper's grains, adaptive, 4 ms: 30,136 steps (dt 8.46e-8 ..
  1.66e-7 s; 1.50e-7 s at 4 ms), energy error 1.40e-3.  At the fixed step (time_step's rule:
  grain-grain at U, 7.05e-8 s; the projectile's contacts alone would allow 8.84e-8) the 4 ms
  take 56,730.  The paper's 40 ms: these 30,136 steps, then 1.5e-7 s held (the flow slows
  further: an upper estimate): 2.7e5 steps, against 5.67e5 at the fixed step (4.5e5 at
  8.84e-8 s) and 2.24e5 all at the Rayleigh step.
* the same from another session's inputs/scaled_impact.toml run (78,381 grains, 12 x 12 cm,
  600 m/s at 4 g: the paper at equal pi_2, its time halved, closing speeds doubled), read from
  its /projectile rows at 8 ms (04:30): 63,734 steps (fixed: 1.30e5), dt 1.3-1.7e-7 s until
  2.4 ms, then down to 1.04e-7 s when the ejecta reach the side walls (6 cm away; the
  grain-wall contact is the shortest at a given speed), back to 1.30e-7 s by 7.8 ms.  Mapped
  to the paper (t x 2, dt x 2^0.2 where Hertz-bound, at most its Rayleigh step): 1.11e5 steps
  for its first 16 ms, 2.77e5 with the last dt held to 40 ms (2.46e5 at the Rayleigh step).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from cratersim.verify.workprecision import _Quiet  # noqa: E402


class Quiet(_Quiet):
    """verify's silent console, but warnings are shown."""

    def warn(self, *a):
        print("warning:", *a)


def closing_speeds(sim) -> tuple[float, float, float]:
    """The largest closing speed (m/s) over the listed grain pairs, the grains with a wall slot
    toward the walls they are near, and the projectile's candidates (its own speed included):
    what kernels._closing takes, in numpy, at half-step velocities as the kernel sees them
    up to a half kick."""
    s = sim.state
    n = s.n
    npair = int(s.nstart[n])
    vg = vw = vb = 0.0
    if npair:
        i = np.repeat(np.arange(n), np.diff(s.nstart[: n + 1]))
        j = s.nj[:npair]
        d = s.pos[j] - s.pos[i]
        w = np.einsum("ij,ij->i", s.vel[i] - s.vel[j], d) / np.sqrt(np.einsum("ij,ij->i", d, d))
        vg = max(0.0, float(w.max()))
    nw = int(s.wnum[0])
    if nw and sim.ip[5]:
        g = s.wgrain[:nw]
        L = sim.fp[7:10]
        reach = sim.fp[2]
        mask = int(sim.ip[5])
        for a in range(3):  # (the walls the mask holds: bit 2a the plane at 0, bit 2a + 1 the one at L)
            near0 = s.pos[g, a] - s.rad[g] < reach
            near1 = L[a] - s.pos[g, a] - s.rad[g] < reach
            if mask & (1 << (2 * a)) and np.any(near0):
                vw = max(vw, float((-s.vel[g, a])[near0].max()))
            if mask & (2 << (2 * a)) and np.any(near1):
                vw = max(vw, float(s.vel[g, a][near1].max()))
    for b in range(s.nb):
        vb = max(vb, float(np.linalg.norm(s.bvel[b])))
        k0, k1 = int(s.bstart[b]), int(s.bstart[b + 1])
        if k1 > k0:
            gi = s.bcand[k0:k1]
            d = s.bpos[b] - s.pos[gi]
            w = np.einsum("ij,ij->i", s.vel[gi] - s.bvel[b], d) / np.linalg.norm(d, axis=1)
            vb = max(vb, float(w.max()))
    return vg, vw, vb


# ---- the small impact, by the stage ---------------------------------------------------------

def small_impact(bed: Path, work: Path, adaptive: bool, sets=(), tag=None, deck_file="impact_small.toml") -> dict:
    """inputs/<deck_file> into bed, by the impact stage (sets: KEY=VALUE overrides)."""
    from cratersim.analysis.report import analyse_run
    from cratersim.deck import load_deck_any
    from cratersim.stages import common
    from cratersim.stages.impact import run_impact
    import h5py
    import re
    deck_path = work / deck_file
    text = re.sub(r'^bed = ".*"$', f'bed = "{bed}"', (ROOT / "inputs" / deck_file).read_text(), flags=re.M)
    deck_path.write_text(text)
    deck, dtext = load_deck_any(deck_path, [f"time.adaptive={'true' if adaptive else 'false'}", *sets])
    out = work / f"{Path(deck_file).stem}_{tag or ('adaptive' if adaptive else 'fixed')}.h5"
    speeds = []
    orig = common.Runner.add_hook

    def add_hook(self, name, interval, fn):  # sample the closing speeds with the trajectory rows
        orig(self, name, interval, fn)
        if name == "trajectory":
            orig(self, "bench_closing", interval, lambda r: speeds.append((r.sim.time, *closing_speeds(r.sim))))
    common.Runner.add_hook = add_hook
    try:
        t = time.perf_counter()
        res = run_impact(deck, dtext, out, Quiet(), force=True)
        wall = time.perf_counter() - t
    finally:
        common.Runner.add_hook = orig
    a = analyse_run(str(out), zmodel=False)
    with h5py.File(out) as f:
        pr = {k: f["projectile/" + k][...] for k in ("time", "pos", "vel", "dt", "step")}
        steps = int(f.attrs["steps"])
    return dict(adaptive=adaptive, wall=wall, steps=steps, radius=a["transient_radius"], depth=a["max_depth"],
                energy_error=res["energy_error"], ejected=res["ejected"], projectile=pr,
                speeds=np.array(speeds), U=deck.projectile.velocity, a=deck.projectile.radius)


def deposit_small(work: Path) -> Path:
    from cratersim.deck import load_deck_any
    from cratersim.stages.deposit import run_deposit
    out = work / "bed_small.h5"
    if out.exists():
        return out
    deck, text = load_deck_any(ROOT / "inputs" / "bed_small.toml")
    t = time.perf_counter()
    run_deposit(deck, text, out, Quiet(), force=True)
    print(f"deposited {out} in {time.perf_counter() - t:.0f} s", flush=True)
    return out


def compare_trajectories(a: dict, f: dict) -> dict:
    """Height and vertical speed of the projectile, adaptive minus fixed, at the fixed run's
    row times (the adaptive run's rows interpolated: their times differ by up to a step)."""
    pa, pf = a["projectile"], f["projectile"]
    z = np.interp(pf["time"], pa["time"], pa["pos"][:, 2]) - pf["pos"][:, 2]
    vz = np.interp(pf["time"], pa["time"], pa["vel"][:, 2]) - pf["vel"][:, 2]
    depth = float(pf["pos"][0, 2] - pf["pos"][:, 2].min())
    return dict(dz_max=float(np.abs(z).max()), dvz_max=float(np.abs(vz).max()), dz_end=float(z[-1]),
                travel=depth)


def report_small(a: dict, f: dict, tag="small impact"):
    tr = compare_trajectories(a, f)
    print(f"\n{tag}: U = {a['U']:g} m/s, a = {a['a'] * 1e3:g} mm")
    print(f"{'':10} {'steps':>8} {'wall s':>7} {'radius mm':>10} {'depth mm':>9} {'E error':>10} {'ejecta':>7}"
          f" {'dt min':>9} {'dt max':>9}")
    for r in (f, a):
        dt = r["projectile"]["dt"]
        name = r["adaptive"] if isinstance(r["adaptive"], str) else ("adaptive" if r["adaptive"] else "fixed")
        print(f"{name:10} {r['steps']:8d} {r['wall']:7.1f} "
              f"{1e3 * r['radius']:10.3f} {1e3 * r['depth']:9.3f} {r['energy_error']:10.2e} {r['ejected']:7d}"
              f" {dt.min():9.3g} {dt.max():9.3g}")
    print(f"steps saved: {1 - a['steps'] / f['steps']:.1%} (fixed / adaptive = {f['steps'] / a['steps']:.3f})")
    print(f"projectile, adaptive - fixed: height up to {tr['dz_max'] * 1e6:.2f} um ({tr['dz_end'] * 1e6:+.2f} um at "
          f"the end; it travelled {tr['travel'] * 1e3:.2f} mm), vertical speed up to {tr['dvz_max']:.3g} m/s")
    print(f"radius {_rel(a['radius'], f['radius']):+.2%}, depth {_rel(a['depth'], f['depth']):+.2%}")
    return tr


def _rel(x, y):
    return float("nan") if not (np.isfinite(x) and np.isfinite(y) and y) else x / y - 1.0


def print_history(r: dict, rows=12):
    """dt(t) and the closing speeds the adaptive run saw, at about `rows` times."""
    pr, sp = r["projectile"], r["speeds"]
    print("  t (ms)   step      dt (s)   v_gg   v_gw   v_gb (m/s)")
    idx = np.unique(np.linspace(0, len(pr["time"]) - 1, rows).astype(int))
    for k in idx:
        t = pr["time"][k]
        q = int(np.argmin(np.abs(sp[:, 0] - t))) if len(sp) else None
        v = sp[q, 1:] if q is not None else (np.nan,) * 3
        print(f"  {t * 1e3:6.2f} {int(pr['step'][k]):7d} {pr['dt'][k]:11.3e} {v[0]:6.2f} {v[1]:6.2f} {v[2]:6.2f}")


# ---- the peers' 300 m/s impact, driven here ----------------------------------------------------

def peers_impact(ms: float, adaptive: bool, sample_ms: float = 0.05) -> dict:
    from bed_throughput import DEFAULT_BED, read_lammps_data
    from peers import build_impact
    from cratersim.physics.timestep import adaptive_limits, time_step
    bed = read_lammps_data(DEFAULT_BED)
    sim = build_impact(bed, 300.0)
    s = sim.state
    rmin = float(s.rad.min())
    pm = 1
    m_p = float(s.bmass[0])
    deck = sim.deck.model_copy(update={"time": sim.deck.time.model_copy(update={"dt": "auto"})})
    sim.deck = deck
    lim = time_step(deck, sim.tables, 0, rmin, 300.0, body=(float(s.brad[0]), m_p, pm))
    sim.set_dt(lim.dt)
    if adaptive:
        sim.set_adaptive(adaptive_limits(deck, sim.tables, 0, rmin, body=(float(s.brad[0]), m_p, pm)))
    e0 = sim.energies()["total"]
    ke0 = 0.5 * m_p * 300.0 ** 2
    rows = []
    t_end = ms * 1e-3
    nxt = 0.0
    w0 = time.perf_counter()
    while sim.time < t_end - 0.5 * sim.dt:
        if sim.time >= nxt - 0.5 * sim.dt:
            e = sim.energies()["total"]
            rows.append((sim.time, sim.step, sim.dt, float(s.bpos[0, 2]), float(s.bvel[0, 2]), (e - e0) / ke0,
                         *closing_speeds(sim)))
            nxt += sample_ms * 1e-3
        k = max(1, int(round((min(nxt, t_end) - sim.time) / sim.dt)))
        sim.advance(k)
    wall = time.perf_counter() - w0
    e = sim.energies()["total"]
    rows.append((sim.time, sim.step, sim.dt, float(s.bpos[0, 2]), float(s.bvel[0, 2]), (e - e0) / ke0,
                 *closing_speeds(sim)))
    return dict(adaptive=adaptive, rows=np.array(rows), wall=wall, steps=sim.step, n=s.n, dt0=lim.dt,
                dtmax=float(sim.fp[13]) if adaptive else None)


def report_peers(a: dict, f: dict, ms: float):
    ra, rf = a["rows"], f["rows"]
    print(f"\npeers' 300 m/s impact ({a['n']} grains, real quartz, from the data file), first {ms:g} ms:")
    for r, rr in ((f, rf), (a, ra)):
        print(f"{'adaptive' if r['adaptive'] else 'fixed':10} steps {r['steps']:7d}  wall {r['wall']:7.1f} s  "
              f"projectile z {rr[-1, 3] * 1e3:.4f} mm, vz {rr[-1, 4]:.3f} m/s  energy error {rr[-1, 5]:+.2e}"
              f"  dt {rr[:, 2].min():.3g}..{rr[:, 2].max():.3g} s")
    n = min(len(ra), len(rf))
    print(f"steps saved: {1 - a['steps'] / f['steps']:.1%}; projectile, adaptive - fixed: height up to "
          f"{np.abs(ra[:n, 3] - rf[:n, 3]).max() * 1e6:.2f} um, vz up to {np.abs(ra[:n, 4] - rf[:n, 4]).max():.3g} m/s"
          f" (rows at equal sample times to a step)")
    print("  t (ms)   step      dt (s)   v_gg   v_gw   v_gb (m/s)")
    for k in np.unique(np.linspace(0, len(ra) - 1, 12).astype(int)):
        t, st, dt, _, _, _, vg, vw, vb = ra[k]
        print(f"  {t * 1e3:6.3f} {int(st):7d} {dt:11.3e} {vg:6.1f} {vw:6.1f} {vb:6.1f}")


# ---- the paper's impact: its step count from measured dt(t) ------------------------------------

def paper_limits():
    """The paper impact's (fixed dt, dtmax, P_gg, P_gw, P_gb): real quartz grains of 1 mm, a 3 mm
    aluminium sphere at 300 m/s, rigid walls, safety 0.2 (physics.timestep.adaptive_limits' formulas)."""
    from cratersim.physics.contact import effective_modulus, hertz_contact_time, rayleigh_time
    r, rho, E, nu, s = 1e-3, 2650.0, 9.4e10, 0.17, 0.2
    m = 4 / 3 * math.pi * r ** 3 * rho
    mp = 4 / 3 * math.pi * 3e-3 ** 3 * 2700.0
    tR = rayleigh_time(r, rho, E, nu)
    P = lambda me, re, es: s * hertz_contact_time(me, re, es, 1.0) / 5  # noqa: E731
    pgg = P(m / 2, r / 2, effective_modulus(E, nu, E, nu))
    pgw = P(m, r, effective_modulus(E, nu, None, None))
    pgb = P(m * mp / (m + mp), r * 3e-3 / (r + 3e-3), effective_modulus(E, nu, 7.0e10, 0.33))
    fixed = min(s * tR, min(pgg, pgb) * 300.0 ** -0.2)
    return fixed, s * tR, pgg, pgw, pgb


def paper_estimate(peers: dict | None, small: dict | None, T=0.04):
    """Steps of the paper's 40 ms.  The first peers-ms: the peers' scene is the paper's physics
    (grains, projectile, U, E; a smaller box), so its measured dt(t) is taken as it is.  After
    that, the closing speeds by kind from the small impact, scaled to the paper by v/U at equal
    t U / a (an inertial flow's similarity), each put through the paper's rule; where the
    small run has no data (t U / a beyond its end) its last speeds are held (the flow slows:
    an upper bound on the steps).  Also the two bounds: every step at dtmax (the Rayleigh
    step) and every step at the fixed dt."""
    fixed, dtmax, pgg, pgw, pgb = paper_limits()
    U, a = 300.0, 3e-3
    print(f"\nthe paper's impact ({T * 1e3:g} ms): fixed dt {fixed:.3e} s -> {T / fixed:.3g} steps; all at the "
          f"Rayleigh step {dtmax:.3e} s -> {T / dtmax:.3g} steps")
    t0, n0 = 0.0, 0.0
    if peers is not None:
        r = peers["rows"]
        t0 = float(r[-1, 0])
        n0 = float(r[-1, 1])
        dt_last = float(r[-1, 2])
        print(f"  0 - {t0 * 1e3:.2f} ms as measured on the paper's physics in a smaller box: {n0:.0f} steps; with "
              f"its last dt ({dt_last:.3g} s) held to the end: {n0 + (T - t0) / dt_last:.3g} steps")
    if small is None:
        return
    sp = small["speeds"]
    ts = sp[:, 0] * small["U"] / small["a"]  # t U / a of the small impact
    k = U / small["U"]
    grid = np.linspace(t0, T, 4001)
    tau = grid * U / a
    v = [np.interp(tau, ts, sp[:, q]) * k for q in (1, 2, 3)]
    dt = np.minimum(dtmax, np.minimum.reduce([p * np.maximum(vv, 0.01) ** -0.2 for p, vv in zip((pgg, pgw, pgb), v)]))
    n = n0 + float(np.trapezoid(1.0 / dt, grid)) if hasattr(np, "trapezoid") else n0 + float(np.trapz(1.0 / dt, grid))
    covered = min(T, ts[-1] * a / U)
    print(f"  then the small impact's closing speeds (v/U at equal t U / a; its data reach {covered * 1e3:.2f} ms of "
          f"the paper's, its last speeds held after): {n:.3g} steps in all "
          f"({n / (T / fixed):.2f} of the fixed step's, {n / (T / dtmax):.2f} of the Rayleigh bound's)")
    return n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bed", type=Path, default=None, help="a bed of inputs/bed_small.toml (default: deposit one)")
    ap.add_argument("--work", type=Path, default=None, help="folder for the runs' files (default: a temporary one)")
    ap.add_argument("--peers", action="store_true", help="also the peers' 300 m/s impact")
    ap.add_argument("--peers-ms", type=float, default=0.5)
    ap.add_argument("--no-small", action="store_true")
    ap.add_argument("--paper-bed", type=Path, default=None,
                    help="a bed of real quartz (a smaller paper_bed.toml): inputs/paper_impact.toml into it for "
                         "--paper-ms, adaptive only, for the paper's early dt(t) (the paper's grains, projectile "
                         "and U; a smaller box)")
    ap.add_argument("--paper-ms", type=float, default=4.0)
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE for the small impact deck (both runs)")
    ap.add_argument("--control", type=float, default=None,
                    help="also a fixed run at this time.safety (e.g. 0.19): how far a small change of a fixed "
                         "step alone moves the results (the scale to read the adaptive run's differences on)")
    ap.add_argument("--json", type=Path, default=None, help="write the numbers here")
    args = ap.parse_args(argv)
    if Path("/tmp/cratersim_heavy").exists():
        print("bench/adaptive_dt.py: /tmp/cratersim_heavy exists (a measured run in progress): not now")
        return 1
    work = args.work or Path(tempfile.mkdtemp(prefix="cratersim-adaptive-"))
    work.mkdir(parents=True, exist_ok=True)
    out = {}
    small = peers = None
    if not args.no_small:
        bed = args.bed.resolve() if args.bed else deposit_small(work)
        f = small_impact(bed, work, False, args.set)
        if args.control is not None:
            c = small_impact(bed, work, False, [*args.set, f"time.safety={args.control}"], tag="control")
            c["adaptive"] = f"safety {args.control:g}"
            out["control"] = report_small(c, f, f"control: fixed at time.safety = {args.control:g} against the fixed run")
        a = small_impact(bed, work, True, args.set)
        tr = report_small(a, f)
        print("adaptive dt(t):")
        print_history(a)
        small = a
        out["small"] = {r: dict(steps=x["steps"], wall=x["wall"], radius=x["radius"], depth=x["depth"],
                                energy_error=x["energy_error"]) for r, x in (("fixed", f), ("adaptive", a))}
        out["small"]["trajectory"] = tr
    if args.peers:
        pf = peers_impact(args.peers_ms, False)
        pa = peers_impact(args.peers_ms, True)
        report_peers(pa, pf, args.peers_ms)
        peers = pa
        out["peers"] = {r: dict(steps=x["steps"], wall=x["wall"], z=float(x["rows"][-1, 3]), vz=float(x["rows"][-1, 4]),
                                energy_error=float(x["rows"][-1, 5])) for r, x in (("fixed", pf), ("adaptive", pa))}
    early = peers
    if args.paper_bed is not None:
        ms = args.paper_ms
        pa = small_impact(args.paper_bed.resolve(), work, True, [f"time.end={ms * 1e-3}", f"output.interval={ms * 1e-3 / 4}",
                                                                 f"output.energy_interval={ms * 1e-3 / 40}"],
                          deck_file="paper_impact.toml")
        print(f"\nthe paper's impact into {args.paper_bed} ({ms:g} ms, adaptive): {pa['steps']} steps, {pa['wall']:.0f} s, "
              f"energy error {pa['energy_error']:.2e}, dt {pa['projectile']['dt'].min():.3g}..{pa['projectile']['dt'].max():.3g} s")
        print_history(pa, rows=16)
        pr = pa["projectile"]
        early = dict(rows=np.column_stack([pr["time"], pr["step"], pr["dt"]]))
        out["paper_bed"] = dict(steps=pa["steps"], ms=ms, energy_error=pa["energy_error"])
    out["paper_steps"] = paper_estimate(early, small)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
