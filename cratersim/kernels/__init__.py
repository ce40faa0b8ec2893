"""Numba kernels: cell binning + Verlet lists, the one pair loop, walls, large bodies, integration.

The whole time loop runs in compiled code (`advance`): no Python per step.  Every parallel
loop writes only to slots it owns (its particle, its pair), and every float sum whose order
could depend on the thread count is done serially, so results are bitwise independent of
the number of threads.

Conventions
-----------
* Particles are kept sorted by cell at every list rebuild (spatial sorting); `pid` follows.
* Half Verlet list in CSR form: row i holds j > i with |x_j - x_i| < r_i + r_j + skin.
  With one thread the rows run in order and j's reaction goes straight into j's column sum.
  With more, the rows are cut into nblocks(n, threads) blocks of consecutive rows (their count
  fixed when the state is made, their boundaries moved toward equal block times every
  BALANCE_STEPS steps: _balance; results depend on neither) run in parallel, each in order; a pair
  whose j lies in a later block ("cross" pair) is evaluated by both blocks, from the same
  inputs with the same code: by j's block first, into its slot of xc (the slots of column j are trs[j]..trs[j+1], in
  row order; xk/xr give each slot's pair and row), for j's column sum and the new history, and
  by i's block in its walk, for i's row sum; so every sum adds the same terms in the same
  order as with one thread (pair_forces).  Only the cross pairs (~1 % at 25k grains in 2
  blocks: the blocks are slabs across the cells' slowest axis, chosen where the cuts are
  smallest, slowest_axis) are stored: no per-pair force array.
  The touching pairs are evaluated in batches from gathered buffers (_lanes, _batch, _flush),
  summed in the order the rows list them.
* Pair history hist[k] = tangential displacement of j relative to i at the contact,
  integrated over the contact (docs/model.md sec. 2); carried across rebuilds and re-sorting by
  matching the pair through the sort permutation (the pair key is the two particle ids).
  With rolling resistance (the FRICTION_ROLLING bit of the friction code) every history (pairs,
  walls, bodies) has 3 more columns, the rolling spring's rotation (contact._rolling); with JKR
  adhesion (FRICTION_COHESION) one more, last: the contact's flag (contact._jkr), nonzero while
  it holds, also at a negative overlap down to its break.
* Walls: up to 6 axis planes (x-,x+,y-,y+,z-,z+), history per particle and wall.
* Periodic sides (box.periodic, the PERIODIC_X / PERIODIC_Y bits of ip[IP_WALLS], whose wall planes
  are then off): the drift wraps grains into the box, the cells of those axes tile the period
  and the list's stencil wraps across it, and every distance (pairs, walls' neighbours, bodies,
  energies) is the nearest image's (periodic.py).  With no periodic axis no image is taken.
* Large bodies (the projectile) are not binned; each keeps a candidate list of grains.

The parameter arrays: `ip` (int) and `fp_` (float), whose slots jit.py names (IP_*, FP_*, with
a line each); ip[IP_FRICTION] is the friction code (FRICTION_*: off, or the Coulomb limit on the
elastic or the total normal force, and the FRICTION_ROLLING bit beside it).  The batch buffers' fields are named in pairs.py (G_*, O_*).
"""
from __future__ import annotations

from .jit import (JIT, JITF, _without_nrt, _cycles, OK, LIST_FULL, CAND_FULL, BAD_VALUE, OVERLAP,
    CROSS_FULL, WALL_FULL, DT_CHANGE, NFP, NIP, FP_DT, FP_G, FP_SKIN, FP_CELL, FP_ORIGIN, FP_LX, FP_LY,
    FP_LZ, FP_MAX_OVERLAP, FP_ONE_MATERIAL, FP_SKIN_DECK, FP_DT_MAX, FP_P_GRAIN, FP_P_WALL, FP_P_BODY,
    FP_DT_NEXT, IP_NX, IP_NY, IP_NZ, IP_FRICTION, IP_GRAVITY, IP_WALLS, IP_FLAGS, IP_REBUILDS, IP_REBUILD,
    IP_NEED, IP_SLOW_AXIS, IP_SINCE_BUILD, IP_SINCE_DT, WALL_BITS, PERIODIC_X, PERIODIC_Y, ALPHA_NORMAL, ALPHA_PAPER,
    ALPHA_TANGENT, ALPHA_ROLLING, ALPHA_GAMMA, NALPHA, FRICTION_OFF, FRICTION_CAP_ELASTIC, FRICTION_CAP_TOTAL,
    FRICTION_CAP, FRICTION_ROLLING, FRICTION_COHESION, JKR_REACH, PACKAGE_STAMP)  # noqa: F401
from .contact import (_hertz, _rolling, _contact_py, _contact_inline, _contact, _jkr_radius, _jkr, _jkr_energy,
    _jkr_contact_py, _jkr_contact_inline, _jkr_contact)  # noqa: F401
from .blocks import (nblocks, BALANCE_STEPS, BALANCE_TOL, _block_rows, _cross_slots, _balance)  # noqa: F401
from .cells import (CUT_SWITCH, cell_axes, _slab, _cell_of, slowest_axis, bin_particles, search_chunks,
    scan_pairs, _copy_rows, _permute_vec, _permute_sca, _permute_int, _transfer_history, _near_wall,
    rebuild, SKIN_LONG, SKIN_SHORT, SKIN_STEP, SKIN_MIN)  # noqa: F401
from .pairs import (BATCH, BST, NGF, NOF, NOF_BASE, NOF_ROLL, _gather, _put_lane, _peek_history, _take_history,
    _one_material, _lanes, _batch, _batch_jkr, _xflush, _cross_eval, _flush, _pair_block, pair_forces)  # noqa: F401
from .walls import (_wall_slots)  # noqa: F401
from .periodic import (_image, _image_any, _wrap)  # noqa: F401
from .bodies import (body_forces, _kick_bodies)  # noqa: F401
from .integrator import (KICK_DRIFT, KICK_KICK_DRIFT, KICK, integrate, _max_of, DT_EVERY, DT_GROW, DT_HYST,
    DT_VFLOOR, dt_rule, _closing)  # noqa: F401
from .loop import (REGISTRY, BY_POINTER, POINTER_RETURNS, pointer_kernels, advance)  # noqa: F401
from .diagnostics import (_finite_rows, first_nonfinite, elastic_energy, contacts_per_grain, voxel_fill)  # noqa: F401
