"""Fixtures of the physics tests; the scene builders live in physics_scenes.py."""
import os
import sys

os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(__file__), "..", "..", ".numba_cache"))
sys.path.insert(0, os.path.dirname(__file__))

import pytest


@pytest.fixture(autouse=True)
def _thread_count_restored():
    """Tests that change numba's thread count leave it as they found it."""
    import numba
    k = numba.get_num_threads()
    yield
    numba.set_num_threads(k)
