"""Compact figure data of one impact run, stored in its summary (``run["figure_data"]``), so that
every figure can be drawn again from the summary alone, without the HDF5 file.

Lengths are in metres, rounded to 1e-5 m (0.01 mm; a grain radius is 1 mm), relative to the
impact point (x, y) and the pre-impact surface level L (z): ``x = x - x_impact``, ``z = z - L``.

``sections`` (the paper's Figs. 2 and 3): the grains whose centre lies within ``slab`` (2 grain
radii) of the vertical x-z plane through the impact point, ``|y - y_impact| < slab``, at the
first snapshot (the bed, "t = 0") and at the snapshots nearest the paper's 5, 25 and 40 ms
after contact, scaled to the run by :func:`cratersim.analysis.paper.time_scale` (1 for the
paper's run, 1/2 at 4 g and equal pi_2); the four are distinct snapshots (a target whose nearest
snapshot an earlier target took gets the next one; targets past the run's end take the last
snapshots), each says its target and its actual time, and ``beyond_end`` when the run ends
before the target.  Per grain:
``x``, ``z``, ``layer`` (its initial depth below L in bands of 10 grain radii,
``floor(max(L - z0, 0) / (10 r_g))``, the paper's colour layers) and ``ejected`` (1 if launched by
then).  ``r``: the grain radius (one number when all are equal, else one per grain).
``projectile``: its (x, z) at that time (null when its centre is further than a + slab from the
plane).

``zmodel`` (the paper's Fig. 6): per ejected grain its initial position ``s`` (the signed
horizontal distance from the impact axis, with the sign of x - x_impact) and ``z`` (below the
ejecta's surface level, ``surface_level``), and ``x_launch``, its launch distance from the axis;
a seeded subsample of ``max_points`` (20,000) when there are more (``n_total``, ``n_shown``).

The crater radius and depth series are ``run["crater"]`` and V(>v) is ``run["ejecta"]``.
"""
from __future__ import annotations

import numpy as np

from . import paper as _paper

SLAB = 2.0                 # grain radii
LAYER = 10.0               # grain radii per colour layer
DECIMALS = 5               # 1e-5 m
MAX_POINTS = 20_000


def rounded(a, decimals=DECIMALS) -> list:
    """A list of Python floats, each correctly rounded to ``decimals`` (shortest JSON text)."""
    return [round(v, decimals) for v in np.asarray(a, dtype=float).tolist()]


def section_targets(imp) -> list[tuple[str, float, float | None]]:
    """(name, the paper's time, the target time after contact in this run) of the sections: the
    bed (no target: the first snapshot), then the paper's times scaled."""
    k = _paper.time_scale(imp)
    k = k if np.isfinite(k) else 1.0
    return [("bed", 0.0, None)] + [(f"{1e3 * t:g} ms", t, k * t) for t in _paper.SECTION_TIMES]


def distinct_snapshots(time) -> np.ndarray:
    """Indices of the snapshots with distinct times (the first of a repeated time: a run's last
    snapshot can be written twice, by the schedule and again at its end)."""
    t = np.asarray(time, dtype=float)
    if t.size == 0:
        return np.zeros(0, np.int64)
    keep = np.concatenate([[True], np.diff(t) > 0])
    return np.flatnonzero(keep).astype(np.int64)


def pick_sections(time, t_contact, imp) -> list[dict]:
    """Snapshot index, target and actual time of every section (see the module docstring): each
    the snapshot nearest its target, moved to the next free one where two targets would share a
    snapshot (targets past the run's end all fall on the last), so that the sections show
    distinct times whenever the run has as many distinct snapshots."""
    t = np.asarray(time, dtype=float)
    t0 = t_contact if t_contact is not None and np.isfinite(t_contact) else t[0]
    ts = t - t0
    u = distinct_snapshots(t)
    targets = section_targets(imp)
    n = len(targets)
    j = [0 if target is None else int(np.argmin(np.abs(ts[u] - target))) for _, _, target in targets]
    if u.size >= n:
        for i in range(1, n):                 # strictly increasing ...
            j[i] = max(j[i], j[i - 1] + 1)
        for i in range(n - 1, -1, -1):        # ... and within the snapshots
            j[i] = min(j[i], u.size - n + i, j[i + 1] - 1 if i + 1 < n else u.size - 1)
    step = ts[u[-1]] - ts[u[-2]] if u.size > 1 else 0.0
    out = []
    for (name, tp, target), ji in zip(targets, j):
        i = int(u[ji])
        out.append({"name": name, "paper_time": tp, "target": None if target is None else float(target),
                    "index": i, "time": float(ts[i]),
                    "beyond_end": False if target is None else bool(target > ts[-1] + 0.5 * step)})
    return out


def cross_sections(f, imp, t_contact, slab=None, launch_time=None) -> dict:
    """The ``sections`` entry of the figure data from an open impact file (``launch_time``: per
    grain id, NaN where not launched; default the file's /ejecta)."""
    rg = imp["grain_radius"]
    L = imp["surface_height"]
    xi, yi = imp["impact_point"]
    slab = SLAB * rg if slab is None else float(slab)
    time = np.asarray(f["snapshots/time"], dtype=float)
    rad = np.asarray(f["grains/radius"], dtype=float)
    pos_ds = f["snapshots/pos"]
    p0 = np.asarray(pos_ds[0])
    layer = np.floor(np.maximum(L - p0[:, 2], 0.0) / (LAYER * rg))    # grains above L: the top layer
    layer = np.where(np.isfinite(layer), layer, -1).astype(np.int64)
    if launch_time is not None:
        lt = np.asarray(launch_time, dtype=float)
    elif "ejecta" in f and "launch_time" in f["ejecta"]:
        lt = np.asarray(f["ejecta/launch_time"], dtype=float)
    else:
        lt = np.full(len(rad), np.nan)
    proj = None
    if "projectile" in f and "time" in f["projectile"] and f["projectile/time"].shape[0]:
        proj = (np.asarray(f["projectile/time"], dtype=float), np.asarray(f["projectile/pos"], dtype=float))
    equal_r = bool(rad.size and np.all(rad == rad[0]))
    picks = pick_sections(time, t_contact, imp)
    cache = {}
    sections = []
    for pk in picks:
        i = pk["index"]
        if i not in cache:
            cache[i] = p0 if i == 0 else np.asarray(pos_ds[i])
        p = cache[i]
        m = np.all(np.isfinite(p), axis=1) & (np.abs(p[:, 1] - yi) < slab)
        t_abs = float(time[i])
        flown = np.isfinite(lt[m]) & (lt[m] <= t_abs)
        sec = dict(pk)
        sec["x"] = rounded(p[m, 0] - xi)
        sec["z"] = rounded(p[m, 2] - L)
        sec["layer"] = layer[m].tolist()
        sec["ejected"] = flown.astype(np.int64).tolist()
        sec["r"] = float(rad[0]) if equal_r else rounded(rad[m], 6)
        sec["projectile"] = None
        if proj is not None and proj[0].size:
            pp = [float(np.interp(t_abs, proj[0], proj[1][:, c])) for c in range(3)]
            if abs(pp[1] - yi) < imp["radius"] + slab:
                sec["projectile"] = [round(pp[0] - xi, DECIMALS), round(pp[2] - L, DECIMALS)]
        sections.append(sec)
    return {"slab": slab, "layer_thickness": LAYER * rg, "projectile_radius": imp["radius"],
            "box_x": [round(v - xi, DECIMALS) for v in _box_x(f, p0, rad)], "floor_z": round(-L, DECIMALS),
            "time_scale": _paper.time_scale(imp), "sections": sections}


def _box_x(f, p0, rad):
    from .fileio import box_xy_of
    b = box_xy_of(f, p0, rad)
    return [b[0], b[1]]


def zmodel_points(ej, imp, level, R, max_points=MAX_POINTS, seed=0) -> dict:
    """The ``zmodel`` entry of the figure data from :func:`cratersim.analysis.ejecta.read_ejecta`."""
    xi, yi = imp["impact_point"]
    ip = np.asarray(ej["initial_pos"], dtype=float).reshape(-1, 3)
    lp = np.asarray(ej["launch_pos"], dtype=float).reshape(-1, 3)
    ok = np.all(np.isfinite(ip), axis=1) & np.all(np.isfinite(lp[:, :2]), axis=1)
    ip, lp = ip[ok], lp[ok]
    n = int(ip.shape[0])
    if n > max_points:
        sub = np.sort(np.random.default_rng(seed).choice(n, size=max_points, replace=False))
        ip, lp = ip[sub], lp[sub]
    s = np.where(ip[:, 0] >= xi, 1.0, -1.0) * np.hypot(ip[:, 0] - xi, ip[:, 1] - yi)
    return {"s": rounded(s), "z": rounded(ip[:, 2] - level), "x_launch": rounded(np.hypot(lp[:, 0] - xi, lp[:, 1] - yi)),
            "surface_level": float(level), "R": R, "n_total": n, "n_shown": int(ip.shape[0]),
            "subsampled": n > max_points}
