"""Crater depth and radius from grain positions, their time series, and the transient crater.

Definitions (r_g = the grain radius of /impact attr grain_radius, L = the pre-impact surface
level = /impact attr surface_height unless another ``level`` is given):

* Surface: the column height map of :func:`cratersim.analysis.surface.surface_height_map`
  with columns of side ``cell`` (default 2 r_g) and ``gap`` (default 4 r_g), so that grains
  flying more than 4 r_g above the stack below them (ejecta) do not count as surface.
* Crater depth: ``L`` minus the mean column height over the central disc, the columns whose
  centre lies within ``disc_radius`` (default 2 r_g) of the impact point (the nearest
  non-empty column if none does).  Positive for a hole; about 0 (+- roughness) for a flat bed.
* Crater radius: the azimuthally averaged profile around the impact point (bins of width
  ``cell`` out to ``rmax``, default the distance from the impact point to the nearest side
  of the footprint) is followed outward from the centre; the radius is the first place where
  it crosses back up to ``L``, linearly interpolated between the last bin below ``L`` and
  the first bin at or above ``L``, each placed at the mean distance of its columns.  0 when
  the innermost bin is already at or above ``L`` (no crater); nan when the profile never
  climbs back to ``L`` inside ``rmax`` (crater wider than the measured region).
* Time of maximum depth: the snapshot time of the largest crater depth (first if tied).
* Transient crater (the paper's "largest crater before collapse"; its runs stop when it has
  formed): the snapshot of the largest crater radius (first if tied); its time, radius and
  depth.  The crater at the time of maximum depth is reported beside it.
"""
from __future__ import annotations

import numpy as np

from .fileio import box_xy_of, impact_params, need, open_checked
from .surface import radial_profile, surface_height_map

DEFAULT_CELL = 2.0        # column side, in grain radii
DEFAULT_GAP = 4.0         # largest gap joining a grain to the stack below, in grain radii
DEFAULT_DISC = 2.0        # radius of the central disc for the depth, in grain radii


def crater_depth(hmap, centre, cell, level, disc_radius, origin=(0.0, 0.0)) -> float:
    """``level`` minus the mean height of the map cells within ``disc_radius`` of ``centre``."""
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


def crater_radius(r, height, level) -> float:
    """First radius where ``height(r)`` rises back to ``level`` going outward (see module doc).

    r, height: the profile (bins without data, nan heights, are skipped).
    """
    r = np.asarray(r, dtype=float)
    h = np.asarray(height, dtype=float)
    ok = np.isfinite(h) & np.isfinite(r)
    r, h = r[ok], h[ok]
    if h.size == 0:
        return float("nan")
    if h[0] >= level:
        return 0.0
    above = np.flatnonzero(h >= level)
    if above.size == 0:
        return float("nan")
    j = int(above[0])
    i = j - 1
    if h[j] == h[i]:
        return float(r[j])
    return float(r[i] + (level - h[i]) * (r[j] - r[i]) / (h[j] - h[i]))


def measure_crater(pos, radius, box_xy, centre, level, grain_radius, *, cell=None,
                   disc_radius=None, rmax=None, gap=None) -> dict:
    """Crater depth and radius of one configuration (definitions: module docstring).

    Returns dict(depth, radius, profile=RadialProfile, hmap, cell, rmax, nbins).
    ``cell``, ``disc_radius``, ``gap``: lengths (defaults 2, 2 and 4 grain radii); pass
    ``gap=float('inf')`` for the plain column maximum.
    """
    rg = float(grain_radius)
    cell = DEFAULT_CELL * rg if cell is None else float(cell)
    disc = DEFAULT_DISC * rg if disc_radius is None else float(disc_radius)
    gap = DEFAULT_GAP * rg if gap is None else float(gap)
    x0, x1, y0, y1 = (float(v) for v in box_xy)
    if rmax is None:
        rmax = min(centre[0] - x0, x1 - centre[0], centre[1] - y0, y1 - centre[1])
    rmax = float(rmax)
    if not rmax > 0:
        raise ValueError(f"impact point {tuple(centre)} lies outside the footprint {tuple(box_xy)}")
    nbins = max(1, int(np.floor(rmax / cell)))
    hmap = surface_height_map(pos, radius, box_xy, cell, gap=None if np.isinf(gap) else gap)
    prof = radial_profile(hmap, centre, cell, rmax, nbins, origin=(x0, y0))
    depth = crater_depth(hmap, centre, cell, level, disc, origin=(x0, y0))
    rad = crater_radius(prof.r_mean, prof.height, level)
    return dict(depth=depth, radius=rad, profile=prof, hmap=hmap, cell=cell, rmax=rmax, nbins=nbins)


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
                      keep_profiles=False) -> dict:
    """Crater depth and radius at every snapshot of an impact output file.

    source: a path or an open h5py.File of kind "impact".  Returns a dict with ``time``,
    ``time_since_contact`` (None when /impact t_contact is nan), ``radius``, ``depth``
    (lists, m), ``level``, ``surface_level_measured`` (mean column height of the first
    snapshot, for comparison with ``level``), the settings used, ``max_depth`` and
    ``transient`` (see :func:`transient_crater`) and ``transient_profile`` (r, height).
    """
    if isinstance(source, (str, bytes)) or hasattr(source, "__fspath__"):
        with open_checked(source, kinds=("impact",)) as (f, _):
            return crater_timeseries(f, cell=cell, disc_radius=disc_radius, gap=gap, rmax=rmax,
                                     level=level, keep_profiles=keep_profiles)
    f = source
    path = f.filename
    imp = impact_params(f, path)
    rg = imp["grain_radius"]
    L = imp["surface_height"] if level is None else float(level)
    centre = imp["impact_point"]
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
                             rmax=rmax, gap=gap)
        if s == 0:
            measured = float(np.nanmean(res["hmap"])) if np.isfinite(res["hmap"]).any() else float("nan")
        R[s], D[s] = res["radius"], res["depth"]
        profiles.append(res["profile"])
    tr = transient_crater(time, R, D)
    tc = imp["t_contact"]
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
        "criterion": tr["criterion"],
        "max_depth": tr["max_depth"],
        "transient": tr["transient"],
        "transient_profile": {"r": tp.r_mean.tolist(), "height": tp.height.tolist()},
    }
    if keep_profiles:
        out["profiles"] = profiles
    return out
