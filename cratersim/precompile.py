"""Cold start on two cores: with an empty kernel cache, a helper process compiles the wall and
integrator kernels and the list rebuild while this process compiles the pair kernels (cross
pairs, pair pass), the body kernel and the energy kernel, then the time loop is compiled from the cached
parts.  Numba compiles on one core; this cuts the wait of the first run after an install or a
change of the kernels.  `python bench/startup.py` measures it (cold and warm, in fresh
processes); 2026-12-17, on a host at about half its idle speed, this split and the lighter
wall and body kernels against the code before them, alternating: 38.7 s against 47.2 s to the
first step of the 25k bed (serial: about 50 s).

Nothing here changes results: the helper only fills the cache (NUMBA_CACHE_DIR or the
package's __pycache__) with the same compiled code a serial compile would produce.  It is
skipped when the cache is warm, under an MPI launcher, on one core, with NUMBA_DISABLE_JIT, or
with CRATERSIM_PRECOMPILE=0; any failure of the helper just means a serial compile.
"""
from __future__ import annotations

import inspect
import os
import pickle
import subprocess
import sys

# scalar arguments of the kernels compiled here, by parameter name
_SCALARS = {"mode": "int64", "dt": "float64", "tangent": "boolean", "walls": "boolean", "g": "float64",
            "ghosts": "boolean", "direct": "boolean", "one": "int64"}
# compiled by the helper, in this order; this process compiles MAIN_KERNELS meanwhile, then the
# time loop (advance), which links them all.  The split keeps the kernels that share parts in
# one process (cross_forces and pair_forces share the batch kernels: split across the two, both
# compiled them, 10 s of a 26 s share) and the two about even (2026-12-17, serial compile
# times: helper 16.4 s, this process 16.9 s, then advance 5.3 s)
HELPER_KERNELS = ("wall_forces", "_max_of", "_kick_bodies", "rebuild")
MAIN_KERNELS = ("cross_forces", "pair_forces", "body_forces", "integrate", "elastic_energy")


def _signature(fn, arrays: dict):
    import numba
    out = []
    for name in inspect.signature(fn.py_func).parameters:
        if name in arrays:
            out.append(numba.typeof(arrays[name]))
        else:
            out.append(getattr(numba.types, _SCALARS[name]))
    return tuple(out)


def _compile(names, arrays):
    from . import kernels as K
    arrays = dict(arrays, a=arrays["disp2"])  # _max_of(a) runs on the displacements
    for name in names:
        fn = getattr(K, name)
        fn.compile(_signature(fn, arrays))


def _arrays(args) -> dict:
    """advance's array arguments by name (kernel_args gives them in advance's order)."""
    from . import kernels as K
    names = list(inspect.signature(K.advance.py_func).parameters)[2:]
    return dict(zip(names, args))


def _cold() -> bool:
    from . import kernels as K
    try:
        return len(K.advance._cache._cache_file._load_index()) == 0
    except Exception:  # numba internals moved: no warm start, a serial compile
        return False


def warm_start(args) -> bool:
    """Compile in two processes when the cache is cold.  Returns True when it ran."""
    if os.environ.get("CRATERSIM_PRECOMPILE", "1") == "0" or (os.cpu_count() or 1) < 2:
        return False
    from numba.core import config
    if config.DISABLE_JIT:
        return False
    from .parallel.comm import launched_size
    if launched_size() > 1 or not _cold():
        return False
    import numpy as np
    arrays = _arrays(args)
    tiny = {k: np.zeros((1,) * v.ndim, v.dtype) for k, v in arrays.items()}
    # the helper imports this very copy of cratersim (a checkout on sys.path, not another install)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([root] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    try:
        helper = subprocess.Popen([sys.executable, "-c", "from cratersim.precompile import _child; _child()"],
                                  stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                  env=env)
        helper.stdin.write(pickle.dumps(tiny))
        helper.stdin.close()
    except OSError:
        return False
    try:
        _compile(MAIN_KERNELS, arrays)
    finally:
        try:
            helper.wait(timeout=600)
        except subprocess.TimeoutExpired:
            helper.kill()
    return True


def _child():
    tiny = pickle.loads(sys.stdin.buffer.read())
    _compile(HELPER_KERNELS, tiny)


if __name__ == "__main__":
    _child()
