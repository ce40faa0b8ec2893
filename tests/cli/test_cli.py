"""The command line: help is instant, bad input exits 2 with a clear message, outputs are
never overwritten silently, restart is bitwise exact."""
import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers.decks import BAD_DECK_BASE as BASE

ROOT = Path(__file__).resolve().parents[2]
EXE = [sys.executable, "-m", "cratersim.cli"]


def run(*args, cwd=None, env=None):
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run(EXE + [str(a) for a in args], capture_output=True, text=True, cwd=cwd, env=e, timeout=600)


def test_help_imports_no_kernels():
    """--help needs no kernel: numba, h5py and numpy stay unimported (what makes it instant;
    timed in bench/startup.py, not here: a timed test fails on a loaded host)."""
    r = run("--help")
    assert r.returncode == 0 and "deposit" in r.stdout and "impact" in r.stdout
    for cmd in ("check", "deposit", "impact", "restart", "analyse", "demo"):
        r = run(cmd, "--help")
        assert r.returncode == 0, r.stderr
    code = ("import sys; sys.argv=['cratersim','--help']\n"
            "import cratersim.cli as c\n"
            "try:\n    c.app()\nexcept SystemExit:\n    pass\n"
            "bad=[m for m in ('numba','h5py','numpy') if m in sys.modules]\n"
            "print('IMPORTED', bad)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert "IMPORTED []" in r.stdout, r.stdout + r.stderr


BAD = {
    "unknown key": ("[box]\nsize=[0.02,0.02,0.05]\nsizee=1\n", "box.sizee"),
    "negative radius": ("[particles]\nradius=-1e-3\n", "particles.radius"),
    "epsilon above 1": ("[contact]\nrestitution=1.5\n", "contact.restitution"),
    "negative friction": ("[contact]\nfriction=-0.1\n", "contact.friction"),
    "negative rolling friction": ("[contact]\nrolling_friction=-0.1\n", "contact.rolling_friction"),
    "negative wall rolling friction": ("[walls]\nrolling_friction=-0.1\n", "walls.rolling_friction"),
    "negative pair rolling friction": ("[[contact.pairs]]\nmaterials=['a','a']\nrolling_friction=-1\n",
                                       "contact.pairs.0.rolling_friction"),
    "negative surface energy": ("[contact]\nsurface_energy=-0.1\n", "contact.surface_energy"),
    "negative wall surface energy": ("[walls]\nsurface_energy=-0.1\n", "walls.surface_energy"),
    "negative pair surface energy": ("[[contact.pairs]]\nmaterials=['a','a']\nsurface_energy=-1\n",
                                     "contact.pairs.0.surface_energy"),
    "wrong type": ("[gravity]\ng='strong'\n", "gravity.g"),
    "box too small": ("[particles]\ncount=100000\n", "random close packing"),
    "unknown material": ("[particles]\nmaterial='basalt'\n", "basalt"),
    "count and fill height": ("[particles]\nfill_height=0.01\n", "exactly one"),
    "bad dt": ("[time]\ndt=-1\n", "time.dt"),
    "bad damping model": ("[contact]\ndamping='viscous'\n", "contact.damping"),
    "not toml": ("[box\n", "not valid TOML"),
}

def _merge(base, patch):
    import tomllib
    from cratersim.deck import deep_merge, to_toml
    try:
        extra = tomllib.loads(patch)
    except tomllib.TOMLDecodeError:
        return patch
    return to_toml(deep_merge(tomllib.loads(base), extra))


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_decks_exit_2_with_the_key(tmp_path, name):
    patch, expect = BAD[name]
    p = tmp_path / "bad.toml"
    p.write_text(_merge(BASE, patch))
    r = run("check", p)
    assert r.returncode == 2, (r.stdout, r.stderr)
    msg = r.stdout + r.stderr
    assert expect in msg, msg
    assert "Traceback" not in msg
    assert str(p.name) in msg or "bad.toml" in msg


def test_surface_energy_whose_contacts_break_beyond_reach_exits_2(tmp_path):
    """A JKR work of adhesion whose break separation the kernels would not follow (stages.check)."""
    p = tmp_path / "bad.toml"
    p.write_text(_merge(BASE, "[contact]\nsurface_energy=1e6\n"))
    r = run("check", p)
    msg = r.stdout + r.stderr
    assert r.returncode == 2, msg
    assert "contact.surface_energy" in msg and "Traceback" not in msg
    p.write_text(_merge(BASE, "[contact]\nsurface_energy=0.05\n"))
    r = run("check", p)
    assert r.returncode == 0, r.stdout + r.stderr


def test_bad_override_and_missing_file(tmp_path):
    r = run("check", tmp_path / "nope.toml")
    assert r.returncode == 2 and "no such deck file" in r.stdout + r.stderr
    p = tmp_path / "d.toml"
    p.write_text(BASE)
    r = run("check", p, "--set", "contact.friction")
    assert r.returncode == 2 and "KEY.PATH=VALUE" in r.stdout + r.stderr
    r = run("check", p, "--set", "contact.friction=0.25")
    assert r.returncode == 0 and "friction = 0.25" in r.stdout


def test_check_prints_derived_numbers(tmp_path):
    p = tmp_path / "d.toml"
    p.write_text(BASE)
    r = run("check", p)
    assert r.returncode == 0, r.stderr
    for word in ("Rayleigh time", "Hertz contact time", "dt for the fall", "memory estimate", "grains"):
        assert word in r.stdout


def test_foreign_and_truncated_files_are_refused(tmp_path):
    junk = tmp_path / "junk.h5.ckpt"
    junk.write_bytes(b"not hdf5 at all")
    r = run("restart", junk)
    assert r.returncode == 2 and "not a readable HDF5" in r.stdout + r.stderr
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    r = run("restart", other)
    assert r.returncode == 2 and "not a cratersim file" in r.stdout + r.stderr


def test_shipped_decks_validate(tmp_path):
    decks = sorted((ROOT / "inputs").glob("*.toml"))
    assert decks
    for d in decks:
        from cratersim.deck import read_toml, validate
        data = read_toml(d)
        if "impact" in data:
            continue  # checked with its bed in test_impact
        validate(data, str(d))


def _state_by_id(path):
    with h5py.File(path) as f:
        g = f["state"]
        pid = g["pid"][...]
        out = {}
        for k in ("pos", "vel", "omg"):
            a = g[k][...]
            b = np.empty_like(a)
            b[pid] = a
            out[k] = b
        return out


@pytest.mark.parametrize("method,first,second", [("fall", "0.03", "0.083"),  # the second inside the ramp
                                                 ("sequential", "0.002", "0.004")])
def test_deposit_restart_is_bitwise_identical(tmp_path, tiny_bed_deck, method, first, second):
    m = ("--set", f"deposit.method={method}")
    full = tmp_path / "full.h5"
    r = run("deposit", tiny_bed_deck, "-o", full, "-q", *m)
    assert r.returncode == 0, r.stdout + r.stderr
    part = tmp_path / "part.h5"
    r = run("deposit", tiny_bed_deck, "-o", part, "-q", "--until", first, *m)
    assert r.returncode == 0, r.stdout + r.stderr
    ck = Path(str(part) + ".ckpt")
    assert ck.exists()
    r = run("restart", ck, "-q", "--until", second)
    assert r.returncode == 0, r.stdout + r.stderr
    r = run("restart", ck, "-q")
    assert r.returncode == 0, r.stdout + r.stderr
    a, b = _state_by_id(full), _state_by_id(part)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    with h5py.File(full) as f, h5py.File(part) as g:
        assert np.array_equal(f["snapshots/time"][...], g["snapshots/time"][...])
        assert np.array_equal(f["snapshots/pos"][...], g["snapshots/pos"][...])
        assert np.array_equal(f["energy/total"][...], g["energy/total"][...])


def test_wall_time_leaves_out_the_time_between_restarts(tmp_path, tiny_bed_deck):
    """The file's wall_time is the run's own: a stop and a restart 5 s later add nothing."""
    part = tmp_path / "part.h5"
    t0 = time.time()
    r = run("deposit", tiny_bed_deck, "-o", part, "-q", "--until", "0.002")
    assert r.returncode == 0, r.stdout + r.stderr
    time.sleep(5.0)
    r = run("restart", Path(str(part) + ".ckpt"), "-q")
    assert r.returncode == 0, r.stdout + r.stderr
    elapsed = time.time() - t0
    with h5py.File(part) as f:
        wall = float(f.attrs["wall_time"])
    assert 0.0 < wall < elapsed - 5.0, (wall, elapsed)


def test_outputs_are_not_overwritten(tmp_path, tiny_bed_deck):
    out = tmp_path / "bed.h5"
    out.write_bytes(b"precious")
    r = run("deposit", tiny_bed_deck, "-o", out, "-q")
    assert r.returncode == 2 and "--force" in r.stdout + r.stderr
    assert out.read_bytes() == b"precious"


def test_blow_up_is_stopped_with_a_message(tmp_path, tiny_bed_deck):
    out = tmp_path / "bed.h5"
    r = run("deposit", tiny_bed_deck, "-o", out, "-q", "--set", "time.dt=2e-4")
    assert r.returncode == 3, r.stdout + r.stderr
    msg = r.stdout + r.stderr
    assert "stability guard" in msg and "time.dt" in msg
    assert "Traceback" not in msg
    with h5py.File(out) as f:  # nothing non-finite reached the file
        assert np.all(np.isfinite(f["snapshots/pos"][...]))
        assert np.all(np.isfinite(f["energy/total"][...]))


def test_every_shipped_bed_deck_runs_a_few_steps(tmp_path):
    """Each bed deck in inputs/ validates and runs a few steps (stopped with --until); the
    paper-size decks with fewer grains, which is enough to run their physics."""
    from cratersim.deck import read_toml
    decks = sorted((ROOT / "inputs").glob("*bed*.toml"))
    assert len(decks) >= 3
    for d in decks:
        out = tmp_path / (d.stem + ".h5")
        p = read_toml(d)["particles"]
        fewer = []
        if p.get("count", 0) > 5000:
            fewer = ["--set", "particles.count=3000"]
        elif "fill_height" in p and read_toml(d)["box"]["size"][0] > 0.05:
            fewer = ["--set", "particles.fill_height=0.0015"]
        r = run("deposit", d, "-o", out, "-q", "--until", "2e-5", "--set", "output.checkpoint_wall=0", *fewer)
        assert r.returncode == 0, (d, r.stdout + r.stderr)
        assert Path(str(out) + ".ckpt").exists()


def test_sigterm_writes_a_checkpoint_and_restart_finishes(tmp_path, tiny_bed_deck):
    import signal
    out = tmp_path / "bed.h5"
    p = subprocess.Popen(EXE + ["deposit", str(tiny_bed_deck), "-o", str(out), "-q",
                                "--set", "time.end=5", "--set", "deposit.settle_speed=1e-9",
                                # (a fall runs to time.end unsettled; the stacked bed's relaxation
                                # ends on its own schedule, at times before the signal: a race)
                                "--set", "deposit.method=fall"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ck = Path(str(out) + ".ckpt")
    t0 = time.time()
    while time.time() - t0 < 120:  # wait until it is stepping (the output exists)
        if out.exists():
            break
        time.sleep(0.2)
    time.sleep(2.0)
    p.send_signal(signal.SIGTERM)
    stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 130, stdout + stderr
    assert "checkpoint written" in stdout + stderr
    assert ck.exists()
    r = run("restart", ck, "-q", "--until", "0.02")
    assert r.returncode == 0, r.stdout + r.stderr
