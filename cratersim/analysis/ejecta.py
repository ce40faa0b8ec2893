"""Ejecta launch-speed distribution V(>v), its power-law fit, and launch angles (paper section 4.2).

Definitions
-----------
Ejecta are the grains with a finite /ejecta launch_time (they rose above the pre-impact
surface; launch speed and position are taken where they crossed it).  Grain volume
``4/3 pi r^3`` from /grains radius; launch speed ``v = |launch_vel|``.

Cumulative distribution.  ``V(>v)`` is the total volume of the ejecta launched faster than
``v``.  :func:`cumulative_volume` samples it at the distinct launch speeds ``v_k``
(ascending) as ``V_k = sum of the volumes with speed >= v_k`` (the value just below ``v_k``),
so its last point is the volume of the fastest grain(s), its first the total ejecta volume;
:func:`volume_faster_than` gives the strict ``V(>v)`` at any ``v``.

Normalisation.  ``V / R^3`` against ``v / sqrt(g R)`` with ``R`` the (transient) crater radius.

Power-law fit.  ``V/R^3 = C (v / sqrt(g R))^(-e)`` by least squares of ``ln V`` on ``ln v``
over the points of the cumulative distribution whose volume lies between ``min_grains``
(default 10) mean ejecta-grain volumes and ``max_fraction`` (default 0.5) of the total
ejecta volume: above 10 grains each point is more than counting noise (the high-speed end is
single grains from the impact point, where the paper finds the law fails), below half the
total the curve is clear of the low-speed plateau (V(>v) -> total volume).  ``e_err`` is
``e / sqrt(n_grains in the range)`` (the counting error of a power-law tail; the formal
least-squares error of the correlated cumulative points, ``e_err_formal``, is much smaller).
``fit_range`` passes explicit bounds instead, in the normalised speed.

Launch angle: ``atan2(v_z, sqrt(v_x^2 + v_y^2))`` in degrees above the horizontal; mean,
median and sample standard deviation (ddof = 1) over the ejecta, each grain counting once.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .fileio import attr_str, impact_params, need, open_checked


def grain_volume(radius):
    """``4/3 pi r^3``."""
    return 4.0 / 3.0 * np.pi * np.asarray(radius, dtype=float) ** 3


def cumulative_volume(speeds, volumes=1.0):
    """``(v, V)``: distinct speeds ascending and ``V[k] = sum(volumes[speeds >= v[k]])``.

    volumes: per-grain volumes or one scalar for all.  Non-finite speeds are dropped.
    """
    s = np.asarray(speeds, dtype=float).ravel()
    w = np.broadcast_to(np.asarray(volumes, dtype=float), s.shape)
    ok = np.isfinite(s) & np.isfinite(w)
    s, w = s[ok], w[ok]
    order = np.argsort(s, kind="stable")
    s, w = s[order], w[order]
    v, first = np.unique(s, return_index=True)
    suffix = np.cumsum(w[::-1])[::-1]          # suffix[i] = sum(w[i:])
    return v, suffix[first] if s.size else np.zeros(0)


def volume_faster_than(speeds, volumes, v):
    """Strict ``V(>v) = sum(volumes[speeds > v])`` at each value of ``v``."""
    s = np.asarray(speeds, dtype=float).ravel()
    w = np.broadcast_to(np.asarray(volumes, dtype=float), s.shape)
    ok = np.isfinite(s) & np.isfinite(w)
    s, w = s[ok], w[ok]
    order = np.argsort(s, kind="stable")
    s, w = s[order], w[order]
    csum = np.r_[0.0, np.cumsum(w)]
    idx = np.searchsorted(s, np.asarray(v, dtype=float), side="right")
    return csum[-1] - csum[idx]


def normalise(v, V, R, g):
    """``(v / sqrt(g R), V / R^3)``."""
    return np.asarray(v, dtype=float) / np.sqrt(g * R), np.asarray(V, dtype=float) / R ** 3


def fit_power_law(x, y) -> dict:
    """Least squares of ``ln y = ln C - e ln x``: dict(C, e, C_err, e_err_formal, n)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    lx, ly = np.log(x[ok]), np.log(y[ok])
    n = lx.size
    if n < 2 or np.ptp(lx) == 0:
        return {"C": float("nan"), "e": float("nan"), "C_err": float("nan"),
                "e_err_formal": float("nan"), "n": int(n)}
    xm = lx.mean()
    sxx = np.sum((lx - xm) ** 2)
    slope = np.sum((lx - xm) * (ly - ly.mean())) / sxx
    icpt = ly.mean() - slope * xm
    res = ly - icpt - slope * lx
    if n > 2:
        s2 = np.sum(res ** 2) / (n - 2)
        se, si = np.sqrt(s2 / sxx), np.sqrt(s2 * (1 / n + xm ** 2 / sxx))
    else:
        se = si = float("nan")
    C = float(np.exp(icpt))
    return {"C": C, "e": float(-slope), "C_err": float(C * si), "e_err_formal": float(se), "n": int(n)}


def fit_ejecta_distribution(speeds, volumes, R=None, g=None, *, min_grains=10.0, max_fraction=0.5,
                            fit_range=None) -> dict:
    """Cumulative distribution of launch speeds and its power-law fit (definitions: module doc).

    R, g: crater radius and gravity for the normalisation (both given, else raw units, with
    ``normalised`` False).  fit_range: (x_lo, x_hi) in (normalised) speed instead of the
    default volume window.  Returns dict with v, V (the normalised cumulative curve), C, e,
    C_err, e_err, e_err_formal, fit_lo, fit_hi (speed bounds), n_points, n_grains_fit,
    total_volume, n_ejecta, normalised.
    """
    s = np.asarray(speeds, dtype=float).ravel()
    w = np.broadcast_to(np.asarray(volumes, dtype=float), s.shape)
    ok = np.isfinite(s) & np.isfinite(w)
    s, w = s[ok], w[ok]
    v, V = cumulative_volume(s, w)
    norm = R is not None and g is not None and np.isfinite(R) and R > 0 and g > 0
    x, y = normalise(v, V, R, g) if norm else (v, V)
    out = {"n_ejecta": int(s.size), "total_volume": float(w.sum()), "normalised": bool(norm),
           "v": x.tolist(), "V": y.tolist()}
    if s.size == 0:
        out.update(C=None, e=None, C_err=None, e_err=None, e_err_formal=None, fit_lo=None,
                   fit_hi=None, n_points=0, n_grains_fit=0)
        return out
    if fit_range is not None:
        lo, hi = float(fit_range[0]), float(fit_range[1])
        sel = (x >= lo) & (x <= hi)
    else:
        wmean = w.mean()
        sel = (V >= min_grains * wmean) & (V <= max_fraction * w.sum())
        lo = float(x[sel].min()) if sel.any() else float("nan")
        hi = float(x[sel].max()) if sel.any() else float("nan")
    fit = fit_power_law(x[sel], y[sel])
    ss = s / np.sqrt(g * R) if norm else s
    ngr = int(np.count_nonzero((ss >= lo) & (ss <= hi))) if np.isfinite(lo) else 0
    e = fit["e"]
    out.update(C=fit["C"], e=e, C_err=fit["C_err"], e_err_formal=fit["e_err_formal"],
               e_err=float(abs(e) / np.sqrt(ngr)) if ngr > 0 and np.isfinite(e) else float("nan"),
               fit_lo=lo, fit_hi=hi, n_points=fit["n"], n_grains_fit=ngr)
    return out


def launch_angles(launch_vel):
    """Launch angle above the horizontal, degrees: ``atan2(v_z, |v_h|)``."""
    u = np.asarray(launch_vel, dtype=float).reshape(-1, 3)
    return np.degrees(np.arctan2(u[:, 2], np.hypot(u[:, 0], u[:, 1])))


def angle_stats(angles) -> dict:
    """mean, median, std (ddof=1) and n of the finite angles (degrees)."""
    a = np.asarray(angles, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"mean": None, "median": None, "std": None, "n": 0}
    return {"mean": float(a.mean()), "median": float(np.median(a)),
            "std": float(a.std(ddof=1)) if a.size > 1 else 0.0, "n": int(a.size)}


def checkpoint_records(f):
    """The ejecta records of an unfinished run, from its checkpoint ``RUN.h5.ckpt`` (the impact
    stage writes /ejecta at the end only; the checkpoint carries the records so far).

    Returns ``(group, progress, time)`` with the group open in the checkpoint (close it with
    ``group.file.close()``), or None when there is no checkpoint of this run (same deck) beside
    the file.
    """
    import json

    import h5py

    ck = Path(f.filename + ".ckpt")
    if not ck.is_file() or not h5py.is_hdf5(ck):
        return None
    c = h5py.File(ck, "r")
    try:
        same = attr_str(c.attrs.get("deck", "")) == attr_str(f.attrs.get("deck", ""))
        if not same or "extra" not in c or "launch_time" not in c["extra"]:
            c.close()
            return None
        prog = json.loads(attr_str(c.attrs["progress"]))
        a = c["state"].attrs
        t = float(a["t0"] + (int(a["step"]) - int(a["step0"])) * float(a["dt"]))
        return c["extra"], prog, t
    except (KeyError, ValueError, OSError):
        c.close()
        return None


def read_ejecta(f, checkpoint=False) -> dict | None:
    """The ejected grains of an open impact file: ids, launch time/pos/vel, initial pos, radius.

    With ``checkpoint``, a run without /ejecta (unfinished) is read from its checkpoint's
    records (:func:`checkpoint_records`; ``"as_of"`` gives the checkpoint's time), or None.
    """
    path = f.filename
    if "ejecta" in f and "launch_time" in f["ejecta"]:
        ej, as_of = f["ejecta"], None
    elif checkpoint:
        rec = checkpoint_records(f)
        if rec is None:
            return None
        ej, prog, as_of = rec
        try:
            out = _records(f, ej, path, prog.get("surface_level"))
        finally:
            ej.file.close()
        out["as_of"] = as_of
        out["t_contact"] = prog.get("t_contact")
        return out
    else:
        ej = need(f, "ejecta", path)
    sl = float(np.asarray(ej.attrs["surface_level"]).reshape(-1)[0]) if "surface_level" in ej.attrs else None
    out = _records(f, ej, path, sl)
    out["as_of"] = as_of
    return out


def _records(f, ej, path, sl) -> dict:
    lt = np.asarray(need(ej, "launch_time", path), dtype=float)
    m = np.isfinite(lt)
    idx = np.flatnonzero(m)
    rad = np.asarray(need(f, "grains/radius", path), dtype=float)
    lv = np.asarray(need(ej, "launch_vel", path), dtype=float)[idx]
    lp = np.asarray(need(ej, "launch_pos", path), dtype=float)[idx]
    ip = np.asarray(need(ej, "initial_pos", path), dtype=float)[idx]
    sl = None if sl is None else float(sl)
    return {"id": idx, "launch_time": lt[idx], "launch_vel": lv, "launch_pos": lp,
            "initial_pos": ip, "radius": rad[idx], "surface_level": sl, "n_grains": int(lt.size)}


def ejecta_from_file(source, R=None, **fit_kw) -> dict:
    """Ejecta statistics of an impact file: speed distribution and fit (normalised with ``R``
    and /impact g when ``R`` is given) and launch-angle statistics."""
    if isinstance(source, (str, bytes)) or hasattr(source, "__fspath__"):
        with open_checked(source, kinds=("impact",)) as (f, _):
            return ejecta_from_file(f, R=R, **fit_kw)
    f = source
    imp = impact_params(f, f.filename)
    e = read_ejecta(f)
    speeds = np.linalg.norm(e["launch_vel"], axis=1)
    vol = grain_volume(e["radius"])
    dist = fit_ejecta_distribution(speeds, vol, R, imp["g"] if R is not None else None, **fit_kw)
    dist["fraction_ejected"] = e["id"].size / max(e["n_grains"], 1)
    dist["max_speed"] = float(speeds.max()) if speeds.size else None
    dist["angle"] = angle_stats(launch_angles(e["launch_vel"]))
    dist["launch_time_first"] = float(e["launch_time"].min()) if speeds.size else None
    dist["launch_time_last"] = float(e["launch_time"].max()) if speeds.size else None
    return dist
