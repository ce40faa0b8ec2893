"""A finished deposit or impact records its particle-step rate for `cratersim check`
(cratersim/rates.py, Runner in stages/common.py); a run stopped early records nothing, and a
rates file that cannot be written costs a warning, never the run."""
import json
import socket

import pytest

from helpers.decks import TINY_BED


@pytest.fixture
def rates(tmp_path, monkeypatch):
    p = tmp_path / "cache" / "rates.json"
    monkeypatch.setenv("CRATERSIM_RATES", str(p))
    return p


def _runner(tmp_path, until=None):
    import tomllib
    from cratersim.console import Console
    from cratersim.deck import validate
    from cratersim.scene import grain_radii, make_simulation, place_grains
    from cratersim.stages.common import Runner
    deck = validate(tomllib.loads(TINY_BED), "tiny")
    n = 60
    radii = grain_radii(deck, n)
    sim = make_simulation(deck, place_grains(deck, n, radii), radii)
    sim.set_dt(2e-6)
    return Runner(sim, None, {}, TINY_BED, "deposit", tmp_path / "x.ckpt", Console(quiet=True), until=until)


def _read(p):
    return json.loads(p.read_text())["runs"]


def test_a_finished_run_records_its_rate(tmp_path, rates, monkeypatch):
    import cratersim.rates as R
    monkeypatch.setattr(R, "MIN_WALL_S", 0.0)
    r = _runner(tmp_path)
    with r:
        assert r.run_until(400 * 2e-6) == "done"
    (e,) = _read(rates)
    st = r.rate_stats
    assert e["stage"] == "deposit" and e["grains"] == 60 and e["host"] == socket.gethostname()
    assert e["friction"] is True and e["ranks"] == 1 and e["threads"] >= 1
    assert 0 < e["steps"] == st["steps"] < 400  # the first advance (priming, compilation) left out
    assert e["rate"] == pytest.approx(st["steps"] * 60 / st["wall"])
    assert e["kernel_rate"] >= e["rate"] * 0.999  # the kernels' time is part of the loop's
    assert R.load()[1] is None


def test_a_run_stopped_at_until_or_by_an_error_records_nothing(tmp_path, rates, monkeypatch):
    import cratersim.rates as R
    monkeypatch.setattr(R, "MIN_WALL_S", 0.0)
    r = _runner(tmp_path, until=200 * 2e-6)
    with r:
        assert r.run_until(400 * 2e-6) == "until"
    assert not rates.exists()
    r = _runner(tmp_path)
    with pytest.raises(RuntimeError):
        with r:
            r.run_until(100 * 2e-6)
            raise RuntimeError("the stage failed after its loop")
    assert not rates.exists()


def test_runs_shorter_than_min_wall_are_not_recorded(tmp_path, rates, monkeypatch):
    import cratersim.rates as R
    assert R.MIN_WALL_S == 2.0
    monkeypatch.setattr(R, "MIN_WALL_S", 1e9)
    r = _runner(tmp_path)
    with r:
        r.run_until(100 * 2e-6)
    assert not rates.exists()


def test_unwritable_rates_file_warns_and_the_run_goes_on(tmp_path, monkeypatch, capsys):
    import cratersim.rates as R
    monkeypatch.setattr(R, "MIN_WALL_S", 0.0)
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("CRATERSIM_RATES", str(blocker / "rates.json"))  # its parent is a file
    r = _runner(tmp_path)
    with r:
        assert r.run_until(100 * 2e-6) == "done"
    err = capsys.readouterr().err
    assert "warning" in err and "could not record" in err


def test_record_keeps_the_newest_and_replaces_a_damaged_file(rates):
    import cratersim.rates as R
    rates.parent.mkdir(parents=True)
    rates.write_text("{damaged")
    e = dict(rate=1e6, grains=10, threads=1, friction=False, stage="impact", host="h", date="2026-12-22T00:00:00+00:00")
    R.record(dict(e, steps=0))
    assert [x["steps"] for x in _read(rates)] == [0]
    for k in range(1, R.KEEP + 5):
        R.record(dict(e, steps=k, host=f"h{k}"))
    got = [x["steps"] for x in _read(rates)]
    assert got == list(range(5, R.KEEP + 5))
    assert sorted(p.name for p in rates.parent.iterdir()) == ["rates.json"]  # no temporary left


def test_a_new_run_replaces_the_like_runs_only(rates):
    import cratersim.rates as R
    e = dict(rate=1e6, grains=1000, threads=2, ranks=1, friction=True, stage="deposit", host="h",
             date="2026-12-22T00:00:00+00:00")
    big = dict(e, grains=384000, steps=-1)
    R.record(big)
    for k in range(3 * R.KEEP):  # many small runs (cratersim verify) do not push the large one out
        R.record(dict(e, grains=1000 + k % 7, steps=k))
    runs = _read(rates)
    assert big in runs and len(runs) == 2 and runs[-1]["steps"] == 3 * R.KEEP - 1
    others = [dict(e, grains=1300), dict(e, threads=1), dict(e, stage="impact"), dict(e, friction=False),
              dict(e, ranks=2), dict(e, host="g")]
    for o in others:
        R.record(o)
    assert len(_read(rates)) == 2 + len(others)


def test_rates_path_defaults_to_the_cache_dir(monkeypatch, tmp_path):
    import cratersim.rates as R
    monkeypatch.delenv("CRATERSIM_RATES", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert R.rates_path() == tmp_path / "cratersim" / "rates.json"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert R.rates_path() == tmp_path / "home" / ".cache" / "cratersim" / "rates.json"


def test_any_failure_of_the_record_costs_a_warning_not_the_run(tmp_path, rates, monkeypatch, capsys):
    import cratersim.rates as R

    def broken(runner):
        raise RuntimeError("disk on fire")
    monkeypatch.setattr(R, "record_run", broken)
    r = _runner(tmp_path)
    with r:
        assert r.run_until(100 * 2e-6) == "done"
    err = capsys.readouterr().err
    assert "warning" in err and "rate was not recorded (RuntimeError: disk on fire)" in err
