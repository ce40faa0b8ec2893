"""The adaptive time step (time.adaptive, kernels.DT_*): dt follows the largest closing speed of
the contacts present, shrinks at once when a fast contact appears, grows by at most DT_GROW a
change and never above safety x the Rayleigh time; the dt sequence depends on the state and
the step count only (bitwise the same on 1 and 2 threads, in any chunking of the calls, across
a restart); the energy budget of a small impact closes as with the fixed step."""
import math
import subprocess
import sys

import h5py
import numba
import numpy as np
import pytest

from cratersim import kernels as K
from cratersim.physics.contact import effective_modulus, hertz_contact_time, rayleigh_time
from cratersim.physics.timestep import adaptive_limits, follows_flow
from helpers.scenes import GLASS, make_deck, make_simulation, sphere_mass, walled_cloud

R = 1e-3
SAFETY = 0.2  # make_deck's time.safety (the deck default)


def _adaptive(sim):
    s = sim.state
    sim.set_adaptive(adaptive_limits(sim.deck, sim.tables, 0, float(s.rad.min())))
    return sim


def _run(sim, nsteps, chunk):
    """Advance nsteps steps in calls of at most `chunk` (advance returns early at a dt change);
    returns [(step, dt)] after every change."""
    seq = []
    while sim.step < nsteps:
        dt = sim.dt
        sim.advance(min(chunk, nsteps - sim.step))
        if sim.dt != dt:
            seq.append((sim.step, sim.dt))
    return seq


def _dt_target(v, walls=False):
    """safety x min(t_R, t_Hertz(v) / 5) of two glass grains of radius R (or a grain on a rigid
    wall), from the closed forms."""
    E, nu, rho = GLASS["youngs_modulus"], GLASS["poisson_ratio"], GLASS["density"]
    m = sphere_mass(R, rho)
    if walls:
        tc = hertz_contact_time(m, R, effective_modulus(E, nu, None, None), v)
    else:
        tc = hertz_contact_time(m / 2, R / 2, effective_modulus(E, nu, E, nu), v)
    return SAFETY * min(rayleigh_time(R, rho, E, nu), tc / 5.0)


def _pair(gap=0.1 * R, walls=False):
    """Two glass grains at rest on the x axis, `gap` apart (listed: within the skin), no gravity;
    with walls, the first one R / 10 from the x- wall."""
    deck = make_deck(material=GLASS, radius=R, count=2, box=(0.02, 0.02, 0.02), walls=walls, g=0.0)
    x0 = 1.1 * R if walls else 0.01 - R - gap / 2
    pos = np.array([[x0, 0.01, 0.01], [x0 + 2 * R + gap, 0.01, 0.01]])
    sim = make_simulation(deck, pos, np.full(2, R))
    sim.set_dt(_dt_target(0.0))
    _adaptive(sim)
    sim.prime()
    return sim


def test_limits_are_the_fixed_rule_of_the_deck():
    sim = _pair()
    dtmax, p_gg, p_gw, p_gb = sim.fp[13:17]
    assert dtmax == pytest.approx(_dt_target(0.0), rel=1e-14)  # at rest: the Rayleigh step
    for v in (3.0, 30.0, 300.0):
        assert min(dtmax, p_gg * v ** -0.2) == pytest.approx(_dt_target(v), rel=1e-12)
        assert min(dtmax, p_gw * v ** -0.2) == pytest.approx(_dt_target(v, walls=True), rel=1e-12)
    assert p_gb == 0.0  # no body
    assert follows_flow(sim.deck)
    hand = make_deck(material=GLASS, radius=R, count=2).model_copy(update={"time": sim.deck.time.model_copy(
        update={"dt": 1e-7})})
    off = make_deck(material=GLASS, radius=R, count=2).model_copy(update={"time": sim.deck.time.model_copy(
        update={"adaptive": False})})
    assert not follows_flow(hand) and not follows_flow(off)  # a hand-set dt is never adapted


@pytest.mark.parametrize("walls", [False, True])
def test_a_fast_contact_shrinks_dt_at_once_to_its_step(walls):
    """At rest dt is the Rayleigh step; give the grain pair (or the grain next to the wall) a
    closing speed of 40 m/s and the next look (within DT_EVERY steps) sets dt to the step of a
    40 m/s contact in one change, without a step in between."""
    sim = _pair(gap=(0.5 if walls else 0.2) * R, walls=walls)
    seq = _run(sim, 3 * K.DT_EVERY, 1)
    assert seq == [] and sim.dt == _dt_target(0.0), "at rest dt stays at the Rayleigh step"
    v = 40.0
    if walls:
        sim.state.vel[sim.state.pid == 0, 0] = -v  # toward the x- wall, R / 10 away
    else:
        sim.state.vel[:, 0] = np.where(sim.state.pid == 0, 0.5 * v, -0.5 * v)
    seq = _run(sim, 5 * K.DT_EVERY, 1)
    assert len(seq) >= 1
    step, dt = seq[0]
    assert step == 4 * K.DT_EVERY, "changed at the first look after the speed appeared"
    assert dt == pytest.approx(_dt_target(v, walls), rel=1e-9), "straight to the target"
    assert dt < 0.7 * _dt_target(0.0)


def test_fast_grains_with_nothing_to_hit_do_not_count():
    """A grain in free flight with no listed partner, one sliding along a wall, one rising above
    the top of a box without a lid: none closes on anything, dt stays at the Rayleigh step."""
    sim = _pair(gap=0.5 * R, walls=True)  # the pair 0.5 R apart: beyond the skin, not listed
    s = sim.state
    first = s.pid == 0
    s.vel[first] = [0.0, 50.0, 50.0]       # along the x- wall it is next to
    s.vel[~first] = [0.0, -40.0, 0.0]       # free flight, away from the first one
    assert _run(sim, 4 * K.DT_EVERY, 5) == [] and sim.dt == _dt_target(0.0)
    first = s.pid == 0                      # (a list build sorts the grains: find it again)
    s.pos[first, 2] = sim.deck.box.size[2] + 0.5 * R  # above the box (no lid), rising, by the wall
    sim.ip[8] = 1
    assert _run(sim, 8 * K.DT_EVERY, 5) == [] and sim.dt == _dt_target(0.0)
    first = s.pid == 0
    assert s.wslot[first][0] >= 0 and s.pos[first, 2][0] > sim.deck.box.size[2]
    s.vel[first] = [-50.0, 0.0, 0.0]        # now toward the wall: counted
    seq = _run(sim, 10 * K.DT_EVERY, 5)
    assert seq[0] == (9 * K.DT_EVERY, pytest.approx(_dt_target(50.0, walls=True), rel=1e-9))


def test_a_quiet_flow_grows_dt_by_at_most_the_factor_and_never_past_the_rayleigh_step():
    sim = _pair()
    dtmax = float(sim.fp[13])
    sim.set_dt(dtmax / 5.0)
    seq = _run(sim, 40 * K.DT_EVERY, 7)
    dts = [dtmax / 5.0] + [dt for _, dt in seq]
    steps = [s for s, _ in seq]
    assert all(s % K.DT_EVERY == 0 for s in steps), "a look every DT_EVERY steps"
    assert np.diff(steps).min() == K.DT_EVERY
    ratios = np.array(dts[1:]) / np.array(dts[:-1])
    assert np.all(ratios <= K.DT_GROW * (1 + 1e-15))
    assert np.allclose(ratios[:-1], K.DT_GROW, rtol=1e-14), "grows by the factor while far below"
    assert dts[-1] == dtmax and max(dts) == dtmax, "lands on safety x t_R and stays"
    assert len(seq) == math.ceil(math.log(5.0) / math.log(K.DT_GROW))


def test_dt_rule():
    f = K.dt_rule
    assert f(1.0, 0.5, 2.0) == 0.5                       # shrink at once
    assert f(1.0, 0.99, 2.0) == 1.0                      # within DT_HYST: no change
    assert f(1.0, 1.01, 2.0) == 1.0
    assert f(1.0, 1.1, 2.0) == 1.1                       # up to the target
    assert f(1.0, 1.9, 2.0) == K.DT_GROW                 # at most the factor
    assert f(1.9, 2.0, 2.0) == 2.0                       # never above dtmax
    assert f(2.0, 2.0, 2.0) == 2.0


def _cloud(chunk, threads):
    numba.set_num_threads(threads)
    sim = _adaptive(walled_cloud(7, 21))
    seq = _run(sim, 500, chunk)
    return sim, seq


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs at least 2 numba threads")
def test_bitwise_the_same_on_one_and_two_threads_and_in_any_chunking():
    a, sa = _cloud(500, 1)
    b, sb = _cloud(37, 2)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert len(sa) >= 5, "the scene must change dt several times"
    assert any(d1 > d0 for (_, d0), (_, d1) in zip(sa, sa[1:])) and any(
        d1 < d0 for (_, d0), (_, d1) in zip(sa, sa[1:])), "both ways"
    assert sa == sb
    assert a.time == b.time and a.step == b.step == 500
    for name in ("pos", "vel", "omg", "frc"):
        assert np.array_equal(a.by_id(name), b.by_id(name)), name


def test_restart_is_bitwise_and_keeps_dt_and_the_look_counter(tmp_path):
    from cratersim.io.files import read_state, save_state
    from cratersim.solver import Simulation
    sim = _adaptive(walled_cloud(7, 21))
    _run(sim, 301, 50)
    assert sim.ip[12] == 301 % K.DT_EVERY != 0
    with h5py.File(tmp_path / "s.h5", "w") as f:
        save_state(f.create_group("state"), sim)
    with h5py.File(tmp_path / "s.h5", "r") as f:
        back = Simulation.from_checkpoint(read_state(f["state"]), sim.deck)
    assert back.dt == sim.dt and back.ip[12] == sim.ip[12] and np.array_equal(back.fp, sim.fp)
    assert back.time == sim.time
    s1 = _run(sim, 600, 600)
    s2 = _run(back, 600, 13)
    assert s1 == s2 and len(s1) >= 3
    assert back.time == sim.time
    for name in ("pos", "vel", "omg"):
        assert np.array_equal(back.by_id(name), sim.by_id(name)), name


def test_a_state_from_before_the_adaptive_step_loads_with_a_fixed_step(tmp_path):
    from cratersim.io.files import read_state, save_state
    from cratersim.solver import Simulation
    sim = walled_cloud(6, 7)
    sim.advance(50)
    with h5py.File(tmp_path / "s.h5", "w") as f:
        g = f.create_group("state")
        save_state(g, sim)
        ip, fp = g["ip"][...], g["fp"][...]
        del g["ip"], g["fp"]
        g["ip"] = ip[:12]                              # the layout written before ip[12], fp[13:]
        g["fp"] = fp[:13]
    with h5py.File(tmp_path / "s.h5", "r") as f:
        back = Simulation.from_checkpoint(read_state(f["state"]), sim.deck)
    assert back.fp.shape[0] == K.NFP and back.ip.shape[0] == K.NIP and not back.adaptive
    assert back.advance(200) == 200 and back.dt == sim.dt
    sim.advance(200)
    for name in ("pos", "vel", "omg"):
        assert np.array_equal(back.by_id(name), sim.by_id(name)), name


def test_time_adaptive_must_be_a_boolean(tmp_path):
    from helpers.decks import TINY_BED
    p = tmp_path / "bed.toml"
    p.write_text(TINY_BED.replace("[time]\n", "[time]\nadaptive = \"yes\"\n"))
    r = subprocess.run([sys.executable, "-m", "cratersim.cli", "check", str(p)], capture_output=True, text=True,
                       timeout=120)
    msg = r.stdout + r.stderr
    assert r.returncode == 2, msg
    assert "time.adaptive" in msg and "Traceback" not in msg


TINY_IMPACT = """
[impact]
bed = "{bed}"
[projectile]
radius = 1.5e-3
velocity = 15.0
[time]
end = 0.004
adaptive = {adaptive}
[output]
interval = 0.001
energy_interval = 0.0002
checkpoint_wall = 0
"""


class _Quiet:
    def print(self, *a, **k):
        pass

    warn = table = update = finish = print

    def task(self, *a):
        return None


@pytest.fixture(scope="module")
def tiny_impacts(tmp_path_factory):
    """The tiny bed (tests/helpers/decks.py), and a 15 m/s impact into it with the fixed and the adaptive
    step: their outputs."""
    from helpers.decks import TINY_BED
    from cratersim.deck import load_deck_any
    from cratersim.stages.deposit import run_deposit
    from cratersim.stages.impact import run_impact
    d = tmp_path_factory.mktemp("adaptive")
    (d / "bed.toml").write_text(TINY_BED)
    deck, text = load_deck_any(d / "bed.toml")
    run_deposit(deck, text, d / "bed.h5", _Quiet(), force=True)
    out = {}
    for adaptive in ("false", "true"):
        (d / f"impact_{adaptive}.toml").write_text(TINY_IMPACT.format(bed="bed.h5", adaptive=adaptive))
        deck, text = load_deck_any(d / f"impact_{adaptive}.toml")
        res = run_impact(deck, text, d / f"impact_{adaptive}.h5", _Quiet(), force=True)
        with h5py.File(d / f"impact_{adaptive}.h5") as f:
            out[adaptive == "true"] = dict(res, steps=int(f.attrs["steps"]), dt=f["projectile/dt"][...],
                                           step=f["projectile/step"][...], t=f["projectile/time"][...],
                                           z=f["projectile/pos"][:, 2], dt0=float(f["impact"].attrs["dt"]))
    return out


def test_the_impact_closes_its_energy_budget_as_with_the_fixed_step(tiny_impacts):
    fixed, adaptive = tiny_impacts[False], tiny_impacts[True]
    assert np.all(fixed["dt"] == fixed["dt0"]), "time.adaptive = false: one dt"
    assert adaptive["dt"][0] == adaptive["dt0"] == fixed["dt0"], "it starts from the step for U"
    assert adaptive["dt"].max() > 1.3 * adaptive["dt0"], "and follows the flow"
    assert adaptive["steps"] < 0.8 * fixed["steps"]
    assert abs(fixed["energy_error"]) < 0.01
    assert abs(adaptive["energy_error"]) <= max(2.0 * abs(fixed["energy_error"]), 2e-3)
    # the same impact: the projectile's path to a small fraction of its travel
    z = np.interp(fixed["t"], adaptive["t"], adaptive["z"])
    travel = fixed["z"][0] - fixed["z"].min()
    assert travel > 1e-3 and np.abs(z - fixed["z"]).max() < 0.05 * travel
    assert np.all(np.diff(adaptive["step"]) > 0) and adaptive["step"][-1] <= adaptive["steps"]
