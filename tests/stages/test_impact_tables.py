"""The way into an impact builds the material tables once: plan_impact builds them, the bed's
state is read without them (io.files.read_state) and the impact's Simulation takes plan_impact's."""
import subprocess
import sys

import pytest

from helpers.decks import TINY_BED

IMPACT = """
[impact]
bed = "bed.h5"
[projectile]
radius = 1.5e-3
material = "projectile"
velocity = 5.0
[time]
end = 0.01
[output]
interval = 0.005
"""


@pytest.mark.slow  # a deposit first: minutes on a busy 2-core host
def test_the_tables_are_built_once_on_the_way_into_an_impact(tmp_path, monkeypatch):
    import cratersim.physics.tables as tables_mod
    from cratersim import scene, solver
    from cratersim.console import Console
    from cratersim.deck import load_deck_any
    from cratersim.stages import impact
    (tmp_path / "bed.toml").write_text(TINY_BED)
    (tmp_path / "impact.toml").write_text(IMPACT)
    r = subprocess.run([sys.executable, "-m", "cratersim.cli", "deposit", "bed.toml", "-o", "bed.h5", "-q"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    calls = []
    real = tables_mod.build_tables

    def counted(*a, **k):
        calls.append(1)
        return real(*a, **k)
    for mod in (tables_mod, impact, scene, solver):
        monkeypatch.setattr(mod, "build_tables", counted)
    deck, text = load_deck_any(tmp_path / "impact.toml")
    dt = impact.plan_impact(deck)["limits"].dt
    calls.clear()
    impact.run_impact(deck, text, tmp_path / "run.h5", Console(quiet=True), until=3 * dt)
    assert len(calls) == 1
