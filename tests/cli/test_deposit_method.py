"""deposit.method from the command line: the stacked bed at rest, refusals with exit 2 naming the
key, a ramp that leaves the bed moving stopped with exit 3 and no finished bed written."""
import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from test_cli import run


def test_bad_method_is_refused_naming_the_key_and_values(tmp_path, tiny_bed_deck):
    out = tmp_path / "bed.h5"
    r = run("deposit", tiny_bed_deck, "-o", out, "-q", "--set", "deposit.method=rain")
    msg = r.stdout + r.stderr
    assert r.returncode == 2, msg
    assert "deposit.method" in msg and "sequential" in msg and "fall" in msg and "Traceback" not in msg
    assert not out.exists()


def test_a_stack_above_the_lid_is_refused(tmp_path, tiny_bed_deck):
    # 200 grains of 1 mm in 12 x 12 mm stack about 1.4 cm high: a lid at 1 cm cannot hold them
    out = tmp_path / "bed.h5"
    r = run("deposit", tiny_bed_deck, "-o", out, "-q", "--set", "box.lid=true", "--set", "box.size=[0.012, 0.012, 0.01]")
    msg = r.stdout + r.stderr
    assert r.returncode == 2, msg
    assert "sequential" in msg and "lid" in msg and "Traceback" not in msg
    assert not out.exists() and not Path(str(out) + ".part").exists()


def test_the_stacked_bed_is_at_rest_and_loosely_packed(tmp_path, tiny_bed_deck):
    out = tmp_path / "bed.h5"
    r = run("deposit", tiny_bed_deck, "-o", out, "-q")
    assert r.returncode == 0, r.stdout + r.stderr
    with h5py.File(out) as f:
        b = f["bed"].attrs
        assert b["method"] == "sequential" and bool(b["settled"])
        assert b["placement_unrested"] == 0
        vel = f["state/vel"][...]
        pos = f["state/pos"][...]
        rad = f["state/rad"][...]
        assert np.max(np.linalg.norm(vel, axis=1)) < 0.02  # the deck's settle_speed
        # the surface roughness is that of a single layer of grains, not of a loose heap
        assert 0 < b["roughness"] < 2 * rad.max()
        # porosity over the whole bed: grain volume against the box up to the surface height
        vol = np.sum(4 / 3 * math.pi * rad ** 3)
        bulk = 1 - vol / (0.012 * 0.012 * b["surface_height"])
        assert abs(bulk - b["bulk_porosity"]) < 1e-12
        assert 0.38 < b["bulk_porosity"] < 0.55  # a small box: the walls loosen it
    # overlaps after the relaxation are the small Hertz overlaps of the bed's own weight
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    s = rad[:, None] + rad[None]
    np.fill_diagonal(d, np.inf)
    assert np.min(d - s) > -1e-3 * rad.max()


def test_a_ramp_that_leaves_the_bed_moving_stops_with_exit_3(tmp_path, tiny_bed_deck, monkeypatch):
    """The fall settles (at its first check), the bed is still moving after the ramp and the final
    relaxation: StabilityError (exit status 3), the output left an unfinished deposit, the state kept."""
    from cratersim.deck import load_deck_any
    from cratersim.errors import StabilityError
    from cratersim.stages import deposit as dep
    calls = []

    def settled(sim, deck):
        calls.append(sim.time)
        return len(calls) == 1  # the fall's first check passes; the bed never settles again

    monkeypatch.setattr(dep, "_settled", settled)
    deck, text = load_deck_any(tiny_bed_deck, ["deposit.method=fall", "deposit.final_settle_time=0.002",
                                               "deposit.ramp_stage_time=0.001", "deposit.check_interval=0.001"])
    out = tmp_path / "bed.h5"

    class Quiet:
        def __getattr__(self, name):
            return lambda *a, **k: None

    with pytest.raises(StabilityError) as exc:
        dep.run_deposit(deck, text, out, Quiet())
    assert StabilityError.exit_code == 3
    msg = str(exc.value)
    assert "still moves" in msg and "deposit.final_settle_time" in msg
    # the output stays an unfinished deposit, which an impact refuses; the state is in the checkpoint
    with h5py.File(out) as f:
        assert "bed" not in f and "state" not in f and not f.attrs.get("complete", False)
    from cratersim.errors import DeckError
    from cratersim.stages.impact import _bed_info
    with pytest.raises(DeckError, match="no final state"):
        _bed_info(out)
    assert Path(str(out) + ".ckpt").exists()
    assert len(calls) > 2  # checked during the final relaxation, not only at its end
