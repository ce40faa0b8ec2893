"""Analysis of cratersim output files: one run, a set of runs, summary.json, figures, rich tables.

``analyse_run(path)`` analyses one impact file (a bed file gives its short bed summary);
``analyse_files(paths, outdir)`` analyses several, fits the pi-scaling law when at least two
impact runs have different pi_2, compares with the paper's and the experimental laws, writes
``outdir/summary.json`` (nan and inf written as null) and, when matplotlib is importable and
``plots`` is true, PNG figures in the style of the paper's Figs. 3-6.
``print_summary(summary, console)`` prints the summary as rich tables.

Definitions of every quantity: the docstrings of crater, ejecta, scaling and zmodel.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import os
from pathlib import Path

import numpy as np

from ..errors import FileFormatError
from . import crater as _crater
from . import ejecta as _ejecta
from . import scaling as _scaling
from . import zmodel as _zmodel
from .fileio import attr_float, attr_str, impact_params, need, open_checked

SUMMARY_FORMAT = "cratersim-analysis"
SUMMARY_VERSION = 1
CURVE_POINTS = 300


def jsonable(obj):
    """A copy of ``obj`` with numpy types as Python types and nan/inf as None (valid JSON)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _decimate_curve(v, V, npts=CURVE_POINTS):
    """Points of a cumulative curve, geometrically spaced in rank from its fast end."""
    v = np.asarray(v)
    V = np.asarray(V)
    n = v.size
    if n <= npts:
        return v.tolist(), V.tolist()
    k = np.unique(np.geomspace(1, n, npts).astype(np.int64))       # rank from the fast end
    idx = np.unique(np.r_[0, n - k])
    return v[idx].tolist(), V[idx].tolist()


def analyse_bed(path) -> dict:
    """Short summary of a bed file: /bed attrs, grain count and radius, measured surface."""
    from .surface import surface_points

    with open_checked(path, kinds=("bed",)) as (f, kind):
        b = need(f, "bed", path)
        out = {"path": str(path), "label": Path(os.fspath(path)).stem, "kind": "bed"}
        for k in ("surface_height", "porosity", "bulk_density", "contacts_per_grain", "settle_time",
                  "youngs_modulus_fall"):
            out[k] = attr_float(b, k, path) if k in b.attrs else None
        out["region"] = [float(v) for v in np.asarray(b.attrs["region"]).reshape(-1)] if "region" in b.attrs else None
        out["settled"] = bool(np.asarray(b.attrs["settled"]).item()) if "settled" in b.attrs else None
        rad = np.asarray(need(f, "grains/radius", path), dtype=float)
        out["n_grains"] = int(rad.size)
        out["grain_radius_mean"] = float(rad.mean()) if rad.size else None
        out["surface_height_measured"] = None
        if "snapshots" in f and "pos" in f["snapshots"] and f["snapshots/pos"].shape[0] and rad.size:
            p = np.asarray(f["snapshots/pos"][-1])
            from .fileio import box_xy_of
            box = box_xy_of(f, p, rad)
            sp = surface_points(p, rad, box, 2.0 * float(np.median(rad)),
                                gap=_crater.DEFAULT_GAP * float(np.median(rad)))
            if sp.top.size:
                out["surface_height_measured"] = float(sp.top.mean())
        out["code_version"] = attr_str(f.attrs.get("code_version", ""))
    return out


def analyse_run(path, *, zmodel=True, crater_options=None, ejecta_options=None, zmodel_options=None) -> dict:
    """Analyse one impact output file (a bed file returns :func:`analyse_bed`).

    Returns a dict: impact parameters, the crater time series with the time of maximum depth
    and the transient crater, pi_2 and pi_R of the transient radius, the ejecta launch-speed
    distribution (normalised with the transient radius) with its power-law fit and launch
    angles, and the Z-model fit.  ``*_options`` are passed to crater_timeseries,
    fit_ejecta_distribution and fit_zmodel (which by default uses the grains launched within
    the transient crater radius).
    """
    with open_checked(path) as (f, kind):
        if kind == "checkpoint":
            raise FileFormatError(f"{path}: is a checkpoint (kind 'checkpoint'); analyse the run's "
                                  f"output file instead")
    if kind == "bed":
        return analyse_bed(path)
    with open_checked(path, kinds=("impact",)) as (f, kind):
        imp = impact_params(f, path)
        n_grains = int(need(f, "grains/radius", path).shape[0])
        n_snap = int(need(f, "snapshots/time", path).shape[0])
        cs = _crater.crater_timeseries(f, **(crater_options or {}))
        R = cs["transient"]["radius"]
        Rf = float(R) if R is not None and np.isfinite(R) and R > 0 else None
        tc = imp["t_contact"]
        for key in ("max_depth", "transient"):
            t = cs[key]["time"]
            cs[key]["time_since_contact"] = (t - tc) if (t is not None and np.isfinite(tc)) else None
        pi2 = float(_scaling.pi_2(imp["g"], imp["radius"], imp["velocity"]))
        piR = float(_scaling.pi_R(Rf, imp["bulk_density"], imp["mass"])) if Rf else None
        dist = zfit = None
        notes = []
        if "ejecta" in f and "launch_time" in f["ejecta"]:
            ej = _ejecta.read_ejecta(f)
            speeds = np.linalg.norm(ej["launch_vel"], axis=1)
            vol = _ejecta.grain_volume(ej["radius"])
            dist = _ejecta.fit_ejecta_distribution(speeds, vol, Rf, imp["g"] if Rf else None,
                                                   **(ejecta_options or {}))
            dist["v"], dist["V"] = _decimate_curve(dist["v"], dist["V"])
            dist["fraction_ejected"] = ej["id"].size / max(n_grains, 1)
            dist["max_speed"] = float(speeds.max()) if speeds.size else None
            dist["angle"] = _ejecta.angle_stats(_ejecta.launch_angles(ej["launch_vel"]))
            level = ej["surface_level"] if ej["surface_level"] is not None else imp["surface_height"]
            if zmodel:
                zopt = {"x_max": Rf, **(zmodel_options or {})}
                zfit = _zmodel.fit_zmodel(ej["initial_pos"], ej["launch_pos"], imp["impact_point"], level,
                                          **zopt).to_dict()
        else:
            notes.append("no /ejecta records (an unfinished run?): ejecta and Z-model skipped")
        code_version = attr_str(f.attrs.get("code_version", ""))
    label = Path(os.fspath(path)).stem
    return {
        "path": str(path), "label": label, "kind": "impact", "code_version": code_version,
        "n_grains": n_grains, "n_snapshots": n_snap,
        "impact": imp,
        "crater": cs,
        "transient_radius": Rf,
        "transient_depth": cs["transient"]["depth"],
        "max_depth": cs["max_depth"]["depth"],
        "t_max_depth": cs["max_depth"]["time_since_contact"] if cs["max_depth"]["time_since_contact"] is not None
        else cs["max_depth"]["time"],
        "pi_2": pi2, "pi_R": piR,
        "ejecta": dist,
        "zmodel": zfit,
        "notes": notes,
    }


def _unique_labels(items):
    seen = {}
    for it in items:
        base = it["label"]
        n = seen.get(base, 0)
        seen[base] = n + 1
        if n:
            it["label"] = f"{base}_{n + 1}"


def scaling_summary(runs) -> dict:
    """pi-scaling fit over the impact runs (when >= 2 distinct pi_2) and the law comparison."""
    pi2 = np.array([r["pi_2"] if r["pi_R"] is not None else np.nan for r in runs], dtype=float)
    piR = np.array([r["pi_R"] if r["pi_R"] is not None else np.nan for r in runs], dtype=float)
    ok = np.isfinite(pi2) & np.isfinite(piR)
    fit = None
    note = None
    if ok.sum() >= 2 and np.unique(pi2[ok]).size >= 2:
        fit = _scaling.fit_pi_scaling(pi2[ok], piR[ok])
        if fit.n == 2:
            note = "two runs: the line is exact, its uncertainties are undefined"
    elif ok.sum() >= 1:
        note = "the pi-scaling fit needs at least two runs with different pi_2"
    else:
        note = "no run with a measured transient crater radius"
    return {
        "pi_2": pi2.tolist(), "pi_R": piR.tolist(), "labels": [r["label"] for r in runs],
        "fit": fit.to_dict() if fit is not None else None,
        "comparison": _scaling.compare_laws(pi2, piR, fit),
        "paper": dict(_scaling.PAPER_LAW),
        "experiments": [dict(l) for l in _scaling.EXPERIMENTAL_LAWS],
        "note": note,
    }


def analyse_files(paths, outdir, plots=True) -> dict:
    """Analyse files (impact runs and beds), write ``outdir/summary.json`` and figures.

    Every file is checked first (FileFormatError for a missing, foreign or checkpoint file,
    before anything is written).  Returns the summary dict (as written, nan as None).
    """
    paths = [Path(os.fspath(p)) for p in paths]
    if not paths:
        raise ValueError("no files to analyse")
    kinds = []
    for p in paths:
        with open_checked(p) as (f, kind):
            pass
        if kind == "checkpoint":
            raise FileFormatError(f"{p}: is a checkpoint (kind 'checkpoint'); analyse the run's "
                                  f"output file instead")
        kinds.append(kind)
    out = Path(os.fspath(outdir))
    out.mkdir(parents=True, exist_ok=True)
    items = [analyse_bed(p) if k == "bed" else analyse_run(p) for p, k in zip(paths, kinds)]
    _unique_labels(items)
    runs = [it for it in items if it["kind"] == "impact"]
    beds = [it for it in items if it["kind"] == "bed"]
    from .. import __version__
    summary = {
        "format": SUMMARY_FORMAT, "format_version": SUMMARY_VERSION, "code_version": __version__,
        "created": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "files": [{"path": str(p), "kind": k, "label": it["label"]} for p, k, it in zip(paths, kinds, items)],
        "runs": runs, "beds": beds,
        "scaling": scaling_summary(runs) if runs else None,
        "figures": [], "notes": [f"{it['label']}: {n}" for it in items for n in it.get("notes") or []],
    }
    if plots:
        try:
            from . import plots as _plots
            summary["figures"] = _plots.make_figures(summary, out)
        except ImportError as exc:
            summary["notes"].append(f"figures skipped: matplotlib is not available ({exc})")
    summary = jsonable(summary)
    tmp = out / "summary.json.tmp"
    with open(tmp, "w") as fh:
        json.dump(summary, fh, indent=1, allow_nan=False)
        fh.write("\n")
    os.replace(tmp, out / "summary.json")
    return summary


def _fmt(v, fmt="{:.3g}", scale=1.0):
    if v is None:
        return "-"
    try:
        x = float(v) * scale
    except (TypeError, ValueError):
        return str(v)
    return fmt.format(x) if math.isfinite(x) else "-"


def _pm(v, e, fmt="{:.3g}"):
    if v is None:
        return "-"
    return _fmt(v, fmt) + (f" ± {_fmt(e, fmt)}" if e is not None and math.isfinite(float(e)) else "")


def print_summary(summary, console) -> None:
    """Print a summary (from analyse_files or analyse_run) as rich tables on ``console``."""
    from rich.table import Table

    if "runs" not in summary:                      # a single analyse_run / analyse_bed dict
        summary = jsonable({"runs": [summary] if summary.get("kind") == "impact" else [],
                            "beds": [summary] if summary.get("kind") == "bed" else [], "scaling": None})
    runs, beds = summary.get("runs") or [], summary.get("beds") or []
    if runs:
        t = Table(title="Impact runs (transient crater = largest radius; times after contact)")
        for c in ("run", "U m/s", "a mm", "R_tr cm", "depth max cm", "t(max depth) ms", "pi_2", "pi_R",
                  "ejecta", "V(>v) exponent", "angle deg", "Z", "z_c / a"):
            t.add_column(c, justify="left" if c == "run" else "right")
        for r in runs:
            imp = r.get("impact") or {}
            ej = r.get("ejecta") or {}
            zm = r.get("zmodel") or {}
            a = imp.get("radius")
            t.add_row(r["label"], _fmt(imp.get("velocity"), "{:.0f}"), _fmt(a, "{:.2f}", 1e3),
                      _fmt(r.get("transient_radius"), "{:.2f}", 1e2), _fmt(r.get("max_depth"), "{:.2f}", 1e2),
                      _fmt(r.get("t_max_depth"), "{:.1f}", 1e3), _fmt(r.get("pi_2"), "{:.3e}"),
                      _fmt(r.get("pi_R"), "{:.3f}"), str(ej.get("n_ejecta", "-")),
                      _pm(ej.get("e"), ej.get("e_err"), "{:.2f}"),
                      _fmt((ej.get("angle") or {}).get("mean"), "{:.1f}"), _fmt(zm.get("Z"), "{:.2f}"),
                      _fmt(zm.get("depth") / a if zm.get("depth") is not None and a else None, "{:.2f}"))
        console.print(t)
    sc = summary.get("scaling")
    if sc:
        t = Table(title="pi-scaling  pi_R = K pi_2^(-beta)" + (f"  ({sc['note']})" if sc.get("note") else ""))
        for c in ("law", "K", "beta", "rms ln(pi_R / law)", "reference"):
            t.add_column(c, justify="left" if c in ("law", "reference") else "right")
        for row in sc.get("comparison") or []:
            t.add_row(row["name"], _pm(row["K"], row.get("K_err")), _pm(row["beta"], row.get("beta_err")),
                      _fmt(row.get("rms_log_dev"), "{:.3f}"), row.get("reference", ""))
        console.print(t)
    if beds:
        t = Table(title="Beds")
        for c in ("bed", "grains", "surface height cm", "porosity", "bulk density kg/m^3",
                  "contacts/grain", "settled"):
            t.add_column(c, justify="left" if c == "bed" else "right")
        for b in beds:
            t.add_row(b["label"], str(b.get("n_grains", "-")), _fmt(b.get("surface_height"), "{:.3f}", 1e2),
                      _fmt(b.get("porosity"), "{:.3f}"), _fmt(b.get("bulk_density"), "{:.0f}"),
                      _fmt(b.get("contacts_per_grain"), "{:.2f}"), str(b.get("settled", "-")))
        console.print(t)
    for fig in summary.get("figures") or []:
        console.print(f"figure: {fig}")
    for note in summary.get("notes") or []:
        console.print(f"note: {note}")
