"""`cratersim check`: the resolved deck and the numbers it implies, and a prediction of the wall
time from a particle-step rate of this machine.

The rate, in this order (man/cratersim.1, check):
1. recorded: the rate a finished deposit or impact on this host recorded (rates.py), for the
   same stage, friction on/off and thread count, from a run of at least MEASURE_GRAINS / 2
   grains (or the deck's own count, if smaller); of those the one nearest in grain count;
2. measured now: a short timed run of a piece of the deck's own scene (measure_rate), at most
   MEASURE_GRAINS grains, after priming (compilation and the first list build left out);
3. nominal: NOMINAL_RATE, a number written here, said to be one.
`--measure` skips 1, `--no-measure` skips 2.
"""
from __future__ import annotations

import math
import sys
import time as _time

#: nominal particle-steps/s, used only when no rate of this machine can be had (said so): 2
#: threads, the 25k settled bed of bench/bed_throughput.py on the 2-core development machine,
#: the lower end with friction (the measurement: docs/performance.md)
NOMINAL_RATE = {True: 1.3e7, False: 3.0e7}
#: the largest piece of the scene check times
MEASURE_GRAINS = 20000
#: the timed part of the measurement: at least MEASURE_MIN_STEPS steps and MEASURE_MIN_S
#: seconds, at most MEASURE_MAX_S seconds (after priming and MEASURE_WARM_STEPS untimed steps)
MEASURE_MIN_STEPS = 200
MEASURE_MIN_S = 1.0
MEASURE_MAX_S = 3.0
MEASURE_WARM_STEPS = 20


def bytes_per_grain(tangent: bool, nb: int = 0, roll: bool = False, coh: bool = False) -> float:
    """State bytes per grain, less the fixed batch buffers (State.fixed_bytes); roll: rolling
    resistance (its histories are twice as wide); coh: JKR adhesion (one more history column)."""
    from .state import State
    n = 2000
    st = State(n, nb, tangent, 1, roll=roll, coh=coh)
    return (st.bytes() - st.fixed_bytes()) / n


def _adaptive(deck) -> bool:
    """The step follows the flow: time.adaptive with an automatic dt, in an impact (the deposit
    keeps its fixed steps)."""
    return deck.impact is not None and deck.time.dt == "auto" and bool(deck.time.adaptive)


def plan_run(deck) -> dict:
    """The stage's numbers: rows for the table, grains, dt, steps (an upper bound for a deposit,
    which stops once settled), friction on/off, and what measure_rate needs."""
    from .physics.tables import build_tables, material_names
    from .physics.timestep import time_step
    rows = []
    tangent = deck.contact.friction > 0 or deck.walls.friction > 0
    if deck.impact is None:
        from .stages.deposit import plan
        pl = plan(deck)
        n = pl["n"]
        lf, lr = pl["limits_fall"], pl["limits_real"]
        rows += [("stage", "deposit"), ("grains", f"{n}")]
        if deck.particles.distribution != "uniform":
            r = pl["radii"]
            rows += [("grain radii", f"{r.min():.3g} .. {r.max():.3g} m, size ratio {r.max() / r.min():.3g} "
                                     f"(particles.distribution = \"{deck.particles.distribution}\")")]
        rows += [
                 ("largest expected closing speed",
                  f"{lf.v_max:.3g} m/s (free fall from {pl['fall_top']:.3g} m)" if deck.deposit.method == "fall"
                  else f"{lf.v_max:.3g} m/s (a stacked bed settling: bounded by a fall of one radius)"),
                 ("Rayleigh time (fall modulus)", f"{lf.rayleigh:.4g} s"),
                 ("Hertz contact time at that speed", f"{lf.hertz:.4g} s"),
                 ("dt for the fall", f"{lf.dt:.4g} s, set by {lf.limit} x safety {lf.safety:g}"),
                 ("dt at the real modulus", f"{lr.dt:.4g} s, set by {lr.limit}")]
        steps_fall = math.ceil(deck.time.end / lf.dt)
        # the modulus ramp after the fall (stages/deposit.py): E_k = E_soft (E / E_soft)^(k / ns),
        # each stage deposit.ramp_stage_time long at the dt for E_k and the settled bed's speeds
        E_soft = pl["E_fall"]
        E_real = deck.materials[deck.particles.material].youngs_modulus
        ns = deck.deposit.ramp_stages if (E_soft and E_soft != E_real) else 0
        steps_ramp = 0
        names = material_names(deck)
        rmin = float(pl["radii"].min())
        lim = None
        for k in range(1, ns + 1):
            Ek = E_soft * (E_real / E_soft) ** (k / ns)
            tb = build_tables(deck, names, {deck.particles.material: Ek} if k < ns else {})
            lim = time_step(deck, tb, 0, rmin, max(deck.deposit.settle_speed, 0.1))
            steps_ramp += math.ceil(deck.deposit.ramp_stage_time / lim.dt)
        # after the ramp, at the real modulus, until settled (a deck key not in every tree yet)
        final = float(getattr(deck.deposit, "final_settle_time", 0.0) or 0.0)
        if lim is not None and final > 0:
            steps_ramp += math.ceil(final / lim.dt)
        return dict(stage="deposit", grains=n, dt=lf.dt, steps=steps_fall + steps_ramp, steps_fall=steps_fall,
                    steps_ramp=steps_ramp, tangent=tangent, rows=rows, deposit_plan=pl)
    from .stages.impact import plan_impact, refuse_impact
    ip = plan_impact(deck)
    refuse_impact(deck, ip)
    lim = ip["limits"]
    rows += [("stage", "impact"), ("bed", deck.impact.bed), ("grains", f"{ip['n']}"),
             ("projectile", f"a = {deck.projectile.radius:g} m, m = {ip['m_p']:.4g} kg, U = "
                            f"{ip['speed']:g} m/s, angle {ip['fall']['angle']:g} deg"),
             *([("drop (projectile.height)", f"{deck.projectile.height:g} m from {deck.projectile.velocity:g} m/s: "
                                             f"at the surface after {ip['fall']['time']:.4g} s")]
               if deck.projectile.height is not None else []),
             ("pi_2 = 3.22 g a / U^2", f"{ip['pi2']:.4g}"),
             ("Rayleigh time", f"{lim.rayleigh:.4g} s"),
             ("Hertz contact time at U (grain-projectile)", f"{lim.hertz:.4g} s"),
             ("dt", f"{lim.dt:.4g} s, set by {lim.limit} x safety {lim.safety:g}"),
             ("expected peak projectile overlap", f"{ip['overlap_ratio']:.3g} of a grain radius "
                                                  f"(limit impact.max_overlap = {deck.impact.max_overlap:g})")]
    steps = math.ceil(deck.time.end / lim.dt)
    return dict(stage="impact", grains=ip["n"], dt=lim.dt, steps=steps, tangent=tangent, rows=rows,
                impact_plan=ip)


# -- the rate -------------------------------------------------------------------------------

def threads_now() -> int:
    """The numba threads a run started like this check would get."""
    import numba
    return int(numba.config.NUMBA_NUM_THREADS)


def choose_rate(deck, pr: dict, measure: bool | None, warn) -> dict:
    """rate (particle-steps/s), source ("recorded" | "measured" | "nominal"), detail (a line
    saying where it came from) and what the source adds.  measure: True always measure, False
    never, None measure only without a recorded rate."""
    from . import rates
    threads = threads_now()
    if measure is not True:
        entries, problem = rates.load()
        if problem:
            warn(f"rates file {problem}; " + ("measuring a rate instead" if measure is None and not entries
                                              else "its other entries are used"))
        rec = rates.pick(entries, pr["stage"], pr["tangent"], threads, pr["grains"],
                         min(pr["grains"], MEASURE_GRAINS) // 2 or 1)
        if rec is not None:
            date = rec["date"][:16].replace("T", " ")
            return dict(rate=float(rec["rate"]), source="recorded",
                        detail=f"last run on this host {date} UTC: {rec['stage']} of {rec['grains']} grains, "
                               f"{rec['steps']} steps{_in(rec.get('wall_s'))}, {rec['threads']} "
                               f"thread{'s' * (rec['threads'] != 1)}",
                        recorded=rec, threads=threads)
    if measure is not False:
        busy = _load_average()
        if busy is not None:
            warn(f"this machine is busy (load average {busy[0]:.1f} on {busy[1]} cores): the rate measured now is "
                 f"what a run would get beside that load, not on an idle machine; beside a running stage it can "
                 f"be tens of times lower than the stage's own rate (check --no-measure, or measure when it is idle)")
        try:
            m = measure_rate(deck, pr)
        except Exception as exc:  # noqa: BLE001 - a prediction is not worth a failed check
            warn(f"the timed run of the deck's scene failed ({type(exc).__name__}: {exc}); "
                 f"using the nominal rate")
        else:
            busy_note = f"; the machine was busy, load {busy[0]:.1f} on {busy[1]} cores" if busy else ""
            return dict(rate=m["rate"], source="measured",
                        detail=f"measured now: {m['grains']} grains, {m['steps']} steps, {m['threads']} "
                               f"thread{'s' * (m['threads'] != 1)} ({m['scene']}){busy_note}",
                        measured=m, threads=threads, busy=busy is not None)
    rate = NOMINAL_RATE[pr["tangent"]]
    return dict(rate=rate, source="nominal",
                detail="nominal, not measured (2 threads, 25k settled bed, 2-core development machine)",
                threads=threads)


def _in(wall) -> str:
    try:
        return f" in {_hms(float(wall))}" if wall is not None and float(wall) > 0 else ""
    except (TypeError, ValueError):
        return ""


def _load_average():
    """(1-minute load average, cores) when other work holds half the cores or more, else None."""
    import os
    try:
        la = os.getloadavg()[0]
    except (OSError, AttributeError):
        return None
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return (la, cores) if la >= max(1.0, 0.5 * cores) else None


def _piece_deck(deck, shrink: float):
    """The deck in a box shrunk by `shrink` in x and y (the same depth)."""
    L = deck.box.size
    box = deck.box.model_copy(update={"size": (L[0] * shrink, L[1] * shrink, L[2])})
    return deck.model_copy(update={"box": box})


def _deposit_piece(deck, pr):
    """The deck's first grains placed as the deposit places them (deposit.method), in a box
    shrunk sideways so that the piece is as deep as the whole bed; at the fall's modulus and dt."""
    from . import scene
    pl = pr["deposit_plan"]
    n = pr["grains"]
    m = min(n, MEASURE_GRAINS)
    piece = _piece_deck(deck, math.sqrt(m / n)) if m < n else deck
    radii = pl["radii"][:m]
    place = getattr(scene, "initial_positions", None) or scene.place_grains  # by deposit.method where it exists
    pos = place(piece, m, radii)
    if isinstance(pos, tuple):  # (positions, what the placement reports)
        pos = pos[0]
    top = max(piece.box.size[2], float(pos[:, 2].max()) + 2 * deck.particles.nominal_radius)
    sim = scene.make_simulation(piece, pos, radii, tables=pl["tables_fall"], grid_top=top)
    sim.set_dt(pr["dt"])
    method = getattr(deck.deposit, "method", "fall")
    what = "fall: no contacts yet, faster than the bed it makes" if method == "fall" else method
    return sim, f"the deposit's start ({what}){', a column of the box' if m < n else ''}"


def _impact_piece(deck, pr):
    """A central column of the bed file, all its depth, at most MEASURE_GRAINS grains, walls
    around it, the projectile at its start above it; at the impact's dt."""
    import numpy as np
    from .io.files import open_cratersim
    from .scene import make_simulation
    ip = pr["impact_plan"]
    with open_cratersim(deck.impact.bed, kinds=("bed",)) as f:
        pos = f["state/pos"][...]
        rad = f["state/rad"][...]
        vel = f["state/vel"][...]
        mat = f["state/mat"][...]
    n = len(rad)
    L = deck.box.size
    cx, cy = 0.5 * L[0], 0.5 * L[1]
    shrink = 1.0
    if n > MEASURE_GRAINS:
        shrink = math.sqrt(MEASURE_GRAINS / n)
        hx, hy = 0.5 * L[0] * shrink, 0.5 * L[1] * shrink
        # whole grains only: none starts across the column's new walls
        keep = (np.abs(pos[:, 0] - cx) <= hx - rad) & (np.abs(pos[:, 1] - cy) <= hy - rad)
        pos = pos[keep] - np.array([cx - hx, cy - hy, 0.0])
        rad, vel, mat = rad[keep], vel[keep], mat[keep]
    piece = _piece_deck(deck, shrink) if shrink < 1 else deck
    P = piece.box.size
    pr_ = deck.projectile
    rg = ip["grain_radius"]
    c = np.array([0.5 * P[0], 0.5 * P[1]])
    near = np.hypot(pos[:, 0] - c[0], pos[:, 1] - c[1]) < pr_.radius + rad
    top = float(np.max(pos[near, 2] + rad[near])) if np.any(near) else float(np.max(pos[:, 2] + rad))
    th = math.radians(pr_.angle)
    direc = np.array([math.sin(th), 0.0, -math.cos(th)])
    start = np.array([c[0], c[1], top]) - direc * (pr_.radius + pr_.gap * rg)
    start[2] = max(start[2], top + pr_.radius + pr_.gap * rg)
    body = dict(pos=start, vel=pr_.velocity * direc, radius=pr_.radius, material=ip["pm"])
    sim = make_simulation(piece, pos, rad, vel=vel, mat=mat, tables=ip["tables"], bodies=[body],
                          grid_top=max(P[2], top + 4 * rg))
    sim.set_dt(pr["dt"])
    return sim, f"the bed file{', a central column' if shrink < 1 else ''}, the projectile fired"


def measure_rate(deck, pr: dict) -> dict:
    """Time a piece of the deck's scene: particle-steps per second of the kernels after priming
    and MEASURE_WARM_STEPS untimed steps (compilation and the first list build left out)."""
    import numba
    t0 = _time.perf_counter()
    sim, scene = (_deposit_piece if pr["stage"] == "deposit" else _impact_piece)(deck, pr)
    sim.prime()  # compiles (or loads) the kernels, builds the lists
    sim.advance(MEASURE_WARM_STEPS)
    t_ready = _time.perf_counter()
    steps, chunk = 0, 10
    while True:
        w0 = _time.perf_counter()
        steps += sim.advance(chunk)
        w = _time.perf_counter() - t_ready
        if (steps >= MEASURE_MIN_STEPS and w >= MEASURE_MIN_S) or w >= MEASURE_MAX_S:
            break
        per = (_time.perf_counter() - w0) / chunk
        chunk = int(max(1, min(4 * chunk, 0.25 / per if per > 0 else 4 * chunk)))
    n = int(sim.state.n)
    return dict(rate=steps * n / w, grains=n, steps=int(steps), seconds=w, threads=int(numba.get_num_threads()),
                setup_s=t_ready - t0, scene=scene)


# -- the report -----------------------------------------------------------------------------

def plan_json(deck, measure: bool | None = None, warn=None) -> tuple[dict, dict, dict]:
    """(the plan as a JSON-able dict, plan_run's dict, choose_rate's dict)."""
    warn = warn or (lambda m: None)
    pr = plan_run(deck)
    rt = choose_rate(deck, pr, measure, warn)
    ps = pr["steps"] * pr["grains"]
    from .state import batch_bytes
    roll = deck.contact.rolling_friction > 0 or deck.wall_rolling > 0 or any(
        (p.rolling_friction or 0) > 0 for p in deck.contact.pairs)
    coh = deck.cohesive
    bpg, fixed = bytes_per_grain(pr["tangent"] or roll or coh, roll=roll, coh=coh), batch_bytes(pr["grains"])
    pr.update(bytes_per_grain=bpg, fixed_bytes=fixed)
    out = dict(stage=pr["stage"], grains=pr["grains"], dt=pr["dt"], adaptive=_adaptive(deck), steps=pr["steps"],
               particle_steps=ps, predicted_s=ps / rt["rate"], rate=rt["rate"], rate_source=rt["source"],
               rate_detail=rt["detail"], busy=bool(rt.get("busy", False)), threads=rt["threads"],
               friction=pr["tangent"],
               memory_mb=(bpg * pr["grains"] + fixed) / 1e6)
    if pr["stage"] == "deposit":
        out.update(steps_fall=pr["steps_fall"], steps_ramp=pr["steps_ramp"])
    return out, pr, rt


def _hms(s: float) -> str:
    if s < 120:
        return f"{s:.3g} s"
    if s < 7200:
        return f"{s / 60:.3g} min"
    return f"{s / 3600:.3g} h"


def derived(deck, measure: bool | None = None, warn=None) -> list[tuple[str, str]]:
    js, pr, rt = plan_json(deck, measure, warn)
    rows = list(pr["rows"])
    n = pr["grains"]
    tangent = pr["tangent"]
    bpg, fixed = pr["bytes_per_grain"], pr["fixed_bytes"]
    steps = pr["steps"]
    if pr["stage"] == "deposit":
        rows.append(("steps", f"{steps:.4g} at most: {pr['steps_fall']:.4g} to time.end (it stops once "
                              f"settled), {pr['steps_ramp']:.4g} for the modulus ramp and the final settling"))
    else:
        rows.append(("steps to time.end", f"{steps:.4g}"))
    if js["adaptive"]:
        rows.append(("time step", "follows the flow (time.adaptive): the steps above are at the fixed dt, "
                                  "the run takes fewer"))
    rows += [("particle-steps", f"{steps * n:.3g}"),
             ("rate", f"{rt['rate']:.3g} particle-steps/s: {rt['detail']}"),
             ("predicted wall time", f"{_hms(js['predicted_s'])}{' at most' if pr['stage'] == 'deposit' else ''}, "
                                     f"{rt['threads']} thread{'s' * (rt['threads'] != 1)} (start-up apart)"),
             ("memory estimate", f"{(bpg * n + fixed) / 1e6:.1f} MB ({bpg:.0f} bytes per grain, "
                                 f"{fixed / 1e6:.1f} MB fixed)"),
             ("friction and rotation", (f"on, Coulomb limit mu times the "
                                        f"{'total' if deck.contact.friction_cap == 'normal' else 'elastic'} "
                                        f"normal force (contact.friction_cap)")
              if tangent else "off (mu = 0: no history, no rotation)"),
             ("gravity", f"{deck.gravity.g:g} m/s^2" if deck.gravity.g > 0 else "off")]
    return rows


def report(deck, text: str, con, measure: bool | None = None, as_json: bool = False):
    if as_json:
        import contextlib
        import json
        with contextlib.redirect_stdout(sys.stderr):  # stdout holds the JSON object alone
            js, _, _ = plan_json(deck, measure, con.warn)
        sys.stdout.write(json.dumps(js) + "\n")
        sys.stdout.flush()
        return
    rows = derived(deck, measure, con.warn)
    con.print("# resolved deck")
    con.print(text, markup=False)
    con.table("derived", rows)
