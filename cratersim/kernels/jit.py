"""The kernels' compile settings, the statuses advance returns, the parameter vectors' lengths."""
from __future__ import annotations

import hashlib
import os

import numba
from llvmlite import ir
from numba.core.extending import intrinsic


JIT = dict(cache=True, fastmath=False, error_model="numpy")
# the contact kernels may fuse multiply-adds and multiply by reciprocals (a measurable share of a step).
# They keep IEEE NaN/inf semantics (no "nnan"/"ninf"), so the stability guard still sees a
# blow-up, and no reassociation, so every sum keeps its order.  The one place where the
# one-thread and the threaded paths of the pair pass could fuse differently is guarded there;
# tests/kernels/test_threads.py checks that results stay bitwise independent of the threads.
JITF = dict(JIT, fastmath={"contract", "arcp"})


# Numba prefers TBB when libtbb is installed (Debian pulls it in with LIGGGHTS or VTK); on
# these short parallel loops its scheduling costs 30x the work (a 200-grain deposit: 57 s
# with TBB, 2 s with OpenMP, 5 s with the workqueue).  Prefer OpenMP, then the workqueue,
# unless the user chose a layer.
if "NUMBA_THREADING_LAYER" not in os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]


def _without_nrt() -> dict:
    """numba's _nrt=False, where this numba has it: no reference counting of the arrays in a
    function that allocates none: advance, the contact kernels, pair_forces and _balance (the
    counting's atomic increments and decrements cost time and compile; docs/performance.md).
    A kernel that allocates (an array copy, a parallel reduction) fails to compile with it
    ("NRT required but not enabled"), and
    so does one that calls such a kernel: these keep it (integrate's parallel max, rebuild's
    scratch arrays).  The callers hold every array for the call, so none is freed under a
    kernel without it."""
    from numba.core.cpu import CPUTargetOptions
    return {"_nrt": False} if hasattr(CPUTargetOptions, "_nrt") else {}


@intrinsic
def _cycles(typingctx):
    """The CPU's cycle counter (llvm.readcyclecounter: rdtsc on x86, 0 where a target has
    none), for the pair pass's per-block timing (bench/phases.py --blocks)."""
    def codegen(context, builder, sig, args):
        fn = builder.module.declare_intrinsic("llvm.readcyclecounter", fnty=ir.FunctionType(ir.IntType(64), []))
        return builder.call(fn, [])
    return numba.types.int64(), codegen


# status codes returned by advance
OK = 0
LIST_FULL = 1
CAND_FULL = 2
BAD_VALUE = 3
OVERLAP = 4
CROSS_FULL = 5
WALL_FULL = 6
DT_CHANGE = 7  # the adaptive time step changed dt (fp_[17]): the caller rebases time and sets it

NFP = 19  # entries of fp_ (Simulation, checkpoints)
NIP = 13  # entries of ip


# ---- the parameter vectors' slots --------------------------------------------------------------
# fp_ (float64, NFP entries) and ip (int64, NIP entries) carry the deck's values and the loop's
# counters into the kernels as arguments (module globals would be frozen into numba's cache);
# the line beside each slot says what it holds.
FP_DT = 0            # the time step
FP_G = 1             # gravity (m/s^2, along -z)
FP_SKIN = 2          # the Verlet skin now (the adaptive skin moves it)
FP_CELL = 3          # the cell size
FP_ORIGIN = 4        # 4..6: the grid's origin
FP_LX = 7            # 7..9: the box's lengths
FP_LY = 8
FP_LZ = 9
FP_MAX_OVERLAP = 10  # guard.max_overlap (a fraction of a radius)
FP_ONE_MATERIAL = 11  # the grains' one material + 1, or 0 (several)
FP_SKIN_DECK = 12    # the deck's skin, the largest the adaptive skin takes (0: fixed skin)
FP_DT_MAX = 13       # the adaptive time step (DT_*): its largest dt, safety x t_Rayleigh (0: off)
FP_P_GRAIN = 14      # its prefactors P of dt = P v^(-1/5): grain-grain,
FP_P_WALL = 15       # grain-wall
FP_P_BODY = 16       # and grain-body contacts
FP_DT_NEXT = 17      # the dt its last look chose (under MPI: this rank's target)

IP_NX = 0            # 0..2: the cell counts
IP_NY = 1
IP_NZ = 2
IP_FRICTION = 3      # the friction code (FRICTION_*): 0 off; else tangential springs and torques
IP_GRAVITY = 4       # gravity on
IP_WALLS = 5         # the enabled walls' mask bits (x-, x+, y-, y+, floor, lid: WALL_BITS), and the
                     # periodic axes' bits beside them (PERIODIC_X, PERIODIC_Y: box.periodic)
IP_FLAGS = 6         # & 1: MPI ghosts, lists rebuilt only when IP_REBUILD is set; & 2: one thread
IP_REBUILDS = 7      # list builds so far (a counter)
IP_REBUILD = 8       # build the lists at the next step
IP_NEED = 9          # the capacity a LIST_FULL / CAND_FULL / CROSS_FULL / WALL_FULL status asks for
IP_SLOW_AXIS = 10    # the cells' slowest axis (cell_axes)
IP_SINCE_BUILD = 11  # steps since the last list build (the adaptive skin's counter)
IP_SINCE_DT = 12     # steps since the adaptive time step last looked (DT_EVERY)

# the bits of ip[IP_WALLS]: the six wall planes (bit w for wall w), and the periodic sides
# (box.periodic: grains leaving one side enter the other, contacts across the seam by the nearest
# image, no wall planes on those sides); none set: every kernel takes its path without images
WALL_BITS = 63
PERIODIC_X = 64
PERIODIC_Y = 128

# the damping multipliers of a material pair, alph[a, b, k] (and alphw[a, k]: a grain and the walls)
ALPHA_NORMAL = 0     # the normal dashpot's multiplier (physics.contact.damping_alpha)
ALPHA_PAPER = 1      # the paper's linear-oscillator value (alpha_paper)
ALPHA_TANGENT = 2    # the tangential one times sqrt(k_s / k_n), as _hertz takes it
ALPHA_ROLLING = 3    # not a damping multiplier: the rolling friction coefficient mu_r of the pair
                     # (contact.rolling_friction), kept in this table, which every contact kernel takes
ALPHA_GAMMA = 4      # nor this: the pair's JKR work of adhesion gamma (contact.surface_energy, J/m^2)
NALPHA = 5           # the table's slots

# the friction code, ip[IP_FRICTION], that the contact kernels take as `fric`: no friction (no
# tangential springs, no torques), or the Coulomb limit mu times the elastic normal force
# (contact.friction_cap = "elastic", the paper) or times the total one, dashpot included
# ("normal", as LIGGGHTS and LAMMPS take it)
FRICTION_OFF = 0
FRICTION_CAP_ELASTIC = 1
FRICTION_CAP_TOTAL = 2
FRICTION_CAP = 3     # the bits of the cap (fric & FRICTION_CAP: one of the two above)
# a bit beside the cap: rolling resistance (contact.rolling_friction > 0 somewhere), the
# elastic-plastic rolling spring of contact._rolling, whose 3 more history values widen every
# history array from 3 to 6 (state.State(roll=True)); without it nothing of it is computed
FRICTION_ROLLING = 4
# a bit beside them: JKR adhesion (contact.surface_energy > 0 somewhere, contact._jkr).  Every
# history (pairs, wall slots, body candidates) has one more column, last: the contact's flag
# (nonzero while the JKR contact holds, which it does down to its break overlap, below zero), so
# the touch tests reach JKR_REACH further for a flagged contact.  Without it nothing of it is
# computed and the histories keep their width.
FRICTION_COHESION = 8
JKR_REACH = 0.02     # a flagged contact is evaluated out to a gap of JKR_REACH x (r_i + r_j) (walls: x r_i);
                     # stages/check refuses a deck whose break separation is not well inside it


# ---- the cache key ---------------------------------------------------------------------------
# numba keys a function's cache entries by its own source file, but a kernel inlines and links in
# kernels from the other files of this package (the contact law into the pair pass, say): an edit
# there would leave a stale compiled caller.  Every kernel of the package is keyed by all of its
# files instead: any change to any of them recompiles them all.

def _package_stamp(folder: str | None = None) -> str:
    """The sha256 of the package's .py files (name and bytes, by name)."""
    folder = folder or _PACKAGE
    h = hashlib.sha256()
    for name in sorted(os.listdir(folder)):
        if name.endswith(".py"):
            h.update(name.encode())
            with open(os.path.join(folder, name), "rb") as f:
                h.update(f.read())
    return h.hexdigest()


_PACKAGE = os.path.dirname(os.path.abspath(__file__))
PACKAGE_STAMP = _package_stamp()


def _in_package(py_file) -> bool:
    return os.path.dirname(os.path.abspath(py_file)) == _PACKAGE


def _package_locator(base):
    """A numba cache locator like base, for this package's files, stamped by PACKAGE_STAMP."""
    class Locator(base):
        def get_source_stamp(self):
            return PACKAGE_STAMP

        @classmethod
        def from_function(cls, py_func, py_file):
            if not _in_package(py_file):
                return None
            return super().from_function(py_func, py_file)

    Locator.__name__ = Locator.__qualname__ = "Package" + base.__name__
    return Locator


def _install_locators():
    """Put the package's locators first in numba's list (numba's internals moved: the default
    per-file key, which misses edits to inlined kernels of another file)."""
    try:
        from numba.core import caching
        bases = [caching.UserProvidedCacheLocator, caching.InTreeCacheLocator]
        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
        classes = impl._locator_classes
    except (ImportError, AttributeError):
        return
    if not any(getattr(c, "__name__", "").startswith("Package") for c in classes):
        classes[:0] = [_package_locator(b) for b in bases]


_install_locators()
