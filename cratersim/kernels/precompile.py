"""How the time loop is compiled and called, and the cold start on two cores.

kernels.advance takes the big kernels (kernels.REGISTRY, in the order of kernels.BY_POINTER) as function pointers: bound_advance
compiles them and advance (or loads them from the cache) and calls advance with their addresses.
Linked in instead, numba optimises and generates every kernel's code again inside advance.

With an empty kernel cache, a helper process compiles advance (it needs only the kernels'
types), the wall contacts and the list rebuild (and its parallel kernels) while this process
compiles the pair pass (and its cross pairs), the body, energy and integrator kernels.  Numba
compiles on one core; this cuts the wait of the first run
after an install or a change of the kernels.  `python bench/startup.py` measures it (cold and
warm, in fresh processes; the measurements: docs/performance.md).

Nothing here changes results: the helper only fills the cache (NUMBA_CACHE_DIR or the
package's __pycache__) with the same compiled code a serial compile would produce.  It is
skipped when the cache is warm, under an MPI launcher, on one core, with NUMBA_DISABLE_JIT, or
with CRATERSIM_PRECOMPILE=0; any failure of the helper just means a serial compile.
"""
from __future__ import annotations

import contextlib
import inspect
import os
import pickle
import subprocess
import sys
import time
import warnings

# scalar arguments of the kernels compiled here, by parameter name
_SCALARS = {"mode": "int64", "dt": "float64", "fric": "int64", "walls": "boolean", "g": "float64",
            "ghosts": "boolean", "direct": "boolean", "one": "int64", "s0": "int32", "s1": "int32", "lo": "int64",
            "hi": "int64", "mask": "int64", "Lx": "float64", "Ly": "float64", "Lz": "float64", "fill": "boolean",
            "n": "int64"}
# a row block's batch buffers (pair_forces passes its block's G = batg[blk], ...)
_BLOCK = {"G": "batg", "O": "bato", "E": "bent", "R": "bsum"}
# parameters of the list build's kernels typed as one of advance's arrays: (kernel, parameter)
# -> that array, or the list build's own arrays (numba type names)
_AS = {("scan_pairs", "out"): "nj", ("_copy_rows", "scr"): "trk", ("_permute_vec", "a"): "pos",
       ("_permute_sca", "a"): "rad", ("_permute_int", "a"): "mat"}
_LOCAL = {"over": ("int64", 1), "old_start": ("int64", 1), "old_j": ("int32", 1), "old_hist": ("float64", 2)}
# compiled by the helper, in this order; this process compiles MAIN_KERNELS meanwhile.  advance
# takes the big kernels as function pointers, so it compiles without them, first, and so do the
# pair pass (a row block's work, _pair_block, and its cross-pair and wall kernels, _cross_eval and
# _wall_slots, are pointers too: linked in, their code is generated again in pair_forces' compile)
# and the list build (its parallel kernels, scan_pairs ... _transfer_history, likewise); the split
# keeps the kernels that share parts in one process (_cross_eval and _pair_block the batch
# kernels, body_forces and elastic_energy parts of the contact model) and the two about even.
# bench/startup.py prints each kernel's time in the two processes (from CRATERSIM_PRECOMPILE_LOG);
# the measured splits: docs/performance.md.
HELPER_KERNELS = ("advance", "_kick_bodies", "_wall_slots", "scan_pairs", "_permute_vec", "_permute_sca",
                  "_permute_int", "rebuild", "_closing")
MAIN_KERNELS = ("_cross_eval", "_pair_block", "pair_forces", "body_forces", "elastic_energy", "integrate", "_copy_rows",
                "_transfer_history", "_max_of")


def _signature(fn, arrays: dict):
    """fn's argument types for advance's arrays (by parameter name): scalars from _SCALARS, a
    block's batch buffers (G, O, E: one block's of batg, bato, bent), a kernel of BY_POINTER
    (a parameter named after it with a trailing _) as its function pointer type."""
    import numba
    from .. import kernels as K
    out = []
    for name in inspect.signature(fn.py_func).parameters:
        if (fn.__name__, name) in _AS:
            out.append(numba.typeof(arrays[_AS[fn.__name__, name]]))
        elif name in _LOCAL:
            out.append(numba.types.Array(getattr(numba.types, _LOCAL[name][0]), _LOCAL[name][1], "C"))
        elif name in arrays:
            out.append(numba.typeof(arrays[name]))
        elif name in _BLOCK:
            out.append(numba.typeof(arrays[_BLOCK[name]][0]))
        elif name.endswith("_") and name[:-1] in K.BY_POINTER:
            out.append(_pointer_type(name[:-1], arrays))
        else:
            out.append(getattr(numba.types, _SCALARS[name]))
    return tuple(out)


def _pointer_type(name: str, arrays: dict):
    """kernels.<name>'s first-class function type (its return type from POINTER_RETURNS: no
    compile needed)."""
    from numba import types
    from .. import kernels as K
    return types.FunctionType(getattr(types, K.POINTER_RETURNS[name])(*_signature(K.REGISTRY[name], arrays)))


@contextlib.contextmanager
def _quiet():
    """Compile without numba's notice that first-class function types are experimental (every
    kernel taking pointers would print it, on every MPI rank, with a cold cache); numba's other
    warnings pass."""
    with warnings.catch_warnings():
        try:
            from numba.core.errors import NumbaExperimentalFeatureWarning
            warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)
        except ImportError:  # numba moved it: the notice shows
            pass
        yield


def _compile(names, arrays, role="main"):
    """Compile kernels.<name> for each of names.  CRATERSIM_PRECOMPILE_LOG=<file>: each
    compile's seconds and when it ended (time.time()) are appended to the file, a line each
    (role, kernel, seconds, end), for the balance of the two processes."""
    from .. import kernels as K
    log = os.environ.get("CRATERSIM_PRECOMPILE_LOG")
    for name in names:
        fn = getattr(K, name)
        t0 = time.perf_counter()
        with _quiet():
            fn.compile(_advance_signature(arrays) if name == "advance" else _signature(fn, arrays))
        if log:
            with open(log, "a") as f:
                f.write(f"{role} {name} {time.perf_counter() - t0:.2f} {time.time():.2f}\n")


def _array_names() -> list:
    """advance's array parameters (after nsteps, resume and the kernels), in its order."""
    from .. import kernels as K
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
    advance; the cold start this saves: docs/performance.md)."""
    import numba
    from numba import types
    from .. import kernels as K
    ftys = tuple(_pointer_type(name, arrays) for name in K.BY_POINTER)
    return (types.int64, types.int64, *ftys, *(numba.typeof(arrays[name]) for name in _array_names()))


# advance's compiled entry, with the kernels' pointers to pass it, by the arrays' types
_ENTRIES: dict = {}


def _key(args) -> tuple:
    return tuple((a.dtype.num, a.ndim, a.flags.c_contiguous, a.flags.writeable) for a in args)


class _Pointer:
    """A compiled kernel's address, for a first-class function argument (numba's wrapper address
    protocol: unboxing a dispatcher instead looks its compiled version up on every call, several
    times slower, and the MPI engine calls advance once a step; the call costs measured:
    docs/performance.md)."""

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
    from .. import kernels as K
    arrays = _arrays(args)
    sig = _advance_signature(arrays)
    ptrs = tuple(_pointer(name, fty, arrays) for name, fty in zip(K.BY_POINTER, sig[2:]))
    with _quiet():
        K.advance.compile(sig)
    return K.advance.overloads[sig].entry_point, ptrs


def _pointer(name: str, fty, arrays: dict):
    """kernels.<name> compiled (or loaded) for the arrays, as the argument for its pointer type fty."""
    from numba import types
    from .. import kernels as K
    fn = K.REGISTRY[name]
    ksig = _signature(fn, arrays)
    with _quiet():
        fn.compile(ksig)
    got = fn.overloads[ksig].signature.return_type
    if got != fty.signature.return_type:  # a kernel changed: its pointer type would not match
        raise RuntimeError(f"kernels.{name} returns {got}; kernels.POINTER_RETURNS says {K.POINTER_RETURNS[name]}")
    assert isinstance(fty, types.FunctionType)
    return _Pointer(fn, fty).arg()


_PYTHON: dict = {}


def python_kernel(name: str):
    """kernels.<name>, callable from Python.  The kernels that only advance and the pair pass call
    (by pointer: pair_forces, integrate, body_forces, rebuild and the others compiled with
    no_cpython_wrapper) have no Python wrapper, which for ~50 array arguments is the largest
    function in their code (pair_forces' share and compile: docs/performance.md); for those
    this is a copy with one (bench/phases.py,
    bound_kernel: the MPI engine's list build calls rebuild through it), compiled on first use
    and cached under a name of its own (<kernel>_py: numba's cache index is keyed by the
    function's name and signature, not by its options, so the copy must not share the kernel's
    entries).  A kernel with a wrapper is returned as it is."""
    import types as pytypes
    from numba import njit
    from .. import kernels as K
    fn = getattr(K, name)
    if not getattr(fn, "targetoptions", {}).get("no_cpython_wrapper"):  # (NUMBA_DISABLE_JIT: a Python function)
        return fn
    if name not in _PYTHON:
        opts = {k: v for k, v in fn.targetoptions.items() if k not in ("no_cpython_wrapper", "nopython")}
        f = fn.py_func
        copy = pytypes.FunctionType(f.__code__, f.__globals__, f.__name__ + "_py", f.__defaults__, f.__closure__)
        copy.__qualname__ = f.__qualname__ + "_py"
        copy.__module__ = f.__module__
        copy.__doc__ = f.__doc__
        _PYTHON[name] = njit(cache=True, **opts)(copy)
    return _PYTHON[name]


def bound_kernel(name: str, args):
    """kernels.<name> (pair_forces, say) compiled for advance's arrays args (kernel_args' order),
    its kernel parameters (those named after a kernel of BY_POINTER, first in its list) bound
    to their pointers: a function of its other arguments, the arrays passed at each call (the
    MPI engine's list build, benchmarks)."""
    from numba import types
    from numba.core import config
    from .. import kernels as K
    fn = getattr(K, name)
    params = list(inspect.signature(fn.py_func).parameters)
    kern = [p for p in params if p.endswith("_") and p[:-1] in K.BY_POINTER]
    assert params[:len(kern)] == kern, f"kernels.{name}: its kernel parameters come first"
    if config.DISABLE_JIT:
        ptrs = tuple(K.REGISTRY[p[:-1]] for p in kern)
        return lambda *rest: fn(*ptrs, *rest)
    arrays = _arrays(args)
    sig = _signature(fn, arrays)
    ptrs = tuple(_pointer(p[:-1], fty, arrays) for p, fty in zip(kern, sig))
    assert all(isinstance(f, types.FunctionType) for f in sig[:len(kern)])
    fn = python_kernel(name)
    with _quiet():
        fn.compile(sig)
    entry = fn.overloads[sig].entry_point
    return lambda *rest: entry(*ptrs, *rest)


def bound_advance(args):
    """A function (nsteps, resume) -> (steps done, status) that runs kernels.advance on the
    arrays args (kernel_args' order), with the kernels of kernels.BY_POINTER as pointers."""
    from numba.core import config
    from .. import kernels as K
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
    from .. import kernels as K
    try:
        return len(K.advance._cache._cache_file._load_index()) == 0
    except Exception:  # numba internals moved: no warm start, a serial compile
        return False


def _launched_size() -> int:
    """The rank count an MPI launcher announced in the environment (1 if none), as
    parallel.comm.launched_size reads it (the kernels import nothing of cratersim)."""
    for k in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE"):
        v = os.environ.get(k)
        if v and v.isdigit():
            return int(v)
    return 1


def warm_start(args) -> bool:
    """Compile in two processes when the cache is cold.  Returns True when it ran."""
    if os.environ.get("CRATERSIM_PRECOMPILE", "1") == "0" or (os.cpu_count() or 1) < 2:
        return False
    from numba.core import config
    if config.DISABLE_JIT:
        return False
    if _launched_size() > 1 or not _cold():
        return False
    import numpy as np
    arrays = _arrays(args)
    tiny = {k: np.zeros((1,) * v.ndim, v.dtype) for k, v in arrays.items()}
    # the helper imports this very copy of cratersim (a checkout on sys.path, not another install)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([root] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    try:
        helper = subprocess.Popen([sys.executable, "-c", "from cratersim.kernels.precompile import _child; _child()"],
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
    _compile(HELPER_KERNELS, tiny, "helper")


if __name__ == "__main__":
    _child()
