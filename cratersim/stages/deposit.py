"""Deposit stage: grains placed without overlap settle under gravity; an optional softened
modulus is ramped back to the real one in geometric stages.

deposit.method: "sequential" (default) stacks the grains geometrically, each at rest on three
others, the floor or a wall (cratersim.packing), so the dynamics only relax a bed that is already
in place; "fall" drops a loose jittered lattice (scene.place_grains) from the height it needs.

Settling criterion (checked every deposit.check_interval of simulated time): the largest grain
speed is below deposit.settle_speed AND the mean kinetic energy per grain is below
deposit.settle_ke * m g r (m, r of a mean grain).  The fall stops when it holds or at time.end.
Modulus ramp: E_k = E_soft (E / E_soft)^(k / ramp_stages), k = 1..ramp_stages, each followed by
deposit.ramp_stage_time of relaxation, with dt recomputed for E_k.  Each stage's elastic energy
jump is booked as work_modulus in the energy budget, and the surface height, contacts per grain
and largest speed after every stage go to /deposit/stages: the bed must stay put.  After the last
stage the bed relaxes until the settling criterion holds again (at most
deposit.final_settle_time; still moving: exit 3, no bed written).
"""
from __future__ import annotations

import math
import time as _time
from pathlib import Path

import numpy as np

from ..bed import measure_bed
from ..io.files import Output, read_state, save_state
from ..errors import StabilityError
from ..physics.tables import build_tables, material_names
from ..physics.timestep import time_step
from ..scene import grain_radii, initial_positions, make_simulation
from ..solver import Simulation, dot
from ..parallel.comm import is_writer
from .common import Runner, wall_time


def plan(deck):
    """Derived numbers for `cratersim check` and for the run itself."""
    n = deck.n_grains
    names = material_names(deck)
    g = 0
    p = deck.particles
    radii = grain_radii(deck, n)
    rmin = float(radii.min())
    # a softened modulus serves the fall; a stacked bed is relaxed at the real one (a ramp would
    # only inject energy into a bed that is already in place)
    E_fall = deck.deposit.youngs_modulus if deck.deposit.method == "fall" else None
    over = {p.material: E_fall} if E_fall else {}
    tables_fall = build_tables(deck, names, over)
    tables_real = build_tables(deck, names)
    if deck.deposit.method == "sequential":
        # grains start at rest on their supports: the bed's settling under its weight is a drop of
        # far less than a radius; bound it by a fall of one largest radius
        top = 0.0
        v_max = math.sqrt(2.0 * deck.gravity.g * float(radii.max()))
    else:
        # loose placement height bounds the fall speed
        s = 2.0 * float(radii.max()) * (1.0 + deck.deposit.fall_gap)
        nx = int(deck.box.size[0] // s)
        ny = int(deck.box.size[1] // s)
        layers = math.ceil(n / max(1, nx * ny))
        top = layers * s
        v_max = math.sqrt(2.0 * deck.gravity.g * top) if deck.gravity.g > 0 else 1.0
    v_max = max(v_max, 0.1)
    lim_fall = time_step(deck, tables_fall, g, rmin, v_max)
    lim_real = time_step(deck, tables_real, g, rmin, v_max)
    return dict(n=n, radii=radii, tables_fall=tables_fall, tables_real=tables_real, fall_top=top,
                v_max=v_max, limits_fall=lim_fall, limits_real=lim_real, E_fall=E_fall)


def _grid_top(deck, top):
    return max(deck.box.size[2], top + 2 * deck.particles.nominal_radius)


def run_deposit(deck, deck_text: str, out_path: Path, console, force=False, until=None, threads=None):
    pl = plan(deck)
    n = pl["n"]
    radii = pl["radii"]
    w0 = _time.time()
    pos, placed = initial_positions(deck, n, radii)
    t_place = _time.time() - w0
    sim = make_simulation(deck, pos, radii, tables=pl["tables_fall"], grid_top=_grid_top(deck, float(pos[:, 2].max())))
    sim.E_override = {deck.particles.material: pl["E_fall"]} if pl["E_fall"] else {}
    sim.set_dt(pl["limits_fall"].dt)
    out = Output(out_path, "bed", deck_text, n, radii, np.zeros(n, np.int64), material_names(deck), force=force)
    progress = dict(phase="fall", ramp_k=0, stages=[], check_dt=deck.deposit.check_interval,
                    next_check=deck.deposit.check_interval, settled=False, settle_time=None,
                    wall_start=w0, placement_wall=t_place,
                    placement_unrested=placed.get("unrested", 0))
    console.print(f"deposit: {n} grains placed by deposit.method = {deck.deposit.method} in {t_place:.1f} s, "
                  f"dt = {sim.dt:.3g} s ({pl['limits_fall'].limit}), E = {sim.tables.E[0]:.3g} Pa")
    return _continue(sim, out, progress, deck, deck_text, out_path, console, until)


def resume_deposit(ck, deck, deck_text, ckpt_path, console, until=None):
    import json
    progress = json.loads(ck.attrs["progress"])
    sim = Simulation.from_checkpoint(read_state(ck["state"]), deck)
    ck.close()
    out_path = Path(progress["out_path"])
    out = Output(out_path, "bed", deck_text, sim.state.n, None, None, None, resume=progress["out_counts"])
    return _continue(sim, out, progress, deck, deck_text, out_path, console, until)


def _settled(sim, deck) -> bool:
    s = sim.state
    vmax = sim.max_speed()
    g = max(deck.gravity.g, 1e-12)
    m = float(np.mean(s.mass))
    r = float(np.mean(s.rad))
    ke = 0.5 * dot(s.mass, np.einsum("ij,ij->i", s.vel, s.vel)) / s.n
    return vmax < deck.deposit.settle_speed and ke < deck.deposit.settle_ke * m * g * r


def _continue(sim, out, progress, deck, deck_text, out_path, console, until):
    progress["out_path"] = str(out_path)
    ckpt = Path(str(out_path) + ".ckpt")
    runner = Runner(sim, out, progress, deck_text, "deposit", ckpt, console, until=until)
    p = progress
    with runner:
        if p["phase"] == "fall":
            r = runner.run_until(deck.time.end, "fall", stop=lambda: _settled(sim, deck))
            if r == "until":
                out.close()
                return dict(status="until", checkpoint=str(ckpt), time=sim.time)
            p["settled"] = r == "stopped"
            p["settle_time"] = sim.time
            if not p["settled"]:
                console.warn(f"the bed did not meet the settling criterion by time.end = {deck.time.end} s "
                             f"(largest speed {sim.max_speed():.3g} m/s); continuing with what there is")
            p["phase"] = "ramp"
            p["ramp_start"] = None
        if p["phase"] == "ramp":
            E_soft = sim.E_override.get(deck.particles.material) if sim.E_override else None
            E_real = deck.materials[deck.particles.material].youngs_modulus
            ns = deck.deposit.ramp_stages if (E_soft and E_soft != E_real) else 0
            names = material_names(deck)
            while p["ramp_k"] < ns:
                if p["ramp_start"] is None:
                    k = p["ramp_k"] + 1
                    Ek = E_soft * (E_real / E_soft) ** (k / ns)
                    e_before = sim.energies()
                    sim.E_override = {deck.particles.material: Ek} if k < ns else {}
                    sim.set_tables(build_tables(deck, names, sim.E_override))
                    e_after = sim.energies()
                    # the Hertz springs' energy jumps with E: a source.  (The tangential springs'
                    # jump is booked, like every change of k_s, in dissipated_tangential.)
                    sim.work_modulus += e_after["elastic_normal"] - e_before["elastic_normal"]
                    lim = time_step(deck, sim.tables, 0, float(sim.state.rad.min()),
                                    max(sim.max_speed(), deck.deposit.settle_speed, 0.1))
                    sim.rebase_time()
                    sim.set_dt(lim.dt)
                    p["ramp_start"] = sim.time
                    runner.reset_energy_reference()
                k = p["ramp_k"] + 1
                r = runner.run_until(p["ramp_start"] + deck.deposit.ramp_stage_time, f"ramp {k}/{ns}")
                if r == "until":
                    out.close()
                    return dict(status="until", checkpoint=str(ckpt), time=sim.time)
                p["stages"].append(_stage_row(sim, deck))
                p["ramp_k"] = k
                p["ramp_start"] = None
            p["phase"] = "final" if ns > 0 and deck.deposit.final_settle_time > 0 else "done"
            p["final_start"] = sim.time
            p["next_check"] = sim.time + p["check_dt"]
        if p["phase"] == "final":
            # the real modulus: relaxed until the settling criterion holds again
            t_end = p["final_start"] + deck.deposit.final_settle_time
            r = runner.run_until(t_end, "final settle", stop=lambda: _settled(sim, deck))
            if r == "until":
                out.close()
                return dict(status="until", checkpoint=str(ckpt), time=sim.time)
            ok = r == "stopped" or _settled(sim, deck)
            if not ok and not p["settled"]:
                console.warn(f"the bed still moves {deck.deposit.final_settle_time:g} s after the last modulus ramp "
                             f"stage, as it did before the ramp (largest speed {sim.max_speed():.3g} m/s)")
            elif not ok:
                # the fall had settled: the ramp set the bed moving
                runner.checkpoint()
                out.close()
                raise StabilityError(
                    f"the bed still moves {deck.deposit.final_settle_time:g} s after the last modulus ramp stage "
                    f"(largest speed {sim.max_speed():.3g} m/s, deposit.settle_speed = {deck.deposit.settle_speed:g}"
                    f" m/s): {out_path} is left an unfinished deposit (no /bed, no /state; an impact refuses it), the "
                    f"state is in {ckpt}. Raise deposit.final_settle_time or "
                    f"deposit.ramp_stage_time, or use more deposit.ramp_stages.")
            p["settled"] = ok
            p["phase"] = "done"
        runner.observe(force_all=True)
    return _finish(sim, out, p, deck, console, ckpt)


def _stage_row(sim, deck):
    cpg = sim.contacts_per_grain()
    m = measure_bed(sim.by_id("pos"), sim.by_id("rad"), deck.box.size, cpg)
    return dict(youngs_modulus=float(sim.tables.E[0]), dt=sim.dt, time=sim.time,
                surface_height=m["surface_height"], contacts_per_grain=m["contacts_per_grain"],
                max_speed=sim.max_speed())


def _finish(sim, out, p, deck, console, ckpt):
    rho = deck.materials[deck.particles.material].density
    cpg = sim.contacts_per_grain()
    pos, rad = sim.by_id("pos"), sim.by_id("rad")
    m = measure_bed(pos, rad, deck.box.size, cpg, density=rho)
    # all grains over the box up to the surface: the porosity a paper quotes for "N grains in a box"
    L = deck.box.size
    bulk = 1.0 - float(np.sum(4.0 / 3.0 * math.pi * rad ** 3)) / (L[0] * L[1] * m["surface_height"])
    out.attrs("bed", surface_height=m["surface_height"], porosity=m["porosity"],
              bulk_density=m["bulk_density"], contacts_per_grain=m["contacts_per_grain"],
              region=m["region"], settled=bool(p["settled"]), settle_time=float(p["settle_time"] or 0.0),
              youngs_modulus_fall=float((deck.deposit.youngs_modulus if deck.deposit.method == "fall" else None)
                                        or deck.materials[deck.particles.material].youngs_modulus),
              grain_density=rho, method=p.get("method", deck.deposit.method), bulk_porosity=bulk,
              roughness=m["roughness"], placement_wall_time=float(p.get("placement_wall", 0.0)),
              placement_unrested=int(p.get("placement_unrested", 0)))
    out.attrs("bed", **p.get("bed_attrs", {}))  # what an imported bed adds (stages.importbed)
    if p["stages"]:
        cols = p["stages"][0].keys()
        for c in cols:
            out.table("deposit", c, np.array([row[c] for row in p["stages"]]))
    g = out.f.require_group("state")
    for k in list(g.keys()):
        del g[k]
    save_state(g, sim)
    wall = wall_time(p)
    out.attrs(None, complete=True, wall_time=wall, steps=sim.step, final_time=sim.time)
    out.close()
    if ckpt.exists() and is_writer():
        ckpt.unlink()  # the bed file holds the final state; the checkpoint has served
    rows = [("grains", sim.state.n), ("simulated time", f"{sim.time:.4g} s"), ("steps", sim.step),
            ("settled", p["settled"]), ("surface height", f"{m['surface_height']:.4g} m"),
            ("porosity (central volume)", f"{m['porosity']:.3f}"), ("porosity (whole bed)", f"{bulk:.3f}"),
            ("bulk density", f"{m['bulk_density']:.4g} kg/m^3"), ("surface roughness (rms)", f"{m['roughness']:.3g} m"),
            ("contacts per grain", f"{m['contacts_per_grain']:.2f}"), ("wall time", f"{wall:.1f} s")]
    for st in p["stages"]:
        rows.append((f"ramp E={st['youngs_modulus']:.3g}", f"surface {st['surface_height']:.4g} m, "
                     f"contacts {st['contacts_per_grain']:.2f}, vmax {st['max_speed']:.2g} m/s"))
    console.table(f"bed written to {out.path}", rows)
    return dict(status="done", **{k: m[k] for k in ("surface_height", "porosity", "contacts_per_grain", "roughness")},
                bulk_porosity=bulk,
                settled=p["settled"], time=sim.time, steps=sim.step, wall=wall)
