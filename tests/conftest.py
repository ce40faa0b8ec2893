import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))

from _decks import TINY_BED  # noqa: E402


@pytest.fixture
def tiny_bed_deck(tmp_path):
    p = tmp_path / "bed.toml"
    p.write_text(TINY_BED)
    return p
