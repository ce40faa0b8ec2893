"""Fixtures of the physics tests; the scene builders live in physics_scenes.py."""
import os
import sys

os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(__file__), "..", "..", ".numba_cache"))
sys.path.insert(0, os.path.dirname(__file__))

import pytest


@pytest.fixture(autouse=True)
def _one_thread():
    """Run on one numba thread unless a test asks otherwise, and restore the count after.

    The results do not depend on the thread count (test_threads.py checks that bitwise);
    one thread keeps these small scenes fast on a shared, busy machine, where the
    parallel regions' barriers would otherwise wait for descheduled threads.
    """
    import numba
    k = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(k)
