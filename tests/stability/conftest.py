"""Fixtures of the stability tests: import paths and one numba thread."""
import os
import sys

HERE = os.path.dirname(__file__)
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(HERE, "..", "..", ".numba_cache"))
sys.path.insert(0, os.path.join(HERE, ".."))             # _decks
sys.path.insert(0, os.path.join(HERE, "..", "physics"))  # physics_scenes

import pytest


@pytest.fixture(autouse=True)
def _one_thread():
    """One numba thread (results do not depend on it; small scenes on a busy machine are
    far faster without the parallel regions' barriers), restored after the test."""
    import numba
    k = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(k)
