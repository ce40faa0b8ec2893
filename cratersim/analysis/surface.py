"""Surface of a granular bed: column height map and its azimuthal average (numpy only).

Definitions
-----------
Height map.  The footprint ``box_xy = (x0, x1, y0, y1)`` is cut into square columns of side
``cell``: column ``(i, j)`` holds the grains whose *centre* satisfies
``x0 + i*cell <= x < x0 + (i+1)*cell`` (same in y); ``nx = ceil((x1 - x0) / cell)`` columns
in x (the last column may stick out of the box), likewise in y.  The height of a column is
the highest grain top ``max(z + r)`` of its grains; ``nan`` where a column holds no grain.
Grains with a non-finite position or a centre outside the footprint are ignored.

Optional ``gap`` (length): airborne grains (ejecta curtain, grains in flight over the
crater) would otherwise set the height of the column they fly over.  With ``gap`` given,
grains are first sorted into blocks of ``block x block`` columns (default 3 x 3); in each
block the grains are taken from the lowest bottom ``z - r`` up and the block's stack stops
at the first grain whose bottom lies more than ``gap`` above the highest top of the grains
below it in that block.  Only the grains of that lowest contiguous stack count for the column
heights.  (Blocks, not single columns: in a loose packing a column one grain wide can hold
vertical voids of several radii that grains centred in the neighbouring columns fill; a
block three grains wide has none.)

Surface points.  :func:`surface_points` returns, for each non-empty column, the grain that
forms its height (its centre x, y and its top z + r), so that a profile can place each column
top where that grain actually is rather than at the cell centre.

Radial profile.  Each value (a map cell, placed at its centre
``origin + ((i + 0.5) cell, (j + 0.5) cell)``, or a surface point, placed at its grain) is
binned by its horizontal distance from ``centre`` in ``nbins`` equal bins over ``[0, rmax)``;
each bin holds the plain mean of its finite heights (every column counts once: an area
average), their number, the bin midpoint and their mean distance.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


def _box(box_xy):
    b = np.asarray(box_xy, dtype=float).reshape(-1)
    if b.size != 4:
        raise ValueError(f"box_xy must be (x0, x1, y0, y1), got {box_xy!r}")
    x0, x1, y0, y1 = (float(v) for v in b)
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"box_xy = {box_xy!r}: need x1 > x0 and y1 > y0")
    return x0, x1, y0, y1


def grid_shape(box_xy, cell) -> tuple[int, int]:
    """``(nx, ny)`` of the height map of ``box_xy`` with columns of side ``cell``."""
    x0, x1, y0, y1 = _box(box_xy)
    if not cell > 0:
        raise ValueError(f"cell must be > 0, got {cell!r}")
    nx = max(1, int(np.ceil((x1 - x0) / cell - 1e-9)))
    ny = max(1, int(np.ceil((y1 - y0) / cell - 1e-9)))
    return nx, ny


def cell_centres(box_xy, cell) -> tuple[np.ndarray, np.ndarray]:
    """Cell-centre coordinates ``(xc (nx,), yc (ny,))`` of the height map."""
    x0, _, y0, _ = _box(box_xy)
    nx, ny = grid_shape(box_xy, cell)
    return x0 + (np.arange(nx) + 0.5) * cell, y0 + (np.arange(ny) + 0.5) * cell


class SurfacePoints(NamedTuple):
    """The top grain of every non-empty column: column indices ``ix, iy``, that grain's centre
    ``x, y``, the column height ``top`` (= that grain's z + r) and the grain's ``index`` in pos."""
    ix: np.ndarray
    iy: np.ndarray
    x: np.ndarray
    y: np.ndarray
    top: np.ndarray
    index: np.ndarray


def surface_points(pos, radius, box_xy, cell, gap=None, block=3) -> SurfacePoints:
    """Column tops of a grain configuration (the definitions of :func:`surface_height_map`),
    each with the position of the grain that forms it."""
    x0, x1, y0, y1 = _box(box_xy)
    nx, ny = grid_shape(box_xy, cell)
    pos = np.asarray(pos, dtype=float)
    r = np.broadcast_to(np.asarray(radius, dtype=float), (len(pos),))
    x, y, z = pos[:, 0], pos[:, 1], pos[:, 2]
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(z) & np.isfinite(r)
    ok &= (x >= x0) & (x < x1) & (y >= y0) & (y < y1)
    idx = np.flatnonzero(ok)
    ix = np.clip(((x[idx] - x0) / cell).astype(np.int64), 0, nx - 1)
    iy = np.clip(((y[idx] - y0) / cell).astype(np.int64), 0, ny - 1)
    col = ix * ny + iy
    top = z[idx] + r[idx]
    if idx.size == 0:
        e = np.zeros(0)
        return SurfacePoints(e.astype(np.int64), e.astype(np.int64), e, e, e, e.astype(np.int64))
    if gap is not None:
        block = max(1, int(block))
        nby = (ny + block - 1) // block
        blk = (ix // block) * nby + (iy // block)
        keep = _stack_mask(blk, z[idx] - r[idx], top, float(gap), ((nx + block - 1) // block) * nby)
        idx, col, top = idx[keep], col[keep], top[keep]
    # the highest top per column (a scatter-max, no sort); of equal tops the grain of the largest
    # index, so the result does not depend on the order of the grains here
    hmax = np.full(nx * ny, -np.inf)
    np.maximum.at(hmax, col, top)
    at_max = top == hmax[col]
    who = np.full(nx * ny, -1, dtype=np.int64)
    np.maximum.at(who, col[at_max], idx[at_max])
    cols = np.flatnonzero(who >= 0)
    g = who[cols]
    return SurfacePoints(cols // ny, cols % ny, x[g], y[g], hmax[cols], g)


def _stack_sorted(blk, bot, top, gap) -> np.ndarray:
    """Mask of the grains in their block's lowest contiguous stack, by a scan of the grains of
    each block from the lowest bottom up: a grain joins the stack while its bottom is at most
    ``gap`` above the highest top below it.  One float sort key: the block index dominates the
    height offset.  (Grains of equal key are kept or dropped together, so the sort need not be
    stable.)"""
    keep = np.zeros(len(blk), dtype=bool)
    if blk.size == 0:
        return keep
    bmin = float(bot.min())
    span = float((bot - bmin).max()) + 1.0
    order = np.argsort(blk * span + (bot - bmin))
    c, t, b = blk[order], top[order], bot[order]
    starts = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])
    tmin = float(t.min())
    tspan = float(t.max() - tmin) + 1.0
    run = np.maximum.accumulate((t - tmin) + c * tspan) - c * tspan + tmin
    first = np.zeros(len(c), dtype=bool)
    first[starts] = True
    prev = np.empty_like(run)
    prev[1:] = run[:-1]
    prev[0] = -np.inf
    broken = ~first & (b - prev > gap)
    nbreak = np.cumsum(broken)
    # breaks counted up to each block's first grain (never itself broken) are
    # subtracted so that the count restarts in every block
    seg = np.repeat(starts, np.diff(np.r_[starts, len(c)]))
    keep[order[(nbreak - nbreak[seg]) == 0]] = True
    return keep


MAX_BINS = 1 << 22
CAP_QUANTILE = 0.995


def _stack_mask(blk, bot, top, gap, nblocks) -> np.ndarray:
    """:func:`_stack_sorted`, sorting only the grains that may lie above a break.

    Height bins of width ``w = gap / 2`` from the lowest bottom up to a cap (the 99.5 % quantile
    of a sample of the tops plus 2 gap) mark the bins that a grain's interval ``[bottom, top + gap]`` covers
    whole.  In each block the heights from its lowest bottom up to its first unmarked bin are
    then covered without a hole, so every grain whose bottom lies below that bin is within ``gap``
    of the top of a grain with a lower bottom: it is in the stack, with every grain below it.
    Only the grains at or above a block's first unmarked bin (ejecta in flight, grains above a
    void, grains above the cap) are sorted, each block's determined part standing in as one grain
    (its lowest bottom, its highest top).  Exactly the grains of :func:`_stack_sorted` (marking
    only whole bins never hides a hole), in about a fifth of its time on a bed whose grains are
    not stored in height order."""
    n = blk.size
    if n == 0 or not gap > 0:
        return _stack_sorted(blk, bot, top, gap)
    w = 0.5 * gap
    zlo = float(bot.min())
    cap = float(np.quantile(top[::max(1, n // 20000)], CAP_QUANTILE)) + 2.0 * gap   # of a sample: any cap is exact
    nb = max(1, int(np.ceil((cap - zlo) / w)))
    if nb * nblocks > MAX_BINS:
        return _stack_sorted(blk, bot, top, gap)
    blk = blk.astype(np.int64)
    u = (bot - zlo) / w
    k0 = np.ceil(u).astype(np.int64)                                   # first bin inside [bot, top + gap]
    k1 = np.minimum(np.floor((top + gap - zlo) / w).astype(np.int64), nb)   # one past the last
    ok = k1 > k0
    row = nb + 1                                                       # bins 0 .. nb-1 and a spill bin
    base = blk * row
    diff = (np.bincount(base[ok] + k0[ok], minlength=nblocks * row)
            - np.bincount(base[ok] + k1[ok], minlength=nblocks * row))
    cover = np.cumsum(diff.reshape(nblocks, row), axis=1)[:, :nb]
    lo = np.full(nblocks, nb, dtype=np.int64)
    np.minimum.at(lo, blk, k0)                                         # the lowest bottom's first bin inside
    kk = np.arange(nb)
    hole = (cover <= 0) & (kk[None, :] >= lo[:, None])
    first = np.where(hole.any(axis=1), hole.argmax(axis=1), nb)        # first unmarked bin (nb: none)
    hole_z = zlo + first * w
    und = bot >= hole_z[blk]                                           # above the first hole: undetermined
    keep = ~und
    if not und.any():
        return keep
    # each block's determined grains as one grain: lowest bottom, highest top (only the blocks
    # with undetermined grains)
    ub = np.unique(blk[und])
    inub = np.zeros(nblocks, dtype=bool)
    inub[ub] = True
    det = ~und & inub[blk]
    has = np.zeros(nblocks, dtype=bool)
    has[blk[det]] = True
    vbot = np.full(nblocks, np.inf)
    np.minimum.at(vbot, blk[det], bot[det])
    vtop = np.full(nblocks, -np.inf)
    np.maximum.at(vtop, blk[det], top[det])
    vb = ub[has[ub]]
    sb = np.r_[vb, blk[und]]
    res = _stack_sorted(sb, np.r_[vbot[vb], bot[und]], np.r_[vtop[vb], top[und]], gap)
    keep[und] = res[vb.size:]
    return keep


def surface_height_map(pos, radius, box_xy, cell, gap=None, block=3) -> np.ndarray:
    """Column height map ``h[i, j] = max(z + r)`` over the grains of column (i, j); nan if empty.

    pos: (N, 3) grain centres; radius: (N,) or scalar; box_xy: (x0, x1, y0, y1); cell: column
    side; gap: None (plain maximum) or the largest vertical gap that still joins a grain to the
    stack below it in blocks of ``block x block`` columns (see the module docstring).
    Returns an (nx, ny) float array indexed ``[ix, iy]``.
    """
    nx, ny = grid_shape(box_xy, cell)
    sp = surface_points(pos, radius, box_xy, cell, gap, block)
    out = np.full((nx, ny), np.nan)
    out[sp.ix, sp.iy] = sp.top
    return out


class RadialProfile(NamedTuple):
    """Azimuthally averaged height: per bin the midpoint ``r``, mean ``height`` (nan: no cell),
    number of cells ``count`` and mean cell distance ``r_mean`` (the midpoint if empty)."""
    r: np.ndarray
    height: np.ndarray
    count: np.ndarray
    r_mean: np.ndarray


def _bin(d, h, rmax, nbins) -> RadialProfile:
    nbins = int(nbins)
    if nbins < 1 or not rmax > 0:
        raise ValueError("need nbins >= 1 and rmax > 0")
    ok = np.isfinite(h) & np.isfinite(d) & (d < rmax)
    k = np.minimum((d[ok] / rmax * nbins).astype(np.int64), nbins - 1)
    count = np.bincount(k, minlength=nbins)
    hsum = np.bincount(k, weights=h[ok], minlength=nbins)
    dsum = np.bincount(k, weights=d[ok], minlength=nbins)
    edges = np.linspace(0.0, rmax, nbins + 1)
    mid = 0.5 * (edges[1:] + edges[:-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        height = np.where(count > 0, hsum / np.maximum(count, 1), np.nan)
        r_mean = np.where(count > 0, dsum / np.maximum(count, 1), mid)
    return RadialProfile(mid, height, count, r_mean)


def radial_profile(hmap, centre, cell, rmax, nbins, origin=(0.0, 0.0)) -> RadialProfile:
    """Azimuthal average of a height map around ``centre`` (x, y) in ``nbins`` bins over [0, rmax).

    ``origin`` is the map's lower corner (x0, y0) in the frame of ``centre``; pass
    ``box_xy[0], box_xy[2]`` for a map made by :func:`surface_height_map`.  Each cell sits at
    its centre.
    """
    h = np.asarray(hmap, dtype=float)
    nx, ny = h.shape
    xc = origin[0] + (np.arange(nx) + 0.5) * cell - centre[0]
    yc = origin[1] + (np.arange(ny) + 0.5) * cell - centre[1]
    d = np.hypot(xc[:, None], yc[None, :]).ravel()
    return _bin(d, h.ravel(), rmax, nbins)


def radial_profile_points(x, y, height, centre, rmax, nbins) -> RadialProfile:
    """Azimuthal average of surface points (x, y, height) around ``centre``, in ``nbins`` bins over
    [0, rmax): the column tops of :func:`surface_points`, each placed at its top grain."""
    d = np.hypot(np.asarray(x, dtype=float) - centre[0], np.asarray(y, dtype=float) - centre[1])
    return _bin(d, np.asarray(height, dtype=float), rmax, nbins)
