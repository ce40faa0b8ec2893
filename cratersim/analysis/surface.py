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
the grains of a column are taken from the lowest up and the column stops at the first
grain whose bottom ``z - r`` lies more than ``gap`` above the highest top of the grains
below it in that column: the height is the top of the lowest contiguous stack.

Radial profile.  For a map cell ``(i, j)`` the cell centre is at
``origin + ((i + 0.5) cell, (j + 0.5) cell)``; its horizontal distance from ``centre`` is
binned in ``nbins`` equal bins over ``[0, rmax)``; each bin holds the plain mean of the
finite heights of its cells (every cell counts once, i.e. an area average), the number of
cells, the bin midpoint and the mean distance of the cells in the bin.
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


def surface_height_map(pos, radius, box_xy, cell, gap=None) -> np.ndarray:
    """Column height map ``h[i, j] = max(z + r)`` over the grains of column (i, j); nan if empty.

    pos: (N, 3) grain centres; radius: (N,) or scalar; box_xy: (x0, x1, y0, y1); cell: column
    side; gap: None (plain maximum) or the largest vertical gap that still joins a grain to the
    stack below it (see the module docstring).  Returns an (nx, ny) float array indexed
    ``[ix, iy]``.
    """
    x0, x1, y0, y1 = _box(box_xy)
    nx, ny = grid_shape(box_xy, cell)
    pos = np.asarray(pos, dtype=float)
    r = np.broadcast_to(np.asarray(radius, dtype=float), (len(pos),))
    x, y, z = pos[:, 0], pos[:, 1], pos[:, 2]
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(z) & np.isfinite(r)
    ok &= (x >= x0) & (x < x1) & (y >= y0) & (y < y1)
    ix = ((x[ok] - x0) / cell).astype(np.int64)
    iy = ((y[ok] - y0) / cell).astype(np.int64)
    np.clip(ix, 0, nx - 1, out=ix)
    np.clip(iy, 0, ny - 1, out=iy)
    col = ix * ny + iy
    zz, rr = z[ok], r[ok]
    top = zz + rr
    out = np.full(nx * ny, -np.inf)
    if col.size == 0:
        return np.full((nx, ny), np.nan)
    if gap is None:
        np.maximum.at(out, col, top)
    else:
        # sort by (column, z) with one float key: column index dominates the z offset
        zmin = float(zz.min())
        span = float((zz - zmin).max()) + 1.0
        order = np.argsort(col * span + (zz - zmin), kind="stable")
        c, t, b = col[order], top[order], (zz - rr)[order]
        starts = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])
        # running max of the tops within each column (offset keeps columns apart)
        tspan = float(t.max() - t.min()) + 1.0
        run = np.maximum.accumulate(t + c * tspan) - c * tspan
        first = np.zeros(len(c), dtype=bool)
        first[starts] = True
        prev = np.empty_like(run)
        prev[1:] = run[:-1]
        prev[0] = -np.inf
        broken = ~first & (b - prev > gap)
        nbreak = np.cumsum(broken)
        # breaks counted up to each column's first grain (never itself broken) are
        # subtracted so that the count restarts in every column
        seg = np.repeat(starts, np.diff(np.r_[starts, len(c)]))
        base = nbreak[seg]
        connected = (nbreak - base) == 0
        ncon = np.add.reduceat(connected.astype(np.int64), starts)
        last = starts + ncon - 1
        out[c[starts]] = run[last]
    out[~np.isfinite(out)] = np.nan
    return out.reshape(nx, ny)


class RadialProfile(NamedTuple):
    """Azimuthally averaged height: per bin the midpoint ``r``, mean ``height`` (nan: no cell),
    number of cells ``count`` and mean cell distance ``r_mean`` (the midpoint if empty)."""
    r: np.ndarray
    height: np.ndarray
    count: np.ndarray
    r_mean: np.ndarray


def radial_profile(hmap, centre, cell, rmax, nbins, origin=(0.0, 0.0)) -> RadialProfile:
    """Azimuthal average of a height map around ``centre`` (x, y) in ``nbins`` bins over [0, rmax).

    ``origin`` is the map's lower corner (x0, y0) in the frame of ``centre``; pass
    ``box_xy[0], box_xy[2]`` for a map made by :func:`surface_height_map`.
    """
    h = np.asarray(hmap, dtype=float)
    nbins = int(nbins)
    if nbins < 1 or not rmax > 0:
        raise ValueError("need nbins >= 1 and rmax > 0")
    nx, ny = h.shape
    xc = origin[0] + (np.arange(nx) + 0.5) * cell - centre[0]
    yc = origin[1] + (np.arange(ny) + 0.5) * cell - centre[1]
    d = np.hypot(xc[:, None], yc[None, :]).ravel()
    hv = h.ravel()
    ok = np.isfinite(hv) & (d < rmax)
    k = np.minimum((d[ok] / rmax * nbins).astype(np.int64), nbins - 1)
    count = np.bincount(k, minlength=nbins)
    hsum = np.bincount(k, weights=hv[ok], minlength=nbins)
    dsum = np.bincount(k, weights=d[ok], minlength=nbins)
    edges = np.linspace(0.0, rmax, nbins + 1)
    mid = 0.5 * (edges[1:] + edges[:-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        height = np.where(count > 0, hsum / np.maximum(count, 1), np.nan)
        r_mean = np.where(count > 0, dsum / np.maximum(count, 1), mid)
    return RadialProfile(mid, height, count, r_mean)
