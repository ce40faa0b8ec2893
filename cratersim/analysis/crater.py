"""Crater depth and radius from grain positions, their time series, and the transient crater.

Definitions (r_g = the grain radius of /impact attr grain_radius, L = the pre-impact surface
level = /impact attr surface_height unless another ``level`` is given):

* Surface: the column tops of :func:`cratersim.analysis.surface.surface_points`, columns of
  side ``cell`` (default 2 r_g) with ``gap`` (default 4 r_g): grains more than 4 r_g above the
  contiguous stack of their 3 x 3-column block (ejecta in flight) do not count as surface.
  Each column top is placed at the horizontal position of the grain that forms it.
* Crater depth: ``L`` minus the mean height of the column tops within ``disc_radius``
  (default 2 r_g) of the impact point (the nearest column top if none is).  Positive for a
  hole; about 0 (+- roughness) for a flat bed.
* Crater radius: the azimuthally averaged profile of the column tops around the impact point
  (bins of width ``bin_width``, default r_g / 2, out to ``rmax``, default the distance from the
  impact point to the nearest side of the footprint; each bin placed at the mean distance of
  its points, empty bins skipped) is followed outward from the centre; the radius is the first
  place where it crosses back up to ``L`` (``L - 1e-6 r_g``, against rounding), linearly
  interpolated between the last bin below and the first bin at or above ``L``.  A crossing
  counts only if the profile stays at or above ``L`` on average (column-weighted) over the
  next 2 r_g (4 bins), so that a single noisy bin inside the crater does not end it; if none
  does, the first crossing is taken.  0 when the crater depth is below 1 r_g (no crater yet:
  the column tops of a settled bed scatter by about 1.4 r_g) or the innermost bin is already
  at ``L``; nan when the profile never climbs back to ``L`` inside ``rmax`` (a crater wider
  than the measured region).
* Time of maximum depth: the snapshot time of the largest crater depth (first if tied).
* Transient crater (the paper's "largest crater before collapse"; its runs stop when it has
  formed): the snapshot of the largest crater radius (first if tied); its time, radius and
  depth.  The crater at the time of maximum depth is reported beside it.
"""
from __future__ import annotations

import numpy as np

from .fileio import attr_array, attr_float, box_xy_of, need, open_checked
from .surface import radial_profile_points, surface_points

DEFAULT_CELL = 2.0        # column side, in grain radii
DEFAULT_GAP = 4.0         # largest gap joining a grain to the stack below, in grain radii
DEFAULT_DISC = 2.0        # radius of the central disc for the depth, in grain radii
DEFAULT_BIN = 0.5         # width of the profile bins, in grain radii
DEFAULT_PERSIST = 2.0     # an up-crossing must hold on average over this length, in grain radii
MIN_DEPTH = 1.0           # shallower than this (grain radii) is no crater: radius 0
ROUNDING = 1e-6           # crossing tolerance against rounding, in grain radii


def crater_depth(hmap, centre, cell, level, disc_radius, origin=(0.0, 0.0)) -> float:
    """``level`` minus the mean height of the map cells (at their centres) within
    ``disc_radius`` of ``centre`` (the nearest non-empty cell if none is): the depth of a
    height map from :func:`surface_height_map`; :func:`measure_crater` uses the column tops."""
    h = np.asarray(hmap, dtype=float)
    nx, ny = h.shape
    xc = origin[0] + (np.arange(nx) + 0.5) * cell - centre[0]
    yc = origin[1] + (np.arange(ny) + 0.5) * cell - centre[1]
    d = np.hypot(xc[:, None], yc[None, :])
    fin = np.isfinite(h)
    if not fin.any():
        return float("nan")
    sel = fin & (d <= disc_radius)
    if not sel.any():
        dd = np.where(fin, d, np.inf)
        sel = dd == dd.min()
    return float(level - h[sel].mean())


def crater_radius(r, height, level, tol=0.0, weights=None, persist=1) -> float:
    """Radius where ``height(r)`` crosses back up to ``level - tol`` going outward (module doc).

    r, height: the profile (bins without data, nan heights, are skipped).  persist: an
    up-crossing at bin j counts only if the mean height of bins j .. j+persist-1 (weighted by
    ``weights``, e.g. the number of columns per bin) is at or above the level, so that one
    noisy bin inside the crater does not end it; if no crossing persists, the first is taken.
    """
    level = level - tol
    r = np.asarray(r, dtype=float)
    h = np.asarray(height, dtype=float)
    w = np.ones_like(h) if weights is None else np.asarray(weights, dtype=float)
    ok = np.isfinite(h) & np.isfinite(r) & np.isfinite(w)
    r, h, w = r[ok], h[ok], w[ok]
    if h.size == 0:
        return float("nan")
    if h[0] >= level:
        return 0.0
    above = h >= level
    cand = np.flatnonzero(above[1:] & ~above[:-1]) + 1
    if cand.size == 0:
        return float("nan")
    j = int(cand[0])
    if persist > 1:
        for c in cand:
            seg = slice(int(c), int(c) + int(persist))
            if np.sum(w[seg] * h[seg]) >= level * np.sum(w[seg]):
                j = int(c)
                break
    i = j - 1
    if h[j] == h[i]:
        return float(r[j])
    return float(r[i] + (level - h[i]) * (r[j] - r[i]) / (h[j] - h[i]))


def depth_from_points(x, y, top, centre, level, disc_radius) -> float:
    """``level`` minus the mean of the column tops within ``disc_radius`` of ``centre``."""
    x, y, top = (np.asarray(a, dtype=float) for a in (x, y, top))
    if top.size == 0:
        return float("nan")
    d = np.hypot(x - centre[0], y - centre[1])
    sel = d <= disc_radius
    if not sel.any():
        sel = d == d.min()
    return float(level - top[sel].mean())


def measure_crater(pos, radius, box_xy, centre, level, grain_radius, *, cell=None,
                   disc_radius=None, rmax=None, gap=None, bin_width=None) -> dict:
    """Crater depth and radius of one configuration (definitions: module docstring).

    Returns dict(depth, radius, profile=RadialProfile, points=SurfacePoints, cell, rmax, nbins).
    ``cell``, ``disc_radius``, ``gap``, ``bin_width``: lengths (defaults 2, 2, 4 and 0.5 grain
    radii); ``gap=float('inf')`` takes the plain column maximum.
    """
    rg = float(grain_radius)
    cell = DEFAULT_CELL * rg if cell is None else float(cell)
    disc = DEFAULT_DISC * rg if disc_radius is None else float(disc_radius)
    gap = DEFAULT_GAP * rg if gap is None else float(gap)
    bw = DEFAULT_BIN * rg if bin_width is None else float(bin_width)
    x0, x1, y0, y1 = (float(v) for v in box_xy)
    if rmax is None:
        rmax = min(centre[0] - x0, x1 - centre[0], centre[1] - y0, y1 - centre[1])
    rmax = float(rmax)
    if not rmax > 0:
        raise ValueError(f"impact point {tuple(centre)} lies outside the footprint {tuple(box_xy)}")
    nbins = max(1, int(np.floor(rmax / bw)))
    sp = surface_points(pos, radius, box_xy, cell, gap=None if np.isinf(gap) else gap)
    prof = radial_profile_points(sp.x, sp.y, sp.top, centre, rmax, nbins)
    depth = depth_from_points(sp.x, sp.y, sp.top, centre, level, disc)
    persist = max(1, int(round(DEFAULT_PERSIST * rg / bw)))
    if not depth >= MIN_DEPTH * rg:
        rad = 0.0 if np.isfinite(depth) else float("nan")
    else:
        rad = crater_radius(prof.r_mean, prof.height, level, tol=ROUNDING * rg, weights=prof.count,
                            persist=persist)
    return dict(depth=depth, radius=rad, profile=prof, points=sp, cell=cell, rmax=rmax, nbins=nbins,
                bin_width=bw)


def transient_crater(time, radius, depth) -> dict:
    """Time of maximum depth and the transient crater (largest radius) of a time series."""
    t = np.asarray(time, dtype=float)
    R = np.asarray(radius, dtype=float)
    D = np.asarray(depth, dtype=float)
    out = {"criterion": "transient crater = snapshot of largest crater radius; "
                        "max depth = snapshot of largest central depth"}
    if np.isfinite(D).any():
        i = int(np.nanargmax(D))
        out["max_depth"] = {"index": i, "time": float(t[i]), "depth": float(D[i]), "radius": float(R[i])}
    else:
        out["max_depth"] = {"index": None, "time": None, "depth": None, "radius": None}
    if np.isfinite(R).any() and np.nanmax(R) > 0:
        j = int(np.nanargmax(R))
        out["transient"] = {"index": j, "time": float(t[j]), "radius": float(R[j]), "depth": float(D[j])}
    else:
        out["transient"] = {"index": None, "time": None, "radius": None, "depth": None}
    return out


def crater_timeseries(source, *, cell=None, disc_radius=None, gap=None, rmax=None, level=None,
                      bin_width=None, keep_profiles=False) -> dict:
    """Crater depth and radius at every snapshot of an impact output file.

    source: a path or an open h5py.File of kind "impact"; it needs /snapshots (time, pos),
    /grains/radius and the /impact attrs surface_height, impact_point and grain_radius
    (t_contact if present; the footprint from the deck's box.size, else the grains).
    Returns a dict with ``time``, ``time_since_contact`` (None when /impact t_contact is nan), ``radius``, ``depth``
    (lists, m), ``level``, ``surface_level_measured`` (mean column height of the first
    snapshot, for comparison with ``level``), the settings used, ``max_depth`` and
    ``transient`` (see :func:`transient_crater`) and ``transient_profile`` (r, height).
    """
    if isinstance(source, (str, bytes)) or hasattr(source, "__fspath__"):
        with open_checked(source, kinds=("impact",)) as (f, _):
            return crater_timeseries(f, cell=cell, disc_radius=disc_radius, gap=gap, rmax=rmax,
                                     level=level, bin_width=bin_width, keep_profiles=keep_profiles)
    f = source
    path = f.filename
    ig = need(f, "impact", path)
    rg = attr_float(ig, "grain_radius", path)
    L = attr_float(ig, "surface_height", path) if level is None else float(level)
    centre = [float(v) for v in attr_array(ig, "impact_point", path)[:2]]
    tc = attr_float(ig, "t_contact", path, default=float("nan"))
    snaps = need(f, "snapshots", path)
    pos_ds = need(snaps, "pos", path)
    time = np.asarray(need(snaps, "time", path), dtype=float)
    radius = np.asarray(need(f, "grains/radius", path), dtype=float)
    S = pos_ds.shape[0]
    if S == 0:
        raise ValueError(f"{path}: no snapshots")
    p0 = np.asarray(pos_ds[0])
    box = box_xy_of(f, p0, radius)
    R = np.full(S, np.nan)
    D = np.full(S, np.nan)
    profiles = []
    measured = float("nan")
    res = None
    for s in range(S):
        p = p0 if s == 0 else np.asarray(pos_ds[s])
        res = measure_crater(p, radius, box, centre, L, rg, cell=cell, disc_radius=disc_radius,
                             rmax=rmax, gap=gap, bin_width=bin_width)
        if s == 0 and res["points"].top.size:
            measured = float(np.mean(res["points"].top))
        R[s], D[s] = res["radius"], res["depth"]
        profiles.append(res["profile"])
    tr = transient_crater(time, R, D)
    j = tr["transient"]["index"]
    tp = profiles[j if j is not None else S - 1]
    out = {
        "time": time.tolist(),
        "time_since_contact": (time - tc).tolist() if np.isfinite(tc) else None,
        "radius": R.tolist(),
        "depth": D.tolist(),
        "level": L,
        "surface_level_measured": measured,
        "impact_point": list(centre),
        "grain_radius": rg,
        "box_xy": list(box),
        "cell": res["cell"],
        "gap": DEFAULT_GAP * rg if gap is None else float(gap),
        "disc_radius": DEFAULT_DISC * rg if disc_radius is None else float(disc_radius),
        "rmax": res["rmax"],
        "nbins": res["nbins"],
        "bin_width": res["bin_width"],
        "criterion": tr["criterion"],
        "max_depth": tr["max_depth"],
        "transient": tr["transient"],
        "transient_profile": {"r": tp.r_mean.tolist(), "height": tp.height.tolist()},
    }
    if keep_profiles:
        out["profiles"] = profiles
    return out
