"""Impact stage: a projectile (a large body, not binned in the grain cells) fired into a bed.

The bed file is read, never modified.  The projectile starts with its lowest point
projectile.gap grain radii above the highest grain within a projectile radius of the impact
axis (box centre), moving at U at projectile.angle from the vertical (in the x-z plane); or,
dropped (projectile.height), its lowest point that far above it, falling under gravity from
projectile.velocity (projectile_fall: U is then the speed it reaches the surface at).

Ejecta (docs/model.md sec. 4): a grain is ejected the first time it rises wholly above the
pre-impact surface level h (the bed's surface_height), i.e. its centre crosses h + r moving
up; grains that merely jostle in the surface layer are not ejecta.  Its launch time,
position and velocity are interpolated back to that crossing.  Checked every `ejecta` interval (a tenth of a grain radius
of travel at the impact speed, or finer).  Grains whose centre leaves the box (above the box
top, or outside the side walls when there are none) are recorded once in /escaped; they are
kept in the simulation.
"""
from __future__ import annotations

import json
import math
import time as _time
from pathlib import Path

import numpy as np

from ..errors import DeckError
from ..io.files import Output, open_cratersim, read_state, save_state
from ..physics.contact import hertz_peak_overlap
from ..physics.tables import build_tables, material_names
from ..physics.timestep import adaptive_limits, follows_flow, time_step
from ..scene import make_simulation
from ..solver import Simulation
from ..state import copy_history
from ..parallel.comm import is_writer
from .common import Runner, wall_time


def _bed_info(path):
    with open_cratersim(path, kinds=("bed",)) as f:
        if "state" not in f or "bed" not in f:
            raise DeckError(f"impact.bed: {path} holds no final state (an unfinished deposit?)")
        b = dict(f["bed"].attrs)
        n = int(f["state"].attrs["n"])
        rad = f["grains/radius"][...]
    return b, n, rad


def plan_impact(deck):
    if deck.projectile is None:
        raise DeckError("an impact deck needs a [projectile] table")
    b, n, rad = _bed_info(deck.impact.bed)
    names = material_names(deck)
    tables = build_tables(deck, names)
    pr = deck.projectile
    pm = names.index(pr.material)
    m_p = 4.0 / 3.0 * math.pi * pr.radius ** 3 * tables.rho[pm]
    rmin = float(rad.min())
    rg = float(np.mean(rad))
    fall = projectile_fall(pr, deck.gravity.g)
    U = fall["speed"]  # at contact: projectile.velocity, or what a drop reaches
    lim = time_step(deck, tables, 0, rmin, U, body=(pr.radius, m_p, pm))
    mg = 4.0 / 3.0 * math.pi * rg ** 3 * tables.rho[0]
    d = hertz_peak_overlap(mg * m_p / (mg + m_p), rg * pr.radius / (rg + pr.radius), tables.est[0, pm], U)
    pi2 = 3.22 * deck.gravity.g * pr.radius / U ** 2
    return dict(n=n, bed=b, tables=tables, m_p=m_p, pm=pm, limits=lim, overlap_ratio=d / rg, pi2=pi2,
                grain_radius=rg, fall=fall, speed=U)


def projectile_fall(pr, g: float) -> dict:
    """A dropped projectile's flight (projectile.height h, from projectile.velocity U0 at
    projectile.angle theta, under g): its vertical speed at the surface w = sqrt((U0 cos theta)^2
    + 2 g h), reached after t = 2 h / (w + U0 cos theta) (uniform acceleration), its sideways
    travel U0 sin theta t, and its speed and angle there.  No height: U0 and theta at once."""
    if pr.height is None:
        return dict(time=0.0, speed=pr.velocity, angle=pr.angle, travel=0.0, height=0.0)
    th = math.radians(pr.angle)
    u, w0 = pr.velocity * math.sin(th), pr.velocity * math.cos(th)
    w = math.sqrt(w0 * w0 + 2.0 * g * pr.height)
    t = 2.0 * pr.height / (w + w0)
    return dict(time=t, speed=math.hypot(u, w), angle=math.degrees(math.atan2(u, w)), travel=u * t,
                height=pr.height)


def drop_aim(pr, g: float, cx: float) -> float:
    """Where a dropped projectile's centre is (x) when it reaches the surface: cx - a sin(theta_c),
    theta_c the angle of its velocity there, where the gap start (gap 0) puts it."""
    return cx - pr.radius * math.sin(math.radians(projectile_fall(pr, g)["angle"]))


def touch_level(pos, rad, a: float, x: float, y: float, default: float) -> float:
    """The height of the lowest point of a sphere of radius a centred above (x, y) when, lowered
    vertically, it first touches a grain (default where no grain lies under it): the surface a
    drop falls projectile.height onto."""
    rho2 = (pos[:, 0] - x) ** 2 + (pos[:, 1] - y) ** 2
    reach2 = (a + rad) ** 2
    under = rho2 < reach2
    if not np.any(under):
        return default
    return float(np.max(pos[under, 2] + np.sqrt(reach2[under] - rho2[under]))) - a


def projectile_start(pr, top: float, cx: float, cy: float, grain_radius: float, g: float):
    """The projectile's start (position, velocity) over a surface at z = top: its lowest point
    projectile.gap grain radii above it (top: the highest grain top within a projectile radius
    of the impact axis (cx, cy)), moving at U along the impact direction; or, with
    projectile.height, that far above it (top: touch_level under drop_aim), moving at
    projectile.velocity, aimed so that its free fall brings the centre to drop_aim."""
    th = math.radians(pr.angle)
    direc = np.array([math.sin(th), 0.0, -math.cos(th)])
    if pr.height is None:
        gap = pr.gap * grain_radius
        start = np.array([cx, cy, top]) - direc * (pr.radius + gap)
        start[2] = max(start[2], top + pr.radius + gap)
    else:
        x = drop_aim(pr, g, cx) - projectile_fall(pr, g)["travel"]
        start = np.array([x, cy, top + pr.radius + pr.height])
    return start, pr.velocity * direc


def refuse_impact(deck, ip):
    """An impact deck that validates but cannot run on its bed, or would run wrong (DeckError,
    exit 2; man/cratersim.1, STABILITY).  What needs the bed's grains in place is checked by
    _refuse_start once the scene is built."""
    from ..deck import bed_deck_data
    from .check import _floor2, refuse_static_load, refuse_stiff_dashpots
    pr = deck.projectile
    L = deck.box.size
    bed_deck = bed_deck_data(Path(deck.impact.bed)).get("box", {})
    bed_box = bed_deck.get("size")
    bed_per = sorted(bed_deck.get("periodic", []) if not isinstance(bed_deck.get("periodic"), str) else [bed_deck["periodic"]])
    if sorted(deck.box.periodic) != bed_per:
        raise DeckError(
            f"box.periodic = {list(deck.box.periodic)} differs from the bed's sides, {bed_per}: the bed was "
            f"settled against walls or across seams there, and its grains would start in another box. Remove "
            f"box.periodic from the impact deck (it inherits the bed's box).")
    if bed_box is not None and not all(math.isclose(a, b, rel_tol=1e-9) for a, b in zip(L, bed_box)):
        raise DeckError(
            f"box.size = {list(L)} m differs from the box the bed was deposited in, {list(bed_box)} m: its "
            f"grains would start outside the walls or lose the walls that hold them. Remove box.size from the "
            f"impact deck (it inherits the bed's box).")
    if not deck.walls.enabled and deck.gravity.g > 0:
        raise DeckError(
            f"walls.enabled = false with gravity.g = {deck.gravity.g:g} m/s^2: the bed would fall through the "
            f"missing floor (bed and projectile falling together, the pre-impact surface level of the "
            f"ejecta and crater records moving away). Keep the walls, or set gravity.g = 0 in the impact deck.")
    rg = ip["grain_radius"]
    if deck.walls.enabled and pr.height is not None:
        cx, cy = 0.5 * L[0], 0.5 * L[1]
        x0 = projectile_start(pr, 0.0, cx, cy, rg, deck.gravity.g)[0][0]
        if min(x0 - pr.radius, cy - pr.radius) < 0.0:
            raise DeckError(
                f"projectile.height = {pr.height:g} m at projectile.angle = {pr.angle:g} deg: the dropped "
                f"projectile travels {ip['fall']['travel']:.3g} m sideways in its fall, so it would start at "
                f"x = {x0:.4g} m, its radius {pr.radius:g} m across a side wall of the box {list(L)} m (the walls "
                f"act on grains only). Lower projectile.height or projectile.angle, or use a wider box.")
    elif deck.walls.enabled:
        th = math.radians(pr.angle)
        gap = pr.gap * rg
        cx, cy = 0.5 * L[0], 0.5 * L[1]
        x0 = cx - math.sin(th) * (pr.radius + gap)  # the start, beside the axis for an oblique impact
        if min(x0 - pr.radius, cy - pr.radius) < 0.0:
            a_max = min(cy, (cx - math.sin(th) * gap) / (1.0 + math.sin(th)))
            raise DeckError(
                f"projectile.radius = {pr.radius:g} m at projectile.angle = {pr.angle:g} deg does not fit the box "
                f"{list(L)} m: it would start across a side wall, and the walls act on grains only, so it would "
                f"cut through them. Use projectile.radius <= {_floor2(a_max):.2g} m (a crater needs several "
                f"projectile radii of bed around it), a smaller projectile.angle, or a bed in a wider box.")
    g = deck.particles.material
    refuse_stiff_dashpots(deck, [g] + ([pr.material] if pr.material != g else []))
    refuse_static_load(deck, [(ip["tables"], ip["n"], rg, ip["limits"].dt, "the impact")])
    if deck.time.dt != "auto":
        _, _, rad = _bed_info(deck.impact.bed)
        rmin = float(rad.min())
        step = ip["speed"] * float(deck.time.dt)
        lm = ip["limits"]
        auto = lm.safety * min(lm.rayleigh, lm.hertz / 5.0)
        lim = deck.guard.max_overlap
        if step > lim * rmin:
            raise DeckError(
                f"time.dt = {deck.time.dt:g} s (set by hand): the projectile moves U dt = {step:.3g} m per step, "
                f"{step / rmin:.3g} of the smallest grain radius, more than guard.max_overlap = {lim:g} of it: a "
                f"contact could begin and end between two steps, or the projectile pass through grains (even "
                f"the whole bed) without touching them, unseen by the overlap guard. Set time.dt <= "
                f"{_floor2(lim * rmin / ip['speed']):.2g} s (the automatic step would be {auto:.3g} s), "
                f"or time.dt = \"auto\".")


def _adaptive_limits(deck, ip, rmin):
    """The adaptive step's limits (physics.timestep.adaptive_limits), its largest dt also held where the
    bed's weight keeps the dashpots of its loaded contacts stable ((eta_n / m*) dt at most
    stages.check.STATIC_DASHPOT_LIMIT, as refuse_static_load asks of the fixed step, which the step
    for U meets): the quiet late flow is where the bed is pressed."""
    from .check import STATIC_DASHPOT_LIMIT, static_dashpot_numbers
    pr = deck.projectile
    lims = adaptive_limits(deck, ip["tables"], 0, rmin, body=(pr.radius, ip["m_p"], ip["pm"]))
    nums = [x[0] for x in static_dashpot_numbers(deck, ip["tables"], ip["n"], ip["grain_radius"], lims[0],
                                                 deck.gravity.g)]
    if nums and max(nums) > STATIC_DASHPOT_LIMIT:
        lims = (max(ip["limits"].dt, lims[0] * STATIC_DASHPOT_LIMIT / max(nums)), *lims[1:])
    return lims


def _refuse_start(deck, sim):
    """The built scene: the projectile must start clear of the bed, the bed within the guard."""
    if deck.cohesive:
        from .check import refuse_far_adhesion
        refuse_far_adhesion(deck, sim.tables, float(sim.state.rad.min()), float(sim.state.rad.max()))
    sim.prime()  # lists and the initial forces (the first step would do it): per-grain overlaps
    s = sim.state
    L = deck.box.size
    k1 = int(s.bstart[1]) if s.nb else 0
    if k1 > 0 and float(np.max(s.bovl[:k1])) > 0.0:
        k = int(np.argmax(s.bovl[:k1]))
        raise DeckError(
            f"the projectile would start inside the bed: at its start ({s.bpos[0, 0]:.4g}, {s.bpos[0, 1]:.4g}, "
            f"{s.bpos[0, 2]:.4g}) m it overlaps grain id {int(s.pid[s.bcand[k]])} by {float(s.bovl[k]):.3g} of "
            f"its radius (the start is placed projectile.gap above the highest grain within a projectile radius "
            f"of the impact axis; an oblique start lies beside the axis). Raise projectile.gap or lower "
            f"projectile.angle.")
    if deck.box.lid and s.nb and float(s.bpos[0, 2] + s.brad[0]) > L[2]:
        raise DeckError(
            f"the projectile would start above the lid (its top at z = {float(s.bpos[0, 2] + s.brad[0]):.4g} m, "
            f"the lid at box.size[2] = {L[2]:g} m), which acts on grains only: set box.lid = false in the "
            f"impact deck, or use a smaller projectile.radius.")
    if s.n:
        i = int(np.argmax(s.ovl))
        if float(s.ovl[i]) > deck.guard.max_overlap:
            raise DeckError(
                f"the bed starts with an overlap of {float(s.ovl[i]):.3g} of a radius (grain id {int(s.pid[i])}), "
                f"above guard.max_overlap = {deck.guard.max_overlap:g}: the guard would stop the impact at its "
                f"first step. Raise guard.max_overlap above {float(s.ovl[i]):.3g} (the impact deck inherits the "
                f"bed's value unless it sets its own), or make the bed again with stiffer grains.")


def run_impact(deck, deck_text, out_path, console, force=False, until=None):
    ip = plan_impact(deck)
    if ip["overlap_ratio"] > deck.impact.max_overlap:
        raise DeckError(
            f"impact: the expected peak overlap of the projectile with a grain is {ip['overlap_ratio']:.2f} of a "
            f"grain radius at U = {ip['speed']:g} m/s, above impact.max_overlap = "
            f"{deck.impact.max_overlap:g}: the grains are too soft for this speed (E = "
            f"{deck.materials[deck.particles.material].youngs_modulus:.3g} Pa). Use a stiffer material "
            f"(real quartz 9.4e10 Pa), a lower projectile.velocity, or raise impact.max_overlap knowingly.")
    refuse_impact(deck, ip)
    with open_cratersim(deck.impact.bed, kinds=("bed",)) as f:
        bs = read_state(f["state"]).state  # the bed's grains (the tables: plan_impact's)
    pr = deck.projectile
    L = deck.box.size
    cx, cy = 0.5 * L[0], 0.5 * L[1]
    surf = float(ip["bed"]["surface_height"])
    rxy = np.hypot(bs.pos[:, 0] - cx, bs.pos[:, 1] - cy)
    near = rxy < pr.radius + bs.rad
    top = float(np.max(bs.pos[near, 2] + bs.rad[near])) if np.any(near) else surf
    if pr.height is not None:  # a drop falls its height onto the grains it first touches
        top = touch_level(bs.pos, bs.rad, pr.radius, drop_aim(pr, deck.gravity.g, cx), cy, top)
    start, v0 = projectile_start(pr, top, cx, cy, ip["grain_radius"], deck.gravity.g)
    body = dict(pos=start, vel=v0, radius=pr.radius, material=ip["pm"])
    grid_top = max(L[2], top + 4 * ip["grain_radius"])
    sim = make_simulation(deck, bs.pos, bs.rad, vel=bs.vel, omg=bs.omg, mat=bs.mat, ids=bs.pid,
                          tables=ip["tables"], bodies=[body], grid_top=grid_top)
    s = sim.state
    # carry the bed's contact history: the first rebuild transfers it by particle pair
    npair = int(bs.nstart[bs.n])
    if s.pair_cap < npair:
        s.grow_pairs(npair)
    s.nstart[:] = bs.nstart
    s.nj[:npair] = bs.nj[:npair]
    if s.tangent and bs.tangent:
        # a bed without rolling resistance (JKR adhesion): its rolling springs (flags) start at zero
        copy_history(s.hist[:npair], bs.hist[:npair])
        s.set_wall_history(bs.wall_history())  # completed by that first rebuild
    s.xref[:] = bs.xref
    sim.set_dt(ip["limits"].dt)
    if follows_flow(deck):  # from the step for U (the projectile's first contact), then the flow's
        sim.set_adaptive(_adaptive_limits(deck, ip, float(bs.rad.min())))
    _refuse_start(deck, sim)
    n = s.n
    names = material_names(deck)
    out = Output(out_path, "impact", deck_text, n, sim.by_id("rad"), sim.by_id("mat"), names, force=force)
    rho_t = float(ip["bed"].get("bulk_density", np.nan))
    fall = ip["fall"]
    out.attrs("impact", velocity=ip["speed"], angle=fall["angle"], radius=pr.radius, mass=ip["m_p"],
              density=float(ip["tables"].rho[ip["pm"]]), material=pr.material, g=deck.gravity.g,
              surface_height=surf, impact_point=np.array([cx, cy]), bulk_density=rho_t,
              grain_radius=ip["grain_radius"], bed_file=str(deck.impact.bed), t_contact=np.nan,
              pi2=ip["pi2"], dt=sim.dt)
    if pr.height is not None:  # a drop: velocity and angle above are those at the surface
        out.attrs("impact", drop_height=pr.height, start_velocity=pr.velocity, start_angle=pr.angle,
                  fall_time=fall["time"], surface_top=top)
    out.attrs("bed", **{k: v for k, v in ip["bed"].items()})
    ej = dict(launch_time=np.full(n, np.nan), launch_pos=np.full((n, 3), np.nan),
              launch_vel=np.full((n, 3), np.nan), initial_pos=sim.by_id("pos"))
    esc = dict(flag=np.zeros(n, np.int8))
    progress = dict(t_contact=None, wall_start=_time.time(), surface_level=surf)
    follow = ", then following the flow (time.adaptive)" if sim.adaptive else ""
    drop = (f" (dropped from {pr.height:g} m at {pr.velocity:g} m/s: at the surface after {fall['time']:.4g} s)"
            if pr.height is not None else "")
    console.print(f"impact: {n} grains, projectile a = {pr.radius:g} m at {ip['speed']:g} m/s{drop}, "
                  f"dt = {sim.dt:.3g} s ({ip['limits'].limit}{follow}), pi_2 = {ip['pi2']:.3g}")
    return _continue(sim, out, progress, deck, deck_text, Path(out_path), console, until, ej, esc)


def resume_impact(ck, deck, deck_text, ckpt_path, console, until=None):
    progress = json.loads(ck.attrs["progress"])
    sim = Simulation.from_checkpoint(read_state(ck["state"]), deck)
    ex = ck["extra"]
    ej = {k: ex[k][...] for k in ("launch_time", "launch_pos", "launch_vel", "initial_pos")}
    esc = dict(flag=ex["escaped_flag"][...])
    ck.close()
    out_path = Path(progress["out_path"])
    out = Output(out_path, "impact", deck_text, sim.state.n, None, None, None, resume=progress["out_counts"])
    return _continue(sim, out, progress, deck, deck_text, out_path, console, until, ej, esc)


def _continue(sim, out, progress, deck, deck_text, out_path, console, until, ej, esc):
    progress["out_path"] = str(out_path)
    ckpt = Path(str(out_path) + ".ckpt")
    extra_counts = lambda: {"projectile": int(out.f["projectile/time"].shape[0]) if "projectile" in out.f else 0,
                            "escaped": int(out.f["escaped/id"].shape[0]) if "escaped" in out.f else 0}
    runner = Runner(sim, out, progress, deck_text, "impact", ckpt, console, until=until, extra_counts=extra_counts)
    runner.extra = lambda: dict(escaped_flag=esc["flag"], **ej)
    level = progress["surface_level"]
    L = deck.box.size
    walls = deck.walls.enabled
    s = sim.state
    rg = float(np.mean(s.rad))
    U = projectile_fall(deck.projectile, deck.gravity.g)["speed"]  # at contact
    interval = max(sim.dt, 0.1 * rg / U)

    def ejecta(r):
        pos = s.pos
        vel = s.vel
        pid = s.pid
        launched = ~np.isnan(ej["launch_time"][pid])
        cross = level + s.rad
        init_below = ej["initial_pos"][pid, 2] <= cross
        up = (pos[:, 2] > cross) & ~launched & init_below & (vel[:, 2] > 0)
        if np.any(up):
            idx = np.flatnonzero(up)
            back = (pos[idx, 2] - cross[idx]) / vel[idx, 2]
            back = np.minimum(back, interval)
            ids = pid[idx]
            ej["launch_time"][ids] = sim.time - back
            ej["launch_pos"][ids] = pos[idx] - vel[idx] * back[:, None]
            ej["launch_vel"][ids] = vel[idx]
        outside = pos[:, 2] > L[2]
        if not walls:
            outside |= (pos[:, 0] < 0) | (pos[:, 0] > L[0]) | (pos[:, 1] < 0) | (pos[:, 1] > L[1])
        new = outside & (esc["flag"][pid] == 0)
        for i in np.flatnonzero(new):
            esc["flag"][pid[i]] = 1
            out.append_rows("escaped", dict(id=np.int64(pid[i]), time=sim.time, pos=pos[i].copy(), vel=vel[i].copy()))
        if progress["t_contact"] is None and s.nb:
            b = 0
            k0, k1 = s.bstart[b], s.bstart[b + 1]
            if k1 > k0:
                gi = s.bcand[k0:k1]
                d = np.linalg.norm(s.pos[gi] - s.bpos[b], axis=1)
                if np.any(d < s.rad[gi] + s.brad[b]):
                    progress["t_contact"] = sim.time

    def trajectory(r):
        out.append_rows("projectile", dict(time=sim.time, pos=s.bpos[0].copy(), vel=s.bvel[0].copy(),
                                           force=s.bfrc[0].copy(), dt=sim.dt, step=np.int64(sim.step)))

    runner.add_hook("ejecta", interval, ejecta)
    runner.add_hook("trajectory", runner.energy_dt, trajectory)
    with runner:
        r = runner.run_until(deck.time.end, "impact")
        if r == "until":
            out.close()
            return dict(status="until", checkpoint=str(ckpt), time=sim.time)
        runner.observe(force_all=True)
    # records
    g = out.f.require_group("ejecta")
    for k, v in ej.items():
        if k in g:
            del g[k]
        g[k] = v
    g.attrs["surface_level"] = level
    g.attrs["criterion"] = "centre crosses surface_level + grain radius moving up"
    if "escaped" not in out.f:
        grp = out.f.create_group("escaped")
        grp["id"] = np.zeros(0, np.int64)
        grp["time"] = np.zeros(0)
        grp["pos"] = np.zeros((0, 3))
        grp["vel"] = np.zeros((0, 3))
    tc = progress["t_contact"]
    out.attrs("impact", t_contact=np.nan if tc is None else tc)
    e = out.f["energy"]
    tot = e["total"][...]
    ke0 = 0.5 * float(s.bmass[0]) * U ** 2
    err = float((tot[-1] - tot[0]) / ke0) if len(tot) else float("nan")
    g2 = out.f.require_group("state")
    save_state(g2, sim)
    wall = wall_time(progress)
    out.attrs(None, complete=True, wall_time=wall, steps=sim.step, final_time=sim.time, energy_error=err)
    nej = int(np.sum(~np.isnan(ej["launch_time"])))
    pg = out.f["projectile"] if "projectile" in out.f else {}
    dts = pg["dt"][...] if "dt" in pg else np.array([sim.dt])
    out.close()
    _write_xdmf(out_path)
    if ckpt.exists() and is_writer():
        ckpt.unlink()
    console.table(f"impact written to {out_path}", [
        ("grains", s.n), ("simulated time", f"{sim.time:.4g} s"), ("steps", sim.step),
        ("time step", f"{dts.min():.3g} .. {dts.max():.3g} s (time.adaptive)" if sim.adaptive else f"{sim.dt:.3g} s"),
        ("first contact", "none" if tc is None else f"{tc:.4g} s"),
        ("ejected grains", nej), ("grains that left the box", int(esc["flag"].sum())),
        ("energy budget error", f"{err:.2e} of the projectile's kinetic energy"),
        ("wall time", f"{wall:.1f} s"), ("ParaView", str(out_path.with_suffix(".xdmf")))])
    return dict(status="done", ejected=nej, energy_error=err, wall=wall, t_contact=tc)


def _write_xdmf(out_path):
    from ..io.xdmf import write_xdmf
    from ..parallel.comm import is_writer
    if is_writer():
        write_xdmf(out_path)
