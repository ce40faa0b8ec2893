"""The small decks have one source: cratersim/decks (what `cratersim demo` and an installed
package use); inputs/bed_small.toml and inputs/impact_small.toml, the README's decks, are the
same files (links in the repository)."""
from importlib import resources
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["bed_small.toml", "impact_small.toml"])
def test_inputs_are_the_package_decks(name):
    shipped = resources.files("cratersim") / "decks" / name
    assert shipped.is_file()
    assert (ROOT / "inputs" / name).read_bytes() == shipped.read_bytes()
    assert (ROOT / "inputs" / name).resolve() == (ROOT / "cratersim" / "decks" / name).resolve()
