"""Stiff and extreme cases (man/cratersim.1, STABILITY).

Every case either runs stably with the automatic time step -- the energy total stays within its
sources (the budget closes), nothing is non-finite, every step's overlaps stay within
guard.max_overlap -- or is refused before it starts (exit 2) with a message that names the key,
says why and what to change.  A time step set by hand above the stable limit is stopped by the
guard (exit 3).  Each case is a few hundred steps of a small scene: contact scenes built directly
(make_simulation, dt from physics.timestep.time_step at the scene's closing speed, as the stages choose it),
short deposits, and impacts into a 200-grain bed deposited once per module.  The CLI runs
in-process (typer's CliRunner: the same commands, error handling and exit statuses); two cases
also run as real processes.  `pytest -s` prints the numbers the man page quotes.
"""
import math
import os
import re
import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from helpers.decks import TINY_BED
from helpers.scenes import min_gap

from cratersim.cli import app
from cratersim.deck import load_deck_any, validate
from cratersim.errors import DeckError
from cratersim.scene import grain_radii, make_simulation, material_names, place_grains
from cratersim.physics.tables import build_tables
from cratersim.physics.timestep import time_step
from cratersim.stages.impact import plan_impact

RUNNER = CliRunner()
BUDGET_PEAK = 0.1    # largest excess of the energy total over its start (guard.energy_growth): within
                     # a contact the booked dissipation runs ahead of the kinetic energy lost
BUDGET_END = 0.02    # ... and once the contacts have closed their books, at the end of the case
TUNGSTEN = ["projectile.material=\"tungsten\""]
POLYMER = ["projectile.material=\"polymer\""]

IMPACT = """
[impact]
bed = "{bed}"
[projectile]
radius = 1.5e-3
velocity = 15.0
[materials.tungsten]
density = 19300.0
youngs_modulus = 4.1e11
poisson_ratio = 0.28
[materials.polymer]
density = 1200.0
youngs_modulus = 3.0e9
poisson_ratio = 0.35
[time]
end = 0.012
[output]
interval = 0.002
checkpoint_wall = 0
"""
WIDE_BED = TINY_BED.replace("size = [0.012, 0.012, 0.03]", "size = [0.045, 0.045, 0.03]").replace(
    "count = 200", "count = 500")


class OverlapTracker:
    """The largest overlap fraction (state.ovl: grain-grain, grain-wall and grain-projectile,
    as the guard sees them) that any step ended with, and the steps taken."""

    def __init__(self):
        self.max_overlap = 0.0
        self.steps = 0

    def reset(self):
        self.max_overlap = 0.0
        self.steps = 0


def track_overlaps(mp) -> OverlapTracker:
    """Make every Simulation step one step at a time and record the overlaps of each step.
    Stepping one at a time changes no result (the kernels do not depend on the chunking)."""
    from cratersim.solver import Simulation
    tr = OverlapTracker()
    orig = Simulation._advance

    def one_by_one(self, nsteps, resume=0):
        if resume == 2 or nsteps == 0:
            return orig(self, nsteps, resume)
        done = 0
        for _ in range(nsteps):
            done += orig(self, 1, resume)
            resume = 0
            if self.state.n:
                tr.max_overlap = max(tr.max_overlap, float(np.max(self.state.ovl)))
            tr.steps += 1
        return done

    mp.setattr(Simulation, "_advance", one_by_one)
    return tr


@pytest.fixture
def overlaps(monkeypatch):
    return track_overlaps(monkeypatch)


def report(name, **kw):
    """One line of measured numbers (shown with pytest -s; quoted in the man page)."""
    print(f"\nSTABILITY {name}: " + ", ".join(f"{k} = {v:.3g}" if isinstance(v, float) else f"{k} = {v}"
                                            for k, v in kw.items()))


def cli(*args):
    r = RUNNER.invoke(app, [str(a) for a in args])
    out = r.output
    assert "Traceback" not in out, out
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise r.exception
    return r.exit_code, " ".join(out.split())


def sets(*kv):
    return [x for s in kv for x in ("--set", s)]


def assert_refused(rc, msg, *words):
    assert rc == 2, msg
    for w in words:
        assert w in msg, f"{w!r} not in: {msg}"


def budget(e):
    """(peak, end) excess of the energy total over its start, as fractions of the energy in
    play (largest mechanical energy plus the largest change of potential energy)."""
    tot = np.asarray(e["total"])
    mech = (np.asarray(e["kinetic"]) + np.asarray(e["rotational"]) + np.asarray(e["elastic_normal"])
            + np.asarray(e["elastic_tangential"]))
    pe = np.asarray(e["potential"])
    scale = float(mech.max() + np.abs(pe - pe[0]).max()) + 1e-300
    assert np.all(np.isfinite(tot))
    return float((tot - tot[0]).max() / scale), float(abs(tot[-1] - tot[0]) / scale)


def file_budget(path):
    with h5py.File(path) as f:
        e = {k: f["energy"][k][...] for k in ("total", "kinetic", "rotational", "elastic_normal",
                                               "elastic_tangential", "potential")}
    return budget(e)


def assert_finite_file(path):
    with h5py.File(path) as f:
        for k in ("snapshots/pos", "snapshots/vel", "energy/total"):
            if k in f:
                assert np.all(np.isfinite(f[k][...])), k


# ---- beds (once per module) -------------------------------------------------------------

@pytest.fixture(scope="module")
def beds(tmp_path_factory):
    import numba
    k = numba.get_num_threads()
    numba.set_num_threads(1)
    d = tmp_path_factory.mktemp("beds")
    info = {}
    with pytest.MonkeyPatch.context() as mp:
        tr = track_overlaps(mp)
        for name, text in (("bed", TINY_BED), ("wide", WIDE_BED)):
            (d / f"{name}.toml").write_text(text)
            tr.reset()
            rc, msg = cli("deposit", d / f"{name}.toml", "-o", d / f"{name}.h5", "-q")
            assert rc == 0, msg
            with h5py.File(d / f"{name}.h5") as f:
                info[name] = dict(dt=float(f["state"].attrs["dt"]), steps=int(f.attrs["steps"]),
                                  porosity=float(f["bed"].attrs["porosity"]), max_overlap=tr.max_overlap)
            info[name]["budget"] = file_budget(d / f"{name}.h5")
            (d / f"{name}_impact.toml").write_text(IMPACT.format(bed=f"{name}.h5"))
    numba.set_num_threads(k)
    return d, info


def test_beds_deposit_stably(beds):
    d, info = beds
    for name, b in info.items():
        peak, end = b["budget"]
        report(f"deposit {name}", dt_final=b["dt"], steps=b["steps"], porosity=b["porosity"],
               max_overlap=b["max_overlap"], budget_peak=peak)
        assert b["max_overlap"] < 0.5
        assert peak < BUDGET_PEAK


# ---- contact scenes (make_simulation, automatic dt) -------------------------------------

def scene_deck(*, E=1e9, nu=0.17, rho=2650.0, r=1e-3, e=0.4, mu=0.5, e_wall=0.5, mu_wall=0.5,
               g=9.8, safety=0.2, damping="calibrated"):
    return validate({
        "box": {"size": [16 * r, 16 * r, 16 * r]},
        "particles": {"radius": r, "count": 20, "material": "grain"},
        "materials": {"grain": dict(density=rho, youngs_modulus=E, poisson_ratio=nu)},
        "contact": {"restitution": e, "friction": mu, "damping": damping},
        "walls": {"restitution": e_wall, "friction": mu_wall},
        "gravity": {"g": g},
        "time": {"safety": safety},
    })


def drop_scene(deck, v):
    """Every kind of contact at closing speed v, all starting within a few steps:

    * a 3 x 3 raft resting on the floor, its grains touching each other, the floor and (the
      first row and column) the side walls x = 0 and y = 0, exactly (zero overlap);
    * a grain dropped at v onto the raft's centre grain, one dropped at v onto the floor;
    * a grain resting on the floor with its centre exactly on a cell boundary (x and y), and a
      grain dropped at v onto it;
    * a grain sliding at v on the floor into the side wall x = L.
    dt is the automatic step for closing speed v (physics.timestep.time_step, as the stages choose it).
    """
    r = deck.particles.radius
    tables = build_tables(deck, material_names(deck))
    lim = time_step(deck, tables, 0, r, v)
    gap = 4.0 * v * lim.dt
    L = deck.box.size[0]
    pos = [[r + 2 * r * i, r + 2 * r * j, r] for j in range(3) for i in range(3)]
    vel = [[0.0, 0.0, 0.0]] * 9
    pos += [[3 * r, 3 * r, 3 * r + gap], [13 * r, 3 * r, r + gap], [0.0, 0.0, r], [0.0, 0.0, 3 * r + gap],
            [L - r - gap, 13 * r, r]]
    vel += [[0.0, 0.0, -v], [0.0, 0.0, -v], [0.0, 0.0, 0.0], [0.0, 0.0, -v], [v, 0.0, 0.0]]
    pos, vel = np.array(pos), np.array(vel)
    sim = make_simulation(deck, pos, np.full(len(pos), r), vel=vel)
    cs = float(sim.fp[3])
    k = math.ceil(9.0 * r / cs)
    for i in (11, 12):  # on a cell boundary in x and y, exactly
        sim.state.pos[i, 0] = k * cs
        sim.state.pos[i, 1] = k * cs
    assert math.floor(sim.state.pos[11, 0] / cs) * cs == sim.state.pos[11, 0]
    sim.set_dt(lim.dt)
    return sim, lim


def run_scene(sim, nsteps, every=5):
    rows = [sim.energies()]
    mo = 0.0
    for k in range(nsteps):
        sim.advance(1)
        mo = max(mo, float(np.max(sim.state.ovl)))
        if (k + 1) % every == 0:
            rows.append(sim.energies())
    s = sim.state
    assert np.all(np.isfinite(s.pos)) and np.all(np.isfinite(s.vel)) and np.all(np.isfinite(s.omg))
    e = {k: [row[k] for row in rows] for k in rows[0]}
    peak, end = budget(e)
    return dict(max_overlap=mo, peak=peak, end=end, rows=rows)


SCENES = {
    # name: (deck keywords, closing speed m/s)
    "E 1e6 Pa": (dict(E=1e6), 0.5),
    "E 1e9 Pa": (dict(E=1e9), 1.0),
    "E 1e12 Pa": (dict(E=1e12), 5.0),
    "restitution 1 (grains)": (dict(e=1.0), 1.0),
    "restitution 1 (walls)": (dict(e_wall=1.0), 1.0),
    "restitution 0 (grains), time.safety 0.055": (dict(e=0.0, safety=0.055), 1.0),
    "restitution 0 (walls), time.safety 0.05": (dict(e_wall=0.0, safety=0.05), 1.0),
    "friction 0": (dict(mu=0.0, mu_wall=0.0), 1.0),
    "friction 10": (dict(mu=10.0, mu_wall=10.0), 1.0),
    "radius 10 um": (dict(r=1e-5), 1.0),
    "radius 10 cm": (dict(r=0.1), 1.0),
    "g 0": (dict(g=0.0), 1.0),
    "g 1e-4": (dict(g=1e-4), 1.0),
    "g 1.62": (dict(g=1.62), 1.0),
    "g 9800": (dict(g=9800.0), 1.0),
}


@pytest.mark.parametrize("name", list(SCENES))
def test_contact_scene_runs_stably(name):
    kw, v = SCENES[name]
    deck = scene_deck(**kw)
    sim, lim = drop_scene(deck, v)
    steps = int(round(400 * 0.2 / deck.time.safety))
    res = run_scene(sim, steps)
    report(f"scene {name}", dt=lim.dt, limit=lim.limit, max_overlap=res["max_overlap"],
           budget_peak=res["peak"], budget_end=res["end"])
    assert res["max_overlap"] < deck.guard.max_overlap
    assert res["peak"] < BUDGET_PEAK and res["end"] < BUDGET_END
    # the grain on the cell boundary was found by the one it was hit by: they touched, and
    # the raft corner resting against the walls stayed put
    assert sim.by_id("vel")[12, 2] > -v
    p0 = np.array([deck.particles.radius] * 3)
    assert np.linalg.norm(sim.by_id("pos")[0] - p0) < 0.05 * deck.particles.radius


def test_grain_at_rest_touching_walls_stays_at_rest():
    """A grain in the corner, touching floor and two side walls exactly, under gravity: it
    sinks into its static overlap and stays there; energy stays put."""
    r = 1e-3
    deck = scene_deck(r=r, e_wall=0.0, mu_wall=0.5)
    sim = make_simulation(deck, np.array([[r, r, r]]), np.array([r]))
    lim = time_step(deck, sim.tables, 0, r, 0.1)
    sim.set_dt(lim.dt)
    res = run_scene(sim, 2000, every=50)
    p = sim.by_id("pos")[0]
    assert abs(p[0] - r) < 1e-12 and abs(p[1] - r) < 1e-12  # no sideways push from the walls
    assert 0.0 < r - p[2] < 1e-3 * r and np.all(np.abs(sim.state.vel) < 1e-3)
    report("grain at rest in a corner", dt=lim.dt, static_overlap=(r - p[2]) / r, budget_end=res["end"])


def test_wall_restitution_zero_budget_at_default_safety():
    deck = scene_deck(e_wall=0.0)
    r = deck.particles.radius
    sim = make_simulation(deck, np.array([[8 * r, 8 * r, r * 1.0001]]), np.array([r]),
                          vel=np.array([[0.0, 0.0, -1.0]]))
    lim = time_step(deck, sim.tables, 0, r, 1.0)
    sim.set_dt(lim.dt)
    res = run_scene(sim, 300)
    report("wall restitution 0, safety 0.2: budget error of one floor impact", budget_end=res["end"])
    assert res["end"] < BUDGET_END


def test_stiff_grain_dashpot_refusal_matches_the_scene():
    """contact.restitution = 0 at the default time.safety is refused (a head-on pair books 25 %
    of its energy too much as dissipated); at the safety the refusal names, it runs (above)."""
    with pytest.raises(DeckError, match=r"contact\.restitution = 0 .*time\.safety <= 0\.055"):
        from cratersim.stages.check import refuse_stiff_dashpots
        refuse_stiff_dashpots(scene_deck(e=0.0), ["grain"])


# ---- placement -----------------------------------------------------------------------------

@pytest.mark.parametrize("spread,gap", [(0.0, 0.01), (0.5, 0.0), (0.9, 0.0), (0.9, 2.0)])
def test_placement_never_overlaps(spread, gap):
    deck = validate({"box": {"size": [0.012, 0.012, 0.2]},
                     "particles": {"radius": 1e-3, "radius_spread": spread, "count": 150, "material": "q"},
                     "materials": {"q": dict(density=2650.0, youngs_modulus=1e9, poisson_ratio=0.17)},
                     "deposit": {"fall_gap": gap}})
    radii = grain_radii(deck, 150)
    pos = place_grains(deck, 150, radii)
    assert min_gap(pos, radii) >= 0.0
    assert np.all(pos[:, 2] - radii >= 0.0)
    assert np.all(pos[:, :2] - radii[:, None] >= 0.0) and np.all(pos[:, :2] + radii[:, None] <= 0.012)


# ---- deposits (CLI) ----------------------------------------------------------------------

@pytest.fixture
def bed_deck(tmp_path):
    """The tiny bed deposited by the free fall: these extremes stress the fall and its ramp
    (the stacked bed's own extremes: SEQUENTIAL_RUNS)."""
    p = tmp_path / "bed.toml"
    p.write_text(TINY_BED.replace("[deposit]\n", '[deposit]\nmethod = "fall"\n'))
    return p


DEPOSIT_REFUSED = {
    "g 0": (["gravity.g=0"], ["gravity.g = 0", "deposit at g > 0"]),
    "g 1e-4": (["gravity.g=1e-4"], ["gravity.g = 0.0001", "deposit.check_interval"]),
    "equal grains placed touching": (["deposit.fall_gap=0"], ["deposit.fall_gap = 0", "simple cubic"]),
    "restitution 0 (grains)": (["contact.restitution=0"], ["contact.restitution = 0", "time.safety <= 0.055"]),
    "g 9800": (["gravity.g=9800"], ["gravity.g = 9800", "floor contacts", "time.safety <="]),
    "E 1e6 Pa fall at g 9800": (["gravity.g=9800", "deposit.youngs_modulus=1e6"],
                                ["deposit.youngs_modulus = 1e+06", "guard.max_overlap"]),
    "radius 10 cm": (["particles.radius=0.1", "box.size=[1.2,1.2,3.0]"],
                     ["gravity.g = 9.8", "floor contacts", "time.safety <="]),
    "no walls (no floor)": (["walls.enabled=false"], ["walls.enabled = false", "no floor"]),
}


@pytest.mark.parametrize("name", list(DEPOSIT_REFUSED))
def test_deposit_refused(name, bed_deck, tmp_path):
    over, words = DEPOSIT_REFUSED[name]
    out = tmp_path / "b.h5"
    rc, msg = cli("deposit", bed_deck, "-o", out, "-q", *sets(*over))
    assert_refused(rc, msg, *words)
    assert not out.exists()
    rc2, msg2 = cli("check", bed_deck, *sets(*over))  # check refuses alike
    assert rc2 == 2 and msg2 == msg
    report(f"deposit refused: {name}", message=msg[:160] + "...")


def _recommended(msg, key):
    return float(re.search(rf"{re.escape(key)} (?:<=|>=|to at least) ([0-9.e+-]+)", msg).group(1).rstrip("."))


DEPOSIT_RUNS = {
    # name: (overrides, --until or None for the whole deposit)
    "E 1e6 Pa (fall and bed)": (["materials.quartz.youngs_modulus=1e6", "deposit.youngs_modulus=1e6"], None),
    # (no relaxation after the ramp, and short ramp stages: at 1e12 Pa each step is costly, and
    # the stability of the stage-to-stage stiffening is what this case is for)
    "E 1e12 Pa (ramped from 1e8)": (["materials.quartz.youngs_modulus=1e12", "deposit.final_settle_time=0",
                                     "deposit.ramp_stage_time=0.003"], None),
    "restitution 1 (grains)": (["contact.restitution=1"], 0.03),
    "restitution 1 (walls)": (["walls.restitution=1"], 0.03),
    "friction 0": (["contact.friction=0", "walls.friction=0"], 0.03),
    "friction 10": (["contact.friction=10", "walls.friction=10"], 0.03),
    "radius 10 um": (["particles.radius=1e-5", "box.size=[1.2e-4,1.2e-4,3e-4]"], 7e-4),
    "g 1.62": (["gravity.g=1.62"], None),
}


@pytest.mark.parametrize("name", list(DEPOSIT_RUNS))
def test_deposit_runs_stably(name, bed_deck, tmp_path, overlaps):
    over, until = DEPOSIT_RUNS[name]
    out = tmp_path / "b.h5"
    extra = ["--until", until] if until else []
    every = (until or 0.08) / 100
    rc, msg = cli("deposit", bed_deck, "-o", out, "-q", *extra, *sets(*over, f"output.energy_interval={every:g}"))
    assert rc == 0, msg
    assert_finite_file(out)
    peak, end = file_budget(out)
    with h5py.File(out) as f:
        por = float(f["bed"].attrs["porosity"]) if "bed" in f else float("nan")
    d, _ = load_deck_any(bed_deck, over)
    report(f"deposit {name}", steps=overlaps.steps, max_overlap=overlaps.max_overlap, budget_peak=peak,
           porosity=por)
    assert overlaps.max_overlap < d.guard.max_overlap
    assert peak < BUDGET_PEAK


SEQUENTIAL_RUNS = {
    # name: (overrides, settles within the tiny deck's time.end)
    "E 1e12 Pa": (["materials.quartz.youngs_modulus=1e12"], True),
    "g 1.62": (["gravity.g=1.62"], True),
    # a stack at 0.58 solid is below frictionless jamming (about 0.64): it compacts and flows
    "friction 0": (["contact.friction=0", "walls.friction=0"], False),
    # small grains left loose in the pores of large ones rattle past 0.08 s
    "radius spread 0.5": (["particles.radius_spread=0.5"], False),
}


@pytest.mark.parametrize("name", list(SEQUENTIAL_RUNS))
def test_stacked_deposit_runs_stably_and_settles(name, tmp_path, overlaps):
    p = tmp_path / "bed.toml"
    p.write_text(TINY_BED)
    out = tmp_path / "b.h5"
    over, settles = SEQUENTIAL_RUNS[name]
    rc, msg = cli("deposit", p, "-o", out, "-q", *sets("deposit.method=sequential", *over))
    assert rc == 0, msg
    assert_finite_file(out)
    with h5py.File(out) as f:
        settled, por = bool(f["bed"].attrs["settled"]), float(f["bed"].attrs["porosity"])
    report(f"stacked deposit {name}", steps=overlaps.steps, max_overlap=overlaps.max_overlap, porosity=por,
           settled=settled)
    assert overlaps.max_overlap < 0.5
    if settles:
        assert settled


def test_deposit_at_1000_g_runs_at_the_safety_its_refusal_names(bed_deck, tmp_path, overlaps):
    rc, msg = cli("deposit", bed_deck, "-o", tmp_path / "x.h5", "-q", *sets("gravity.g=9800"))
    assert rc == 2
    s = _recommended(msg, "time.safety")
    out = tmp_path / "b.h5"
    rc, msg = cli("deposit", bed_deck, "-o", out, "-q", *sets("gravity.g=9800", f"time.safety={s}"))
    assert rc == 0, msg
    peak, end = file_budget(out)
    with h5py.File(out) as f:
        por = float(f["bed"].attrs["porosity"])
    report("deposit g 9800 at the recommended safety", safety=s, steps=overlaps.steps,
           max_overlap=overlaps.max_overlap, budget_peak=peak, porosity=por)
    assert overlaps.max_overlap < 0.5 and peak < BUDGET_PEAK


BIG = ["particles.radius=0.1", "box.size=[1.2,1.2,3.0]", "time.end=3", "deposit.check_interval=0.05",
       "deposit.ramp_stage_time=0.04", "deposit.settle_speed=0.2",
       "deposit.final_settle_time=0.5"]  # the deck's times scaled by sqrt(r)


def test_deposit_of_10_cm_grains_runs_at_the_safety_its_refusal_names(bed_deck, tmp_path, overlaps):
    """Big grains are heavy for their stiffness: under 1 g their floor contacts are pressed as
    hard, relative to a collision, as 1 mm grains' are under 100 g (the dashpot number grows
    as r^(1/6)).  At time.safety 0.2 this deposit blew up in its first ramp stage (exit 3)."""
    rc, msg = cli("deposit", bed_deck, "-o", tmp_path / "x.h5", "-q", *sets(*BIG))
    assert rc == 2 and "floor contacts" in msg, msg
    s = _recommended(msg, "time.safety")
    out = tmp_path / "b.h5"
    rc, msg = cli("deposit", bed_deck, "-o", out, "-q", *sets(*BIG, f"time.safety={s}", "output.energy_interval=0.01"))
    assert rc == 0, msg
    peak, end = file_budget(out)
    with h5py.File(out) as f:
        por, settled = float(f["bed"].attrs["porosity"]), bool(f["bed"].attrs["settled"])
    report("deposit radius 10 cm at the recommended safety", safety=s, steps=overlaps.steps,
           max_overlap=overlaps.max_overlap, budget_peak=peak, porosity=por)
    assert settled and overlaps.max_overlap < 0.5 and peak < BUDGET_PEAK


def test_deposit_dominated_by_floor_impacts_runs(bed_deck, tmp_path):
    rc, msg = cli("deposit", bed_deck, "-o", tmp_path / "b.h5", "-q",
                  *sets("particles.count=16", "deposit.fall_gap=2"))
    assert rc == 0, msg


def test_deposit_at_asteroid_g_falls_with_the_check_interval_its_refusal_names(bed_deck, tmp_path):
    rc, msg = cli("deposit", bed_deck, "-o", tmp_path / "x.h5", "-q", *sets("gravity.g=1e-4"))
    assert rc == 2
    ci = _recommended(msg, "deposit.check_interval")
    out = tmp_path / "b.h5"
    rc, msg = cli("deposit", bed_deck, "-o", out, "-q", "--until", 1.5 * ci,
                  *sets("gravity.g=1e-4", f"deposit.check_interval={ci}", "time.end=100"))
    assert rc == 0, msg
    # still falling after the first check: stopped at --until with a checkpoint, no bed written
    assert (tmp_path / "b.h5.ckpt").exists()
    with h5py.File(out) as f:
        assert "bed" not in f


def test_deposit_time_step_by_hand_above_the_limit_is_stopped(bed_deck, tmp_path):
    d, _ = load_deck_any(bed_deck)
    from cratersim.stages.deposit import plan
    auto = plan(d)["limits_fall"].dt
    out = tmp_path / "b.h5"
    rc, msg = cli("deposit", bed_deck, "-o", out, "-q", *sets(f"time.dt={3 * auto:.4g}"))
    assert rc == 3, msg
    assert "stability guard" in msg and "time.dt" in msg
    assert_finite_file(out)
    report("deposit time.dt = 3 x automatic", auto_dt=auto, message=msg[:140] + "...")


# ---- impacts into the bed (CLI) -----------------------------------------------------------

def impact_run(beds, tmp_path, *over, steps=300, bed="bed"):
    d = beds[0]
    deck_path = d / f"{bed}_impact.toml"
    deck, _ = load_deck_any(deck_path, list(over))
    ip = plan_impact(deck)
    dt = ip["limits"].dt
    U = deck.projectile.velocity
    rg = ip["grain_radius"]
    until = (1.0 + deck.projectile.gap) * rg / U + steps * dt  # the start is < 1 r_g above the bed
    out = tmp_path / "run.h5"
    rc, msg = cli("impact", deck_path, "-o", out, "--force", "-q", "--until", f"{until:.6g}",
                  *sets(f"output.energy_interval={10 * dt:.6g}", *over))
    return dict(rc=rc, msg=msg, out=out, dt=dt, deck=deck, ip=ip)


IMPACT_RUNS = {
    "U 1 m/s": ["projectile.velocity=1"],
    "U 15 m/s": [],
    "U 100 m/s": ["projectile.velocity=100"],
    "U 300 m/s, E 1e12 Pa": ["projectile.velocity=300", "materials.quartz.youngs_modulus=1e12"],
    "E 1e6 Pa, U 1 m/s": ["materials.quartz.youngs_modulus=1e6", "projectile.velocity=1"],
    "restitution 1 (grains)": ["contact.restitution=1"],
    "restitution 1 (walls)": ["walls.restitution=1"],
    "restitution 0 (grains), time.safety 0.055": ["contact.restitution=0", "time.safety=0.055"],
    "friction 0": ["contact.friction=0", "walls.friction=0"],
    "friction 10": ["contact.friction=10", "walls.friction=10"],
    "tungsten, U 15 m/s": TUNGSTEN,
    "tungsten, U 60 m/s": TUNGSTEN + ["projectile.velocity=60"],
    "polymer, U 15 m/s": POLYMER,
    "polymer, U 100 m/s": POLYMER + ["projectile.velocity=100"],
    "radius 1 r_g": ["projectile.radius=1e-3"],
    "radius 5 r_g": ["projectile.radius=5e-3"],
    "g 0": ["gravity.g=0"],
    "g 1e-4": ["gravity.g=1e-4"],
    "g 1.62": ["gravity.g=1.62"],
    "g 9800": ["gravity.g=9800"],
    "g 9800, U 1 m/s": ["gravity.g=9800", "projectile.velocity=1"],
    "projectile.gap 0": ["projectile.gap=0"],
    "angle 30 deg": ["projectile.angle=30"],
    "no walls, g 0": ["walls.enabled=false", "gravity.g=0"],
}


@pytest.mark.parametrize("name", list(IMPACT_RUNS))
def test_impact_runs_stably(name, beds, tmp_path, overlaps):
    r = impact_run(beds, tmp_path, *IMPACT_RUNS[name])
    assert r["rc"] == 0, r["msg"]
    assert (tmp_path / "run.h5.ckpt").exists()  # stopped at --until
    assert_finite_file(r["out"])
    peak, end = file_budget(r["out"])
    report(f"impact {name}", dt=r["dt"], limit=r["ip"]["limits"].limit, steps=overlaps.steps,
           predicted_overlap=r["ip"]["overlap_ratio"], max_overlap=overlaps.max_overlap,
           budget_peak=peak, budget_end=end)
    assert overlaps.max_overlap < r["deck"].guard.max_overlap
    assert peak < BUDGET_PEAK and end < BUDGET_END


def test_impact_projectile_of_20_grain_radii_runs_in_a_wide_bed(beds, tmp_path, overlaps):
    r = impact_run(beds, tmp_path, "projectile.radius=0.02", "projectile.velocity=5", bed="wide")
    assert r["rc"] == 0, r["msg"]
    peak, end = file_budget(r["out"])
    report("impact radius 20 r_g (wide bed), U 5 m/s", dt=r["dt"], max_overlap=overlaps.max_overlap,
           predicted_overlap=r["ip"]["overlap_ratio"], budget_peak=peak, budget_end=end)
    assert overlaps.max_overlap < 0.5 and peak < BUDGET_PEAK and end < BUDGET_END


IMPACT_REFUSED = {
    "U 3000 m/s": (["projectile.velocity=3000"], ["impact.max_overlap", "projectile.velocity"]),
    "U 3000 m/s, tungsten, E 1e12 Pa": (TUNGSTEN + ["projectile.velocity=3000",
                                                    "materials.quartz.youngs_modulus=1e12"],
                                        ["impact.max_overlap"]),
    "polymer, U 3000 m/s": (POLYMER + ["projectile.velocity=3000"], ["impact.max_overlap"]),
    "radius 20 r_g in a 12 r_g box": (["projectile.radius=0.02"], ["projectile.radius = 0.02", "does not fit"]),
    "radius 5 r_g at 30 deg": (["projectile.radius=5e-3", "projectile.angle=30"], ["projectile.angle = 30"]),
    "restitution 0 (grains)": (["contact.restitution=0"], ["contact.restitution = 0", "time.safety <= 0.055"]),
    "restitution 0 (grain-projectile pair)": (
        ['contact.pairs=[{materials=["quartz","projectile"], restitution=0.0}]'],
        ["contact.pairs[0].restitution = 0"]),
    "box changed": (["box.size=[0.010,0.010,0.03]"], ["box.size", "differs from the box"]),
    "no walls under gravity": (["walls.enabled=false"], ["walls.enabled = false", "gravity.g = 0"]),
    "guard below the bed's own overlaps": (["guard.max_overlap=1e-5"], ["guard.max_overlap = 1e-05"]),
    "time.dt by hand: projectile would tunnel": (["projectile.velocity=300", "time.dt=1e-4",
                                                  "materials.quartz.youngs_modulus=1e12"],
                                                 ["time.dt = 0.0001", "pass through"]),
}


@pytest.mark.parametrize("name", list(IMPACT_REFUSED))
def test_impact_refused(name, beds, tmp_path):
    over, words = IMPACT_REFUSED[name]
    r = impact_run(beds, tmp_path, *over)
    assert_refused(r["rc"], r["msg"], *words)
    assert not r["out"].exists()
    report(f"impact refused: {name}", message=r["msg"][:160] + "...")


def test_impact_refused_when_the_projectile_would_start_inside_the_bed(beds, tmp_path):
    """An oblique start lies beside the impact axis; the start height only looks at grains near
    the axis.  A grain lifted into the start position (a bed with a hump there) is caught."""
    d = beds[0]
    shutil.copy(d / "wide.h5", tmp_path / "wide.h5")
    (tmp_path / "imp.toml").write_text(IMPACT.format(bed="wide.h5"))
    over = ["projectile.radius=3e-3", "projectile.angle=80"]
    deck, _ = load_deck_any(tmp_path / "imp.toml", over)
    a, rg = deck.projectile.radius, 1e-3
    L = deck.box.size
    cx, cy = 0.5 * L[0], 0.5 * L[1]
    with h5py.File(tmp_path / "wide.h5", "r+") as f:
        pos = f["state/pos"][...]
        rad = f["state/rad"][...]
        near = np.hypot(pos[:, 0] - cx, pos[:, 1] - cy) < a + rad
        top = float(np.max(pos[near, 2] + rad[near]))
        th = math.radians(80.0)
        start = np.array([cx - math.sin(th) * (a + 0.1 * rg), cy, top + a + 0.1 * rg])
        hump = start + np.array([-0.6 * a, 0.0, -0.5 * a])
        assert np.hypot(hump[0] - cx, hump[1] - cy) > a + rg  # not one of the grains the start looks at
        far = int(np.argmax(np.hypot(pos[:, 0] - cx, pos[:, 1] - cy)))
        pos[far] = hump
        f["state/pos"][...] = pos
    rc, msg = cli("impact", tmp_path / "imp.toml", "-o", tmp_path / "run.h5", "-q", "--until", "1e-5", *sets(*over))
    assert_refused(rc, msg, "start inside the bed", "projectile.gap")
    assert not (tmp_path / "run.h5").exists()


def test_impact_time_step_by_hand_above_the_limit_is_stopped(beds, tmp_path):
    d, _ = load_deck_any(beds[0] / "bed_impact.toml")
    auto = plan_impact(d)["limits"].dt
    r = impact_run(beds, tmp_path, f"time.dt={10 * auto:.4g}")
    assert r["rc"] == 3, r["msg"]
    assert "stability guard" in r["msg"] and "time.dt" in r["msg"]
    assert_finite_file(r["out"])
    report("impact time.dt = 10 x automatic", auto_dt=auto, message=r["msg"][:140] + "...")


# ---- the same in real processes: exit statuses, no traceback ------------------------------

def test_real_process_exit_statuses(beds, tmp_path):
    exe = [sys.executable, "-m", "cratersim.cli"]
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    d = beds[0]
    p = subprocess.run(exe + ["impact", str(d / "bed_impact.toml"), "-o", str(tmp_path / "a.h5"), "-q",
                              "--set", "projectile.velocity=3000"], capture_output=True, text=True, env=env,
                       timeout=600)
    assert p.returncode == 2 and "impact.max_overlap" in p.stdout + p.stderr
    assert "Traceback" not in p.stdout + p.stderr
    deck, _ = load_deck_any(d / "bed_impact.toml")
    auto = plan_impact(deck)["limits"].dt
    p = subprocess.run(exe + ["impact", str(d / "bed_impact.toml"), "-o", str(tmp_path / "b.h5"), "-q",
                              "--until", "1e-3", "--set", f"time.dt={10 * auto:.4g}"],
                       capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 3 and "stability guard" in p.stdout + p.stderr
    assert "Traceback" not in p.stdout + p.stderr
