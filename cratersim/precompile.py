"""How the time loop is compiled and called, and the cold start on two cores.

kernels.advance takes the big kernels (kernels.BY_POINTER) as function pointers: bound_advance
compiles them and advance (or loads them from the cache) and calls advance with their addresses.
Linked in instead, numba optimises and generates every kernel's code again inside advance.

With an empty kernel cache, a helper process compiles advance (it needs only the kernels'
types) and the list rebuild while this process compiles the pair pass (with the cross pairs
and the walls), the body, energy and integrator kernels.  Numba compiles on one core; this cuts the wait of the first run
after an install or a change of the kernels.  `python bench/startup.py` measures it (cold and
warm, in fresh processes): 2026-12-17, late evening, 19.4 s to the end of the first step of
the 25k bed against 29.8 s for the code of the stop before (serial: about 38 s).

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
# compiled by the helper, in this order; this process compiles MAIN_KERNELS meanwhile.  advance
# takes the big kernels as function pointers, so it compiles without them, first; the split
# keeps the kernels that share parts in one process (pair_forces links the batch kernels, and
# body_forces and elastic_energy parts of the contact model) and the two about even
# (2026-12-18, night, a loaded host, each kernel timed in the two processes with the integrator
# in the helper: advance 4.7 s, _max_of and _kick_bodies 1.1, integrate 4.2, rebuild 17.6;
# here, after 1.9 s of imports and set-up, pair 15.3 (with the cross pairs and walls in it),
# bodies 2.4, energy 1.8: the helper ended 6.6 s after this process, so the integrator moved)
HELPER_KERNELS = ("advance", "_max_of", "_kick_bodies", "rebuild")
MAIN_KERNELS = ("pair_forces", "body_forces", "elastic_energy", "integrate")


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
    for name in names:
        fn = getattr(K, name)
        fn.compile(_advance_signature(arrays) if name == "advance" else _signature(fn, arrays))


def _array_names() -> list:
    """advance's array parameters (after nsteps, resume and the kernels), in its order."""
    from . import kernels as K
    return list(inspect.signature(K.advance.py_func).parameters)[2 + len(K.BY_POINTER):]


def _arrays(args) -> dict:
    """advance's array arguments by name (kernel_args gives them in advance's order), and `a`,
    the displacements that _max_of(a) runs on."""
    arrays = dict(zip(_array_names(), args))
    return dict(arrays, a=arrays["disp2"])


def _advance_signature(arrays: dict) -> tuple:
    """advance's argument types, kernels.BY_POINTER typed as function pointers (numba first-class
    function types), built from the arrays' types and kernels.POINTER_RETURNS alone: advance
    compiles without those kernels, they are compiled apart (in either process), and its own
    compile leaves their code alone (linked in, numba optimises and generates it again inside
    advance: the cold start went from 24.0 to 21.0 s with this, 2026-12-17)."""
    import numba
    from numba import types
    from . import kernels as K
    ftys = tuple(types.FunctionType(getattr(types, K.POINTER_RETURNS[name])(*_signature(getattr(K, name), arrays)))
                 for name in K.BY_POINTER)
    return (types.int64, types.int64, *ftys, *(numba.typeof(arrays[name]) for name in _array_names()))


# advance's compiled entry, with the kernels' pointers to pass it, by the arrays' types
_ENTRIES: dict = {}


def _key(args) -> tuple:
    return tuple((a.dtype.num, a.ndim, a.flags.c_contiguous, a.flags.writeable) for a in args)


class _Pointer:
    """A compiled kernel's address, for a first-class function argument (numba's wrapper address
    protocol: unboxing a dispatcher instead looks its compiled version up on every call, 40 us
    each, against 4 us here: the MPI engine calls advance once a step)."""

    def __init__(self, fn, fty):
        self.fn = fn  # keeps the compiled code alive
        try:
            from numba.experimental.function_type import _get_wrapper_address
            self.addr = int(_get_wrapper_address(fn, fty.signature))
        except Exception:  # numba internals moved: numba's own (slower) unboxing of the dispatcher
            self.addr = None

    def arg(self):
        return self if self.addr is not None else self.fn

    def __wrapper_address__(self):
        return self.addr


def _entry(args):
    """advance and the kernels it takes, compiled (or loaded from the cache)."""
    from numba import types
    from . import kernels as K
    arrays = _arrays(args)
    sig = _advance_signature(arrays)
    ptrs = []
    for name, fty in zip(K.BY_POINTER, sig[2:]):
        fn = getattr(K, name)
        ksig = _signature(fn, arrays)
        fn.compile(ksig)
        got = fn.overloads[ksig].signature.return_type
        if got != fty.signature.return_type:  # a kernel changed: its pointer type would not match
            raise RuntimeError(f"kernels.{name} returns {got}; kernels.POINTER_RETURNS says "
                               f"{K.POINTER_RETURNS[name]}")
        assert isinstance(fty, types.FunctionType)
        ptrs.append(_Pointer(fn, fty).arg())
    K.advance.compile(sig)
    return K.advance.overloads[sig].entry_point, tuple(ptrs)


def bound_advance(args):
    """A function (nsteps, resume) -> (steps done, status) that runs kernels.advance on the
    arrays args (kernel_args' order), with the kernels of kernels.BY_POINTER as pointers."""
    from numba.core import config
    from . import kernels as K
    if config.DISABLE_JIT:
        kern = K.pointer_kernels()
        return lambda nsteps, resume: K.advance(nsteps, resume, *kern, *args)
    key = _key(args)
    ent = _ENTRIES.get(key)
    if ent is None:
        ent = _ENTRIES[key] = _entry(args)
    entry, ptrs = ent
    rest = ptrs + tuple(args)
    return lambda nsteps, resume: entry(nsteps, resume, *rest)


def run_advance(nsteps: int, resume: int, args) -> tuple:
    """kernels.advance(nsteps, resume, <kernels>, *args): see bound_advance."""
    return bound_advance(args)(nsteps, resume)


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
