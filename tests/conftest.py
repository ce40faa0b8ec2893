import os
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
# the tests' runs record their rates in a file of their own, never in the user's cache
# (cratersim.rates), and `check` in a test never reads the user's recorded runs
os.environ.setdefault("CRATERSIM_RATES", str(Path(tempfile.mkdtemp(prefix="cratersim-test-rates-")) / "rates.json"))

from _decks import TINY_BED  # noqa: E402


@pytest.fixture
def tiny_bed_deck(tmp_path):
    p = tmp_path / "bed.toml"
    p.write_text(TINY_BED)
    return p
