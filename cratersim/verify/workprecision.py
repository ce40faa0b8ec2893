"""Work-precision report: for each knob that trades accuracy for run time, the error it causes
against the run time it costs, measured on this machine in one run.

Knobs and measures:
* time.safety (dt as a fraction of min(Rayleigh time, Hertz time / 5)):
  - binary Hertz collision at 1 m/s: errors of contact time and peak force (epsilon = 1) and of
    the realised restitution (calibrated epsilon = 0.4) against theory; an oblique frictional
    collision that slides, then sticks: its tangential rebound velocity against a run at
    safety 0.2 / 64 (no closed form: where slip stops is the contact law's);
  - a small impact: crater radius, maximum depth, its time and the ejecta count against a
    reference run at safety / 8 of the finest setting.
* time.adaptive: the small impact with the step following the flow and with the fixed step,
  crater radius and depth against the fine reference, the energy budget's error, steps.
* neighbour.skin: no error (the list is exact at any skin), only cost: wall time of the impact.
* deposit.youngs_modulus (softened fall): porosity and surface height of a small bed against
  the bed deposited at the real modulus.
* deposit.method (sequential stacking against the free fall): porosity, contacts per grain,
  surface height and the crater radius of one impact into each bed, over three bed seeds per
  method, so that the difference is read against the seed-to-seed scatter.
* elevated g at equal pi_2 (g x k, U x sqrt(k)): crater radius in units of the projectile radius
  against k = 1.
* box size (and grain count, at the same bed depth) of a scaled scene: crater radius and depth
  against the largest box (bed deposited and impact run for each).
* The paper-scale cost: the predicted wall time of the paper's impact (384,000 grains, 40 ms,
  300 m/s, real quartz) at each dt setting, from the particle-step rate measured here.
"""
from __future__ import annotations

import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

SMALL_BED = """
[box]
size = [0.03, 0.03, 0.04]
[particles]
radius = 1.0e-3
count = 1600
material = "quartz"
seed = 3
[materials.quartz]
density = 2650.0
youngs_modulus = 1.0e9
poisson_ratio = 0.17
[materials.projectile]
density = 2700.0
youngs_modulus = 7.0e10
poisson_ratio = 0.33
[time]
end = 0.25
[output]
interval = 0.05
checkpoint_wall = 0
[deposit]
youngs_modulus = 1.0e8
ramp_stages = 2
ramp_stage_time = 0.004
settle_speed = 0.02
"""

SMALL_IMPACT = """
[impact]
bed = "{bed}"
[projectile]
radius = 1.5e-3
velocity = 15.0
[time]
end = 0.012
[output]
interval = 0.001
energy_interval = 0.001
checkpoint_wall = 0
"""


class _Quiet:
    quiet = True

    def print(self, *a, **k):
        pass

    def warn(self, *a):
        pass

    def table(self, *a, **k):
        pass

    def task(self, *a):
        return None

    def update(self, *a):
        pass

    def finish(self, *a):
        pass


def paper_impact_cost(safety: float = 0.2) -> tuple[float, float]:
    """The paper's impact (384,000 quartz grains of 1 mm, 40 ms, a 3 mm aluminium projectile at
    300 m/s, real stiffness): (the automatic dt at this safety, particle-steps)."""
    from ..physics.contact import effective_modulus, hertz_contact_time, rayleigh_time
    r, rho, E, nu = 1e-3, 2650.0, 9.4e10, 0.17
    m = 4 / 3 * math.pi * r ** 3 * rho
    mp = 4 / 3 * math.pi * 3e-3 ** 3 * 2700.0
    Eb = effective_modulus(E, nu, 7.0e10, 0.33)
    tR = rayleigh_time(r, rho, E, nu)
    tc = hertz_contact_time(m * mp / (m + mp), r * 3e-3 / (r + 3e-3), Eb, 300.0)
    dt = safety * min(tR, tc / 5)
    return dt, 0.04 / dt * 384000


def _deck_from_text(text, path: Path, sets=()):
    from ..stages.check import load_runnable
    path.write_text(text)
    return load_runnable(path, list(sets))


OBLIQUE_REF_SAFETY = 0.2 / 64  # the oblique collision's reference run


def oblique_collision(v: float, angle: float, e: float, mu: float, cap: str = "elastic", *, dt: float | None = None,
                      safety: float = 0.2, r: float = 1e-3, gap: float = 1e-5) -> dict:
    """Two quartz grains (radius r, E 9.4e10, nu 0.17) closing at v (m/s), `angle` degrees off
    their line of centres (x), from `gap` apart, with restitution e, friction mu and the Coulomb
    limit cap (contact.friction_cap); no gravity, no walls.  dt as given, else time_step's at
    `safety`.  Runs until they have touched and separated; returns grain 0's velocity and spin
    after, its velocity before, dt and the wall seconds of the run (bench/oblique_dt.py,
    tests/physics/test_slider_dt.py, oblique_tangential)."""
    from ..deck import validate
    from ..scene import make_simulation
    from ..physics.timestep import time_step
    c = 10 * r
    deck = validate({"box": {"size": [2 * c] * 3},
                     "particles": {"radius": r, "count": 2, "material": "q"},
                     "materials": {"q": {"density": 2650.0, "youngs_modulus": 9.4e10, "poisson_ratio": 0.17}},
                     "contact": {"restitution": e, "friction": mu, "friction_cap": cap},
                     "walls": {"enabled": False}, "gravity": {"g": 0.0}, "time": {"safety": safety}}, "verify")
    a = math.radians(angle)
    pos = np.array([[c - r - gap / 2, c, c], [c + r + gap / 2, c, c]])
    vrel = v * np.array([math.cos(a), math.sin(a), 0.0])
    vel = np.array([0.5 * vrel, -0.5 * vrel])
    sim = make_simulation(deck, pos, np.array([r, r]), vel=vel)
    sim.set_dt(dt if dt is not None else time_step(deck, sim.tables, 0, r, v).dt)
    sim.prime()
    t0 = time.perf_counter()
    touched = False
    for _ in range(1_000_000):
        sim.advance(5)  # past the separation the grains fly free: the end state does not depend on it
        ov = 2 * r - float(np.linalg.norm(np.diff(sim.by_id("pos"), axis=0)))
        touched = touched or ov > 0
        if touched and ov < 0:
            break
    else:
        raise RuntimeError(f"oblique_collision: the grains did not {'separate' if touched else 'meet'}")
    return dict(vel=sim.by_id("vel")[0].copy(), omg=sim.by_id("omg")[0].copy(), vel_before=vel[0], dt=sim.dt,
                wall=time.perf_counter() - t0)


def oblique_tangential(safety: float, cap: str = "elastic") -> tuple[float, float, float]:
    """Two 1 mm quartz grains closing at 2 m/s, 30 degrees off the line of centres, e 0.4, mu 0.5
    (chi = (7/2) mu (1 + e) v_n / u_t = 4.2: the contact slides, then sticks, so the result
    depends on where slip stops), dt from time_step: (grain 0's tangential velocity after, its
    value before, wall seconds)."""
    o = oblique_collision(2.0, 30.0, 0.4, 0.5, cap, safety=safety)
    return float(o["vel"][1]), float(o["vel_before"][1]), o["wall"]


_OBLIQUE_REF = {}


def binary_errors(safety: float) -> dict:
    """Head-on Hertz collision of two 1 mm quartz grains at 1 m/s each, dt from time_step; and an
    oblique frictional one (oblique_tangential): its tangential velocity after against a run at
    OBLIQUE_REF_SAFETY, relative to the change friction made."""
    from ..deck import validate
    from ..physics.contact import effective_modulus, hertz_contact_time, hertz_peak_force
    from ..scene import make_simulation
    from ..physics.timestep import time_step
    out = {}
    for e in (1.0, 0.4):
        deck = validate({"box": {"size": [0.02, 0.02, 0.02]},
                         "particles": {"radius": 1e-3, "count": 2, "material": "q"},
                         "materials": {"q": {"density": 2650.0, "youngs_modulus": 9.4e10, "poisson_ratio": 0.17}},
                         "contact": {"restitution": e, "friction": 0.0}, "walls": {"enabled": False},
                         "gravity": {"g": 0.0}, "time": {"safety": safety}}, "verify")
        r, v = 1e-3, 1.0
        gap = 0.01 * r  # both grains start apart: the first touch is found by interpolation
        pos = np.array([[0.01 - r - gap, 0.01, 0.01], [0.01 + r + gap, 0.01, 0.01]])
        sim = make_simulation(deck, pos, np.array([r, r]), vel=np.array([[v, 0, 0], [-v, 0, 0]]))
        lim = time_step(deck, sim.tables, 0, r, 2 * v)
        sim.set_dt(lim.dt)
        m = 4 / 3 * math.pi * r ** 3 * 2650.0
        E = effective_modulus(9.4e10, 0.17, 9.4e10, 0.17)
        tc = hertz_contact_time(m / 2, r / 2, E, 2 * v)
        fmax = hertz_peak_force(m / 2, r / 2, E, 2 * v)
        t_in = t_out = None
        fpk = 0.0
        prev = -2 * gap
        t0 = time.perf_counter()
        for _ in range(int((3 * tc + gap / v) / lim.dt) + 10):
            sim.advance(1)
            s = sim.state
            ov = 2 * r - float(np.linalg.norm(s.pos[1] - s.pos[0]))
            fpk = max(fpk, abs(float(s.frc[0, 0])))
            if prev <= 0 < ov and t_in is None:
                t_in = sim.time - lim.dt * ov / (ov - prev)
            if prev > 0 >= ov and t_in is not None:
                t_out = sim.time - lim.dt * ov / (ov - prev)
                break
            prev = ov
        out.setdefault("wall", 0.0)
        out["wall"] += time.perf_counter() - t0
        vel = sim.by_id("vel")
        e_real = float((vel[1, 0] - vel[0, 0]) / (2 * v))
        if e == 1.0:
            out["contact_time_error"] = abs((t_out - t_in) / tc - 1) if t_out else float("nan")
            out["peak_force_error"] = abs(fpk / fmax - 1)
            out["steps_per_contact"] = tc / lim.dt
        else:
            out["restitution_error"] = abs(e_real / e - 1)
    if "ref" not in _OBLIQUE_REF:
        _OBLIQUE_REF["ref"] = oblique_tangential(OBLIQUE_REF_SAFETY)[:2]
    ref, before = _OBLIQUE_REF["ref"]
    vt, _, wall = oblique_tangential(safety)
    out["wall"] += wall
    out["oblique_tangential_error"] = abs(vt - ref) / abs(before - ref)
    return out


def _impact(bed: Path, work: Path, tag: str, sets=()):
    from ..analysis.report import analyse_run
    from ..stages.impact import run_impact
    deck, text = _deck_from_text(SMALL_IMPACT.format(bed=bed), work / f"{tag}.toml", sets)
    out = work / f"{tag}.h5"
    t = time.perf_counter()
    res = run_impact(deck, text, out, _Quiet(), force=True)
    wall = time.perf_counter() - t
    a = analyse_run(str(out))
    import h5py
    with h5py.File(out) as f:
        steps = int(f.attrs["steps"])
        n = int(f["grains/id"].shape[0])
    return dict(wall=wall, radius=a["transient_radius"], depth=a["max_depth"], t_max=a["t_max_depth"],
                ejecta=res["ejected"], energy_error=res["energy_error"], rate=n * steps / wall, steps=steps)


def deposit_methods(work: Path, seeds=(3, 4, 5), say=None) -> dict:
    """The two deposit methods on the small bed, three seeds each: bed measures, wall time and the
    crater radius of the small impact into each; per method the mean and the seed scatter (std)."""
    from ..stages.deposit import run_deposit
    rows = []
    for method in ("sequential", "fall"):
        for seed in seeds:
            deck, text = _deck_from_text(SMALL_BED, work / "bed_m.toml",
                                         [f"deposit.method={method}", f"particles.seed={seed}"])
            out = work / f"bed_{method}_{seed}.h5"
            t = time.perf_counter()
            r = run_deposit(deck, text, out, _Quiet(), force=True)
            wd = time.perf_counter() - t
            imp = _impact(out, work, f"imp_{method}_{seed}")
            rows.append(dict(method=method, seed=seed, bed_wall=wd, porosity=r["porosity"],
                             bulk_porosity=r["bulk_porosity"], contacts=r["contacts_per_grain"],
                             surface=r["surface_height"], roughness=r["roughness"], settled=bool(r["settled"]),
                             radius=imp["radius"], depth=imp["depth"], impact_wall=imp["wall"]))
            if say:
                say(f"verify: deposit.method = {method}, seed {seed}: porosity {r['porosity']:.4f}, "
                    f"{wd:.1f} s; crater radius {imp['radius']:.4g} m")
    summary = {}
    for method in ("sequential", "fall"):
        mine = [r for r in rows if r["method"] == method]
        summary[method] = {k: dict(mean=float(np.mean([r[k] for r in mine])), std=float(np.std([r[k] for r in mine],
                                                                                                 ddof=1)))
                           for k in ("porosity", "bulk_porosity", "contacts", "surface", "roughness", "radius",
                                     "bed_wall")}
    return dict(rows=rows, summary=summary)


def _rel(a, b):
    if a is None or b is None or not np.isfinite(a) or not np.isfinite(b) or b == 0:
        return float("nan")
    return abs(a / b - 1)


def run(outdir: Path, quick: bool = True, console=None) -> dict:
    from ..stages.deposit import run_deposit
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    say = console.print if console is not None else (lambda *a, **k: None)
    work = Path(tempfile.mkdtemp(prefix="cratersim-verify-"))
    report = {"knobs": {}}
    safeties = [0.05, 0.1, 0.2, 0.4] if quick else [0.025, 0.05, 0.1, 0.2, 0.4, 0.8]
    default_safety = 0.2

    # 1. binary collisions vs Hertz theory
    rows = []
    binary_errors(0.8)  # compile before timing
    for s in safeties + [0.8]:
        b = binary_errors(s)
        rows.append(dict(setting=s, **b))
        say(f"verify: binary collision, safety {s}: {b}")
    report["knobs"]["time.safety (binary collision)"] = dict(default=default_safety, rows=rows,
                                                              errors=["contact_time_error", "peak_force_error",
                                                                      "restitution_error",
                                                                      "oblique_tangential_error"])
    # 2. the bed: reference at the real modulus vs softened falls
    bed_rows = []
    beds = {}
    for E in (None, 1e8, 1e7):
        sets = [f"deposit.youngs_modulus={E if E else 1e9:g}"]  # 1e9: no softening
        deck, text = _deck_from_text(SMALL_BED, work / "bed.toml", sets)
        out = work / f"bed_{E or 'real'}.h5"
        t = time.perf_counter()
        r = run_deposit(deck, text, out, _Quiet(), force=True)
        beds[E] = out
        bed_rows.append(dict(setting=E if E else 1e9, wall=time.perf_counter() - t, porosity=r["porosity"],
                             surface=r["surface_height"]))
        say(f"verify: bed with E_fall = {E or 1e9:g}: porosity {r['porosity']:.4f}, {bed_rows[-1]['wall']:.1f} s")
    ref = bed_rows[0]
    for row in bed_rows:
        row["porosity_error"] = _rel(row["porosity"], ref["porosity"])
        row["surface_error"] = _rel(row["surface"], ref["surface"])
    report["knobs"]["deposit.youngs_modulus (bed, real E = 1e9)"] = dict(default=1e8, rows=bed_rows,
                                                                           errors=["porosity_error", "surface_error"])
    bed = beds[1e8]
    # 2b. the deposit methods, three seeds each
    report["deposit_methods"] = deposit_methods(work, say=say)
    # 3. impact vs a fine reference
    ref_s = safeties[0] / 4
    refrun = _impact(bed, work, "ref", [f"time.safety={ref_s}"])
    say(f"verify: reference impact at safety {ref_s}: {refrun['wall']:.1f} s")
    imp_rows = []
    for s in safeties:
        r = _impact(bed, work, f"s{s}", [f"time.safety={s}"])
        r.update(setting=s, radius_error=_rel(r["radius"], refrun["radius"]),
                 depth_error=_rel(r["depth"], refrun["depth"]), t_max_error=_rel(r["t_max"], refrun["t_max"]),
                 ejecta_error=_rel(r["ejecta"], refrun["ejecta"]))
        imp_rows.append(r)
        say(f"verify: impact at safety {s}: {r['wall']:.1f} s, radius error {r['radius_error']:.3g}")
    report["knobs"]["time.safety (small impact)"] = dict(default=default_safety, reference=refrun, rows=imp_rows,
                                                          errors=["radius_error", "depth_error", "t_max_error",
                                                                  "ejecta_error"])
    # 3b. the adaptive step against the fixed one at the default safety (setting 1: adaptive)
    ad_rows = []
    for on in (True, False):
        r = _impact(bed, work, f"adaptive_{on}", [f"time.adaptive={str(on).lower()}"])
        r.update(setting=1.0 if on else 0.0, radius_error=_rel(r["radius"], refrun["radius"]),
                 depth_error=_rel(r["depth"], refrun["depth"]), energy_error=abs(r["energy_error"]))
        ad_rows.append(r)
        say(f"verify: time.adaptive = {on}: {r['steps']} steps, {r['wall']:.1f} s, radius error "
            f"{r['radius_error']:.3g}, energy error {r['energy_error']:.3g}")
    report["knobs"]["time.adaptive (small impact; 1 on, 0 off)"] = dict(
        default=1.0, rows=ad_rows, errors=["radius_error", "depth_error", "energy_error"])
    # 4. skin: cost only
    skin_rows = []
    for sk in (0.1, 0.3, 0.6, 1.0):
        r = _impact(bed, work, f"skin{sk}", [f"neighbour.skin={sk}"])
        r.update(setting=sk, radius_error=_rel(r["radius"], imp_rows[[x["setting"] for x in imp_rows].index(default_safety)]["radius"])
                 if default_safety in [x["setting"] for x in imp_rows] else float("nan"))
        skin_rows.append(r)
    report["knobs"]["neighbour.skin (small impact)"] = dict(default=0.3, rows=skin_rows, errors=["radius_error"])
    # 5. elevated g at equal pi_2
    g_rows = []
    for k in (1.0, 4.0):
        r = _impact(bed, work, f"g{k}", [f"gravity.g={9.8 * k}", f"projectile.velocity={15.0 * math.sqrt(k)}"])
        r.update(setting=k, radius_per_a=r["radius"] / 1.5e-3)
        g_rows.append(r)
    for r in g_rows:
        r["radius_error"] = _rel(r["radius_per_a"], g_rows[0]["radius_per_a"])
    report["knobs"]["elevated g at equal pi_2 (k x g, sqrt(k) x U)"] = dict(default=1.0, rows=g_rows,
                                                                          errors=["radius_error"])
    # 6. box size (and grain count) of a scaled scene at the same bed depth
    box_rows = []
    for Lb in ((0.038, 0.03, 0.022) if quick else (0.046, 0.038, 0.03, 0.022)):
        cnt = int(round(1600 * (Lb / 0.03) ** 2))
        deck, text = _deck_from_text(SMALL_BED, work / "bedL.toml",
                                     [f"box.size=[{Lb}, {Lb}, 0.04]", f"particles.count={cnt}"])
        outb = work / f"bed_L{Lb}.h5"
        t = time.perf_counter()
        run_deposit(deck, text, outb, _Quiet(), force=True)
        wd = time.perf_counter() - t
        r = _impact(outb, work, f"L{Lb}")
        r.update(setting=Lb, grains=cnt, wall=r["wall"] + wd)
        box_rows.append(r)
        say(f"verify: box {Lb} m ({cnt} grains): radius {r['radius']:.4g} m, {r['wall']:.1f} s")
    for r in box_rows:
        r["radius_error"] = _rel(r["radius"], box_rows[0]["radius"])
        r["depth_error"] = _rel(r["depth"], box_rows[0]["depth"])
    report["knobs"]["box size of a scaled scene (m, same depth)"] = dict(default=0.03, rows=box_rows,
                                                                       errors=["radius_error", "depth_error"])
    # 7. paper-scale cost from the measured rate
    rate = float(np.median([r["rate"] for r in imp_rows]))
    paper = []
    for s in safeties + [0.8]:
        dt, psteps = paper_impact_cost(s)
        paper.append(dict(safety=s, dt=dt, particle_steps=psteps, hours=psteps / rate / 3600))
    report["paper_cost"] = dict(rate=rate, rows=paper,
                                note="rate: median particle-steps/s of the small impacts measured here")
    (outdir / "verify.json").write_text(json.dumps(report, indent=1, default=float))
    try:
        _plot(report, outdir / "work_precision.png")
        report["figure"] = str(outdir / "work_precision.png")
    except ImportError:
        report["figure"] = None
    return report


def _plot(report, path):
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    knobs = [k for k in report["knobs"] if any(np.isfinite(r.get(e, np.nan)) and r.get(e, 0) > 0
                                               for r in report["knobs"][k]["rows"] for e in report["knobs"][k]["errors"])]
    ncol = min(3, len(knobs))
    nrow = (len(knobs) + ncol - 1) // ncol
    fig = Figure(figsize=(5 * ncol, 4.0 * nrow))
    for i, name in enumerate(knobs):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        kn = report["knobs"][name]
        for e in kn["errors"]:
            xs = [r["wall"] for r in kn["rows"] if np.isfinite(r.get(e, np.nan)) and r.get(e, 0) > 0]
            ys = [r[e] for r in kn["rows"] if np.isfinite(r.get(e, np.nan)) and r.get(e, 0) > 0]
            if xs:
                ax.loglog(xs, ys, "o-", label=e.replace("_", " "))
            for r in kn["rows"]:
                if r["setting"] == kn["default"] and np.isfinite(r.get(e, np.nan)) and r.get(e, 0) > 0:
                    ax.loglog([r["wall"]], [r[e]], "k*", ms=12)
        for r in kn["rows"]:
            ys = [r[e] for e in kn["errors"] if np.isfinite(r.get(e, np.nan)) and r.get(e, 0) > 0]
            if ys:
                ax.annotate(f"{r['setting']:g}", (r["wall"], max(ys)), fontsize=7)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("relative error")
        ax.legend(fontsize=7)
    fig.suptitle("cratersim work-precision (star: default)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def print_report(report, rc):
    """The report's tables on the rich console rc, readable at its width (console.print_table)."""
    from ..console import print_table
    for name, kn in report["knobs"].items():
        rows = []
        for r in kn["rows"]:
            star = " (default)" if r["setting"] == kn["default"] else ""
            rows.append((f"{r['setting']:g}{star}", f"{r['wall']:.2f}",
                         *[f"{r.get(e, float('nan')):.3g}" for e in kn["errors"]]))
        print_table(rc, name, ("setting", "wall s", *kn["errors"]), rows)
    dm = report.get("deposit_methods")
    if dm:
        rows = []
        for k, fmt in (("porosity", ".4f"), ("bulk_porosity", ".4f"), ("contacts", ".2f"), ("surface", ".4g"),
                       ("radius", ".4g"), ("bed_wall", ".1f")):
            rows.append((k.replace("_", " ") + (" (m)" if k in ("surface", "radius") else " (s)" if k == "bed_wall"
                                                else ""),
                         *[f"{dm['summary'][m][k]['mean']:{fmt}} +- {dm['summary'][m][k]['std']:{fmt}}"
                           for m in ("sequential", "fall")]))
        print_table(rc, "deposit.method: small bed, three seeds each (mean +- seed std)",
                    ("quantity", "sequential", "fall"), rows)
    pc = report["paper_cost"]
    rows = [(f"{r['safety']:g}", f"{r['dt']:.3g}", f"{r['particle_steps']:.3g}", f"{r['hours']:.1f}")
            for r in pc["rows"]]
    print_table(rc, f"paper impact (384,000 grains, 40 ms, 300 m/s) at {pc['rate']:.3g} particle-steps/s",
                ("safety", "dt s", "particle-steps", "hours"), rows)
