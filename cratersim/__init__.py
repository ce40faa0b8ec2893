"""cratersim: DEM simulation of impacts into granular beds (Wada, Senshu & Matsui)."""
import os as _os
import sys as _sys

__version__ = "0.1.0"

# One BLAS thread: cratersim's numpy work between kernel calls is small (energy sums, ids), and
# an OpenBLAS thread pool busy-waits after each call, taking a core from the numba threads of
# the next step (docs/performance.md).  Effective only before numpy is first imported; a
# user's own setting wins.
if "numpy" not in _sys.modules:
    for _k in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        _os.environ.setdefault(_k, "1")
