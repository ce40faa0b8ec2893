"""`cratersim check`'s prediction: a rate of this machine (recorded by a finished run, else
measured now, else a nominal constant said to be one), --json as one consistent object, a
damaged rates file costs a warning, never the check."""
import json
import math
import os
import socket
import subprocess
import sys

import pytest

from helpers.decks import TINY_BED

EXE = [sys.executable, "-m", "cratersim.cli"]
FIELDS = {"stage", "grains", "dt", "adaptive", "steps", "particle_steps", "predicted_s", "rate", "rate_source"}


def run(*args, rates, cwd=None):
    env = dict(os.environ, CRATERSIM_RATES=str(rates))
    return subprocess.run(EXE + [str(a) for a in args], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=600)


def entry(**kw):
    e = dict(rate=1.234e6, kernel_rate=1.5e6, grains=200, steps=5000, wall_s=3.0, threads=1, ranks=1,
             friction=True, stage="deposit", host=socket.gethostname(), date="2026-12-20T10:00:00+00:00",
             version="0.1.0")
    e.update(kw)
    return e


@pytest.fixture
def deck(tmp_path):
    p = tmp_path / "bed.toml"
    p.write_text(TINY_BED)
    return p


def table(stdout):
    """{quantity: value} of the derived table, its wrapped cells joined; asserts 80 columns."""
    rows, key = {}, None
    for line in stdout.split("derived", 1)[1].splitlines():
        assert len(line) <= 80, line
        if not line.startswith("│"):
            continue
        q, v = (c.strip() for c in line.strip("│").split("│"))
        if q:
            key = q
            rows[key] = v
        else:
            rows[key] += " " + v
    return rows


def check_json(deck, rates, *extra):
    r = run("check", deck, "--json", "--threads", "1", *extra, rates=rates)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) == 1, r.stdout  # one object, nothing else
    js = json.loads(lines[0])
    assert isinstance(js, dict) and FIELDS <= set(js), js
    return js, r.stderr


def consistent(js):
    assert js["particle_steps"] == js["steps"] * js["grains"]
    assert math.isclose(js["predicted_s"], js["particle_steps"] / js["rate"], rel_tol=1e-12)
    assert js["rate"] > 0 and js["dt"] > 0 and js["steps"] > 0 and js["memory_mb"] > 0


def test_json_recorded_rate_of_this_host_and_thread_count(deck, tmp_path):
    rates = tmp_path / "rates.json"
    newer = dict(date="2026-12-21T10:00:00+00:00")  # each would win if it were eligible
    runs = [entry(),
            entry(rate=9e9, host="elsewhere", **newer),      # another machine
            entry(rate=8e9, threads=7, **newer),             # another thread count
            entry(rate=7e9, stage="impact", **newer),        # another stage
            entry(rate=6e9, friction=False, **newer),        # frictionless
            entry(rate=5e9, ranks=2, **newer),               # under mpiexec
            entry(rate=4e9, grains=99, **newer)]             # under half the deck's grains
    rates.write_text(json.dumps({"version": 1, "runs": runs}))
    js, err = check_json(deck, rates)
    assert js["rate_source"] == "recorded", js
    assert js["rate"] == 1.234e6
    assert js["stage"] == "deposit" and js["grains"] == 200 and js["friction"] is True
    assert "last run on this host 2026-12-20 10:00" in js["rate_detail"]
    consistent(js)
    assert "warning" not in err
    r = run("check", deck, "--threads", "1", rates=rates)
    rows = table(r.stdout)
    assert rows["rate"] == ("1.23e+06 particle-steps/s: last run on this host 2026-12-20 10:00 UTC: deposit of "
                            "200 grains, 5000 steps in 3 s, 1 thread"), rows
    assert rows["particle-steps"] == f"{js['particle_steps']:.3g}"
    assert rows["memory estimate"].startswith(f"{js['memory_mb']:.1f} MB")
    assert rows["predicted wall time"].split(" at most")[0] in (f"{js['predicted_s']:.3g} s",
                                                                f"{js['predicted_s'] / 60:.3g} min")


def test_nearest_grain_count_then_newest(deck, tmp_path):
    rates = tmp_path / "rates.json"
    runs = [entry(rate=2e6, grains=1000, date="2026-12-21T10:00:00+00:00"),
            entry(rate=3e6, grains=210, date="2026-12-19T10:00:00+00:00"),
            entry(rate=4e6, grains=190, date="2026-12-20T10:00:00+00:00")]
    rates.write_text(json.dumps({"version": 1, "runs": runs}))
    js, _ = check_json(deck, rates)
    assert js["rate"] == 4e6, js  # 210 and 190 are as near to 200: the newer of the two


def test_no_record_no_measure_is_nominal_and_says_so(deck, tmp_path):
    from cratersim.checkdeck import NOMINAL_RATE
    rates = tmp_path / "absent.json"
    js, err = check_json(deck, rates, "--no-measure")
    assert js["rate_source"] == "nominal" and js["rate"] == NOMINAL_RATE[True]
    assert "nominal, not measured" in js["rate_detail"]
    consistent(js)
    assert "warning" not in err
    assert not rates.exists()  # check never writes the rates file
    r = run("check", deck, "--threads", "1", "--no-measure", rates=rates)
    assert r.returncode == 0, r.stderr
    rows = table(r.stdout)
    assert rows["rate"].startswith("1.3e+07 particle-steps/s: nominal, not measured"), rows
    assert rows["predicted wall time"].endswith("at most, 1 thread (start-up apart)"), rows


def test_no_record_measures_the_decks_scene(deck, tmp_path):
    rates = tmp_path / "absent.json"
    js, _ = check_json(deck, rates)
    assert js["rate_source"] == "measured", js
    assert "measured now: 200 grains" in js["rate_detail"] and "1 thread" in js["rate_detail"]
    consistent(js)
    steps = int(js["rate_detail"].split(" grains, ")[1].split(" steps")[0])
    assert steps >= 200


def test_measure_overrides_a_record(deck, tmp_path):
    rates = tmp_path / "rates.json"
    rates.write_text(json.dumps({"version": 1, "runs": [entry()]}))
    js, _ = check_json(deck, rates, "--measure")
    assert js["rate_source"] == "measured" and js["rate"] != 1.234e6


@pytest.mark.parametrize("content", ["{not json", '{"runs": 3}', "[1, 2]", "\xff\xfe"])
def test_damaged_rates_file_warns_and_measures(deck, tmp_path, content):
    rates = tmp_path / "rates.json"
    rates.write_bytes(content.encode("latin-1"))
    js, err = check_json(deck, rates)
    assert js["rate_source"] == "measured", js
    assert "warning" in err and str(rates) in err
    assert "Traceback" not in err
    consistent(js)
    js, err = check_json(deck, rates, "--no-measure")
    assert js["rate_source"] == "nominal" and "warning" in err


def test_malformed_entries_are_skipped_the_rest_used(deck, tmp_path):
    rates = tmp_path / "rates.json"
    runs = [{"rate": "fast"}, entry(rate=-1.0), 7, entry(rate=2.5e6)]
    rates.write_text(json.dumps({"version": 1, "runs": runs}))
    js, err = check_json(deck, rates, "--no-measure")
    assert js["rate_source"] == "recorded" and js["rate"] == 2.5e6
    assert "3 malformed entries ignored" in " ".join(err.split())


def test_bad_deck_exits_2_under_json_with_the_message_on_stderr(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(TINY_BED.replace("count = 200", "count = -5"))
    r = run("check", p, "--json", rates=tmp_path / "r.json")
    assert r.returncode == 2
    assert r.stdout == ""
    assert "particles.count" in r.stderr and "Traceback" not in r.stderr
    r = run("check", tmp_path / "nope.toml", "--json", rates=tmp_path / "r.json")
    assert r.returncode == 2 and r.stdout == "" and "no such deck file" in r.stderr


def test_deposit_steps_count_fall_ramp_and_final_settling(deck, tmp_path):
    from cratersim.deck import load_deck_any
    from cratersim.checkdeck import plan_run
    from cratersim.deck import Deposit
    from cratersim.stages.deposit import plan
    # the fall method softens the modulus and ramps it back (the sequential one, where there is
    # deposit.method, starts at the real modulus: no ramp)
    fall = ["deposit.method=fall"] if "method" in Deposit.model_fields else []
    d, _ = load_deck_any(deck, fall)
    assert plan(d)["E_fall"] == 1.0e8
    pr = plan_run(d)
    assert pr["steps_fall"] == math.ceil(d.time.end / plan(d)["limits_fall"].dt)
    assert pr["steps"] == pr["steps_fall"] + pr["steps_ramp"]
    # two ramp stages of 4 ms at 1e8 -> 1e9 Pa: each at least 4 ms / the fall's dt steps
    assert pr["steps_ramp"] >= 2 * math.ceil(0.004 / plan(d)["limits_fall"].dt)
    d2, _ = load_deck_any(deck, fall + ["deposit.youngs_modulus=1.0e9"])  # no softening: no ramp
    assert plan_run(d2)["steps_ramp"] == 0
    if "final_settle_time" in Deposit.model_fields:  # after the ramp: at most that long at the real dt
        d3, _ = load_deck_any(deck, fall + ["deposit.final_settle_time=0"])
        from cratersim.physics.timestep import time_step
        pl = plan(d)  # the deposit's last ramp stage: the real modulus at the settled bed's speeds
        dt_real = time_step(d, pl["tables_real"], 0, float(pl["radii"].min()), max(d.deposit.settle_speed, 0.1)).dt
        assert pr["steps_ramp"] - plan_run(d3)["steps_ramp"] == math.ceil(d.deposit.final_settle_time / dt_real)


TINY_IMPACT = """
[impact]
bed = "bed.h5"
[projectile]
radius = 1.5e-3
material = "projectile"
velocity = 5.0
[time]
end = 0.002
[output]
interval = 0.001
"""


@pytest.fixture(scope="module")
def bed_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("bed")
    (d / "bed.toml").write_text(TINY_BED)
    (d / "impact.toml").write_text(TINY_IMPACT)
    r = run("deposit", "bed.toml", "-o", "bed.h5", "-q", "--threads", "1", rates=d / "deposit_rates.json", cwd=d)
    assert r.returncode == 0, r.stdout + r.stderr
    return d


def test_impact_deck_measures_on_its_bed_file(bed_dir, tmp_path):
    js, _ = check_json(bed_dir / "impact.toml", tmp_path / "absent.json")
    assert js["stage"] == "impact" and js["grains"] == 200
    assert js["rate_source"] == "measured" and "(the bed file, the projectile fired)" in js["rate_detail"]
    consistent(js)
    # an impact's recorded rate is not a deposit's
    rates = tmp_path / "rates.json"
    rates.write_text(json.dumps({"version": 1, "runs": [entry(stage="impact", rate=3.5e6), entry(rate=1e9)]}))
    js, _ = check_json(bed_dir / "impact.toml", rates)
    assert js["rate_source"] == "recorded" and js["rate"] == 3.5e6


def test_column_of_a_large_bed_is_capped_and_whole(bed_dir, monkeypatch):
    """The piece of a bed larger than MEASURE_GRAINS: a central column, no grain across its walls."""
    import numpy as np
    import cratersim.checkdeck as C
    from cratersim.deck import load_deck_any
    monkeypatch.chdir(bed_dir)
    monkeypatch.setattr(C, "MEASURE_GRAINS", 80)
    d, _ = load_deck_any(bed_dir / "impact.toml", [])
    pr = C.plan_run(d)
    sim, scene = C._impact_piece(d, pr)
    s = sim.state
    L = sim.deck.box.size
    assert "central column" in scene and 20 < s.n <= 80
    assert L[0] < d.box.size[0] and L[2] == d.box.size[2]
    assert np.all(s.pos[:, 0] >= s.rad) and np.all(s.pos[:, 0] <= L[0] - s.rad)
    assert np.all(s.pos[:, 1] >= s.rad) and np.all(s.pos[:, 1] <= L[1] - s.rad)
    assert s.nb == 1 and s.bpos[0, 2] > float(np.max(s.pos[:, 2]))


def test_a_run_of_under_half_the_grains_does_not_stand_for_the_deck(deck, tmp_path):
    rates = tmp_path / "rates.json"
    rates.write_text(json.dumps({"version": 1, "runs": [entry(rate=4e9, grains=99)]}))
    js, _ = check_json(deck, rates, "--no-measure")
    assert js["rate_source"] == "nominal", js
    rates.write_text(json.dumps({"version": 1, "runs": [entry(rate=4e9, grains=100)]}))
    js, _ = check_json(deck, rates, "--no-measure")
    assert js["rate_source"] == "recorded" and js["rate"] == 4e9


def _fake_measure(deck, pr):
    return dict(rate=2.0e6, grains=200, steps=300, seconds=1.0, threads=1, setup_s=0.1, scene="a scene")


@pytest.mark.parametrize("load,busy", [(0.2, False), (1.9, True)])
def test_a_busy_machine_is_said_in_the_line_and_the_json(deck, tmp_path, monkeypatch, load, busy):
    import cratersim.checkdeck as C
    from cratersim.deck import load_deck_any
    monkeypatch.setenv("CRATERSIM_RATES", str(tmp_path / "absent.json"))
    monkeypatch.setattr(C, "measure_rate", _fake_measure)
    monkeypatch.setattr(os, "getloadavg", lambda: (load, load, load))
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    d, _ = load_deck_any(deck, [])
    warnings = []
    js, _, _ = C.plan_json(d, None, warnings.append)
    assert js["rate_source"] == "measured" and js["rate"] == 2.0e6 and js["busy"] is busy
    assert js["rate_detail"].endswith("; the machine was busy, load 1.9 on 2 cores") is busy
    assert any("this machine is busy (load average 1.9 on 2 cores)" in w for w in warnings) is busy


def test_a_failed_timed_run_falls_back_to_nominal_with_a_warning(deck, tmp_path, monkeypatch):
    import cratersim.checkdeck as C
    from cratersim.deck import load_deck_any

    def boom(deck, pr):
        raise MemoryError("no room for the piece")
    monkeypatch.setenv("CRATERSIM_RATES", str(tmp_path / "absent.json"))
    monkeypatch.setattr(C, "measure_rate", boom)
    d, _ = load_deck_any(deck, [])
    warnings = []
    js, _, _ = C.plan_json(d, True, warnings.append)
    assert js["rate_source"] == "nominal" and js["rate"] == C.NOMINAL_RATE[True]
    assert any("timed run of the deck's scene failed (MemoryError: no room for the piece)" in w for w in warnings)
