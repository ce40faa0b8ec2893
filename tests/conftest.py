"""The one conftest: the kernel cache and the rates file of the tests, and one numba thread
for the in-process scenes.  Shared code: tests/helpers (tests/ is on sys.path, as the folder of
this rootdir conftest)."""
import os
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
# the tests' runs record their rates in a file of their own, never in the user's cache
# (cratersim.rates), and `check` in a test never reads the user's recorded runs
os.environ.setdefault("CRATERSIM_RATES", str(Path(tempfile.mkdtemp(prefix="cratersim-test-rates-")) / "rates.json"))

from helpers.decks import TINY_BED  # noqa: E402


@pytest.fixture
def tiny_bed_deck(tmp_path):
    p = tmp_path / "bed.toml"
    p.write_text(TINY_BED)
    return p


#: folders whose tests run small scenes in this process: one numba thread unless a test asks
#: otherwise.  Results do not depend on the thread count (tests/kernels/test_threads.py checks
#: that bitwise); on a shared, busy machine the parallel regions' barriers would wait for
#: descheduled threads.
ONE_THREAD = {"physics", "kernels", "io", "state", "scene", "stability"}


@pytest.fixture(autouse=True)
def _one_thread(request):
    """One numba thread for the tests of ONE_THREAD's folders, the count restored after."""
    if request.path.parent.name not in ONE_THREAD:
        yield
        return
    import numba
    k = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(k)
