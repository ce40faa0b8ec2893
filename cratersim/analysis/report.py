"""Analysis of cratersim output files: one run, a set of runs, summaries, figures, rich tables.

``analyse_run(path)`` analyses one impact file (a bed file gives its short bed summary);
``analyse_files(paths, outdir)`` analyses several (HDF5 outputs, or the JSON summaries an
earlier analysis wrote, or both), fits the pi-scaling law when at least two complete impact
runs have different pi_2, compares with the paper's and the experimental laws, and writes

* ``outdir/<label>.json`` per run (format "cratersim-run"): everything about that run, its
  provenance (``run_info``: deck, command, wall time, particle-steps, machine), its status
  (complete or partial) and the compact figure data of :mod:`cratersim.analysis.figdata`,
  so that its figures can be drawn again from it alone;
* ``outdir/summary.json`` (format "cratersim-analysis"): all runs (without their figure data,
  which stays in the per-run files), beds, the scaling fit, the figures (nan and inf as null);
* PNG figures in the style of the paper's Figs. 2-6 (when matplotlib is importable and
  ``plots`` is true) and the reproduction page (:mod:`cratersim.analysis.page`).

Given JSON summaries instead of HDF5 files it rebuilds all of these from the summaries alone.
``print_summary(summary, console)`` prints the summary as rich tables.

Provenance.  From the file's root attributes (deck, code_version, created; complete,
wall_time, steps, final_time, energy_error, written when the stage reached its end; command,
hostname, cores when a stage records them) and, where the file lacks them, from a sidecar
``RUN.info.json`` beside ``RUN.h5`` (keys command, hostname, cores, machine, group, note).

Run groups.  A run's ``group`` is the sidecar's ``group``, else the file stem without a seed
suffix (``_seed2``, ``-seed2``, ``_s2``): the repeats of one setup on other bed seeds share it.
The scatter of a group is the sample standard deviation over its complete runs whose decks
agree in everything but the seed, the bed file, the title and the output settings.

Partial runs.  A run is partial when its file lacks the root attribute ``complete`` (stopped by
``--until``, or still running), or when it ends (last snapshot after contact) short of 0.95
times the transient-crater time expected for it (the paper's 40 ms scaled by
:func:`cratersim.analysis.paper.time_scale`) while its crater radius is still at its largest
in one of the last two snapshots.  Partial runs are labelled so in tables, figures and the
page, and stay out of the scaling fit and the group means unless a group has no complete run.

Definitions of every quantity: the docstrings of crater, ejecta, scaling, zmodel and paper.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import re
from pathlib import Path

import numpy as np

from ..errors import FileFormatError
from . import crater as _crater
from . import ejecta as _ejecta
from . import figdata as _figdata
from . import paper as _paper
from . import scaling as _scaling
from . import zmodel as _zmodel
from .fileio import attr_float, attr_str, impact_params, need, open_checked
from .page import default_page
from .quantities import QUANTITIES, is_partial, run_quantities

SUMMARY_FORMAT = "cratersim-analysis"
RUN_FORMAT = "cratersim-run"
SUMMARY_VERSION = 2
CURVE_POINTS = 300
SEED_SUFFIX = re.compile(r"([_-]seed\d+|_s\d+)$")
#: deck keys that may differ between the seeds of one setup
SEED_KEYS = (("title",), ("particles", "seed"), ("impact", "bed"), ("output",))


def jsonable(obj):
    """A copy of ``obj`` with numpy types as Python types and nan/inf as None (valid JSON)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        if obj and all(type(v) is float or type(v) is int for v in obj):    # fast path: figure data
            a = np.asarray(obj, dtype=float)
            if np.isfinite(a).all():
                return list(obj)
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
        created = attr_str(f.attrs.get("created", ""))
    out["run_id"] = hashlib.sha1(f"bed|{created}|{out['n_grains']}|{out['label']}".encode()).hexdigest()[:12]
    return out


def _attr(f, name, conv):
    if name not in f.attrs:
        return None
    try:
        v = np.asarray(f.attrs[name])
        return conv(v.reshape(-1)[0] if v.shape else v.item()) if conv is not str else attr_str(f.attrs[name])
    except (TypeError, ValueError, IndexError):
        return None


def _deck_get(deck, *keys):
    d = deck
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def deck_info(text) -> dict:
    """The deck keys the reports show (title, contact, seed, time.end, box), and the hash of the
    deck without the keys seeds of one setup may differ in (SEED_KEYS)."""
    import tomllib

    try:
        deck = tomllib.loads(text) if text else {}
    except tomllib.TOMLDecodeError:
        deck = {}
    core = json.loads(json.dumps(deck, default=str))
    for keys in SEED_KEYS:
        d = core
        for k in keys[:-1]:
            d = d.get(k, {}) if isinstance(d, dict) else {}
        if isinstance(d, dict):
            d.pop(keys[-1], None)
    return {
        "title": _deck_get(deck, "title") or "",
        "restitution": _deck_get(deck, "contact", "restitution"),
        "friction": _deck_get(deck, "contact", "friction"),
        "damping": _deck_get(deck, "contact", "damping"),
        "wall_restitution": _deck_get(deck, "walls", "restitution"),
        "seed": _deck_get(deck, "particles", "seed"),
        "time_end": _deck_get(deck, "time", "end"),
        "box_size": _deck_get(deck, "box", "size"),
        "setup_hash": hashlib.sha1(json.dumps(core, sort_keys=True).encode()).hexdigest()[:12] if deck else None,
    }


def sidecar_of(path) -> Path:
    """``RUN.info.json`` beside ``RUN.h5``."""
    p = Path(os.fspath(path))
    return p.with_name(p.stem + ".info.json")


def read_sidecar(path) -> dict:
    p = sidecar_of(path)
    if not p.exists():
        return {}
    try:
        d = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise FileFormatError(f"{p}: not a readable JSON object ({exc})") from None
    if not isinstance(d, dict):
        raise FileFormatError(f"{p}: expected a JSON object with keys command, hostname, cores, group, note")
    return d


def run_info(f, path, n_grains) -> dict:
    """Provenance of one output file (module docstring: Provenance)."""
    side = read_sidecar(path)
    deck_text = attr_str(f.attrs["deck"]) if "deck" in f.attrs else ""
    steps = _attr(f, "steps", int)
    cmd = _attr(f, "command", str) or side.get("command")
    if isinstance(cmd, (list, tuple)):
        import shlex
        cmd = " ".join(shlex.quote(str(c)) for c in cmd)
    host = _attr(f, "hostname", str) or side.get("hostname")
    cores = _attr(f, "cores", int) or side.get("cores")
    machine = side.get("machine")
    if not machine and (host or cores):
        machine = ", ".join(x for x in (host, f"{cores} cores" if cores else None) if x)
    info = {
        "file": Path(os.fspath(path)).name,
        "complete": bool(_attr(f, "complete", bool)),
        "wall_time": _attr(f, "wall_time", float),
        "steps": steps,
        "particle_steps": steps * n_grains if steps is not None else None,
        "final_time": _attr(f, "final_time", float),
        "energy_error": _attr(f, "energy_error", float),
        "created": _attr(f, "created", str) or "",
        "code_version": _attr(f, "code_version", str) or "",
        "command": cmd or None,
        "hostname": host or None,
        "cores": cores or None,
        "machine": machine or None,
        "note": side.get("note"),
        "group": side.get("group"),
        "deck": deck_text,
        "deck_info": deck_info(deck_text),
        "sidecar": sidecar_of(path).name if side else None,
    }
    return info


def estimate_contact(f, imp):
    """Time when the projectile's lowest point first reaches the surface level, interpolated in
    /projectile (None without a trajectory that reaches it)."""
    if "projectile" not in f or "time" not in f["projectile"] or "pos" not in f["projectile"]:
        return None
    t = np.asarray(f["projectile/time"], dtype=float)
    p = np.asarray(f["projectile/pos"], dtype=float)
    if t.size == 0 or p.ndim != 2:
        return None
    h = p[:, 2] - imp["radius"] - imp["surface_height"]              # height of its lowest point
    below = np.flatnonzero(h <= 0)
    if below.size == 0:
        return None
    i = int(below[0])
    if i == 0 or h[i - 1] == h[i]:
        return float(t[i])
    return float(t[i - 1] + (t[i] - t[i - 1]) * h[i - 1] / (h[i - 1] - h[i]))


def run_status(run) -> dict:
    """Complete or partial (module docstring: Partial runs)."""
    imp = run["impact"]
    cs = run["crater"]
    t = np.asarray(cs["time"], dtype=float)
    tsc = cs.get("time_since_contact")
    ts = np.asarray(tsc, dtype=float) if tsc is not None else t - t[0]
    end = float(ts[-1]) if ts.size else float("nan")
    k = _paper.time_scale(imp)
    expected = k * _paper.T_TRANSIENT if np.isfinite(k) else float("nan")
    complete_attr = bool((run.get("run_info") or {}).get("complete"))
    j = cs["transient"]["index"]
    growing = j is None or j >= ts.size - 2
    short = bool(np.isfinite(expected) and end < _paper.PARTIAL_TOLERANCE * expected)
    reasons = []
    if not complete_attr:
        reasons.append("the run did not reach its end (no root attribute 'complete': stopped by --until, "
                       "or still running)")
    if short and growing:
        reasons.append(f"it ends {1e3 * end:.1f} ms after contact, short of the transient crater (expected at "
                       f"about {1e3 * expected:.1f} ms), with the crater still at its widest at the end")
    return {"partial": bool(reasons), "reason": "; ".join(reasons), "end_time": end,
            "expected_transient_time": expected, "time_scale": k, "still_growing": bool(growing)}


def run_group(label, info) -> str:
    g = (info or {}).get("group")
    return str(g) if g else (SEED_SUFFIX.sub("", label) or label)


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
        info = run_info(f, path, n_grains)
        porosity = attr_float(f["bed"], "porosity", path) if "bed" in f and "porosity" in f["bed"].attrs else None
        n_snap = int(need(f, "snapshots/time", path).shape[0])
        notes = []
        cs = _crater.crater_timeseries(f, **(crater_options or {}))
        R = cs["transient"]["radius"]
        Rf = float(R) if R is not None and np.isfinite(R) and R > 0 else None
        ej = _ejecta.read_ejecta(f, checkpoint=True)
        if not np.isfinite(imp["t_contact"]) and ej is not None and ej.get("t_contact") is not None:
            # a partial run: /impact t_contact is written at the end; its checkpoint has it
            imp["t_contact"] = float(ej["t_contact"])
            cs["time_since_contact"] = (np.asarray(cs["time"]) - imp["t_contact"]).tolist()
            notes.append(f"/impact t_contact not recorded (an unfinished run): contact at "
                         f"{imp['t_contact']:.6g} s from its checkpoint")
        if not np.isfinite(imp["t_contact"]):
            # a partial run without a checkpoint: estimate the contact from /projectile
            tce = estimate_contact(f, imp)
            if tce is not None:
                imp["t_contact"] = tce
                imp["t_contact_estimated"] = True
                cs["time_since_contact"] = (np.asarray(cs["time"]) - tce).tolist()
                notes.append(f"/impact t_contact not recorded (an unfinished run): contact estimated at "
                             f"{tce:.6g} s from /projectile (first z - a <= the surface level)")
        tc = imp["t_contact"]
        for key in ("max_depth", "transient"):
            t = cs[key]["time"]
            cs[key]["time_since_contact"] = (t - tc) if (t is not None and np.isfinite(tc)) else None
        pi2 = float(_scaling.pi_2(imp["g"], imp["radius"], imp["velocity"]))
        piR = float(_scaling.pi_R(Rf, imp["bulk_density"], imp["mass"])) if Rf else None
        dist = zfit = zpts = None
        if ej is not None:
            if ej["as_of"] is not None:
                notes.append(f"no /ejecta (an unfinished run): ejecta as of its checkpoint at "
                             f"t = {ej['as_of']:.6g} s ({Path(str(path)).name}.ckpt)")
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
            zpts = _figdata.zmodel_points(ej, imp, level, Rf)
        else:
            notes.append("no /ejecta records (an unfinished run?): ejecta and Z-model skipped")
        lt = None
        if ej is not None:
            lt = np.full(n_grains, np.nan)
            lt[ej["id"]] = ej["launch_time"]
        sections = _figdata.cross_sections(f, imp, tc, launch_time=lt)
        code_version = attr_str(f.attrs.get("code_version", ""))
    label = Path(os.fspath(path)).stem
    from .. import __version__
    run = {
        "path": str(path), "label": label, "kind": "impact", "code_version": code_version,
        "analysed_with": __version__,
        "run_id": hashlib.sha1(f"{info['created']}|{n_grains}|{info['deck']}|{label}".encode()).hexdigest()[:12],
        "group": run_group(label, info),
        "n_grains": n_grains, "n_snapshots": n_snap,
        "impact": imp,
        "crater": cs,
        "transient_radius": Rf,
        "transient_depth": cs["transient"]["depth"],
        "max_depth": cs["max_depth"]["depth"],
        "t_max_depth": cs["max_depth"]["time_since_contact"] if cs["max_depth"]["time_since_contact"] is not None
        else cs["max_depth"]["time"],
        "pi_2": pi2, "pi_R": piR,
        "porosity": porosity,
        "ejecta": dist,
        "zmodel": zfit,
        "run_info": info,
        "notes": notes,
        "figure_data": {"sections": sections, "zmodel": zpts},
    }
    run["status"] = run_status(run)
    if run["status"]["partial"]:
        run["notes"].append("PARTIAL run: " + run["status"]["reason"])
    return run


def _unique_labels(items):
    seen = {}
    for it in items:
        base = it["label"]
        n = seen.get(base, 0)
        seen[base] = n + 1
        if n:
            it["label"] = f"{base}_{n + 1}"


def scaling_summary(runs) -> dict:
    """pi-scaling fit over the complete impact runs (when >= 2 distinct pi_2; partial runs are
    shown but not fitted: their radius is a lower bound) and the law comparison."""
    pi2 = np.array([r["pi_2"] if r["pi_R"] is not None else np.nan for r in runs], dtype=float)
    piR = np.array([r["pi_R"] if r["pi_R"] is not None else np.nan for r in runs], dtype=float)
    partial = np.array([is_partial(r) for r in runs], dtype=bool)
    ok = np.isfinite(pi2) & np.isfinite(piR) & ~partial
    fit = None
    note = None
    if ok.sum() >= 2 and np.unique(pi2[ok]).size >= 2:
        fit = _scaling.fit_pi_scaling(pi2[ok], piR[ok])
        if fit.n == 2:
            note = "two runs: the line is exact, its uncertainties are undefined"
    elif ok.sum() >= 1:
        note = "the pi-scaling fit needs at least two complete runs with different pi_2"
    elif (np.isfinite(pi2) & np.isfinite(piR)).any():
        note = "no complete run with a measured transient crater radius (partial runs are not fitted)"
    else:
        note = "no run with a measured transient crater radius"
    if partial.any() and fit is not None:
        note = ((note + "; ") if note else "") + f"{int(partial.sum())} partial run(s) shown, not fitted"
    return {
        "pi_2": pi2.tolist(), "pi_R": piR.tolist(), "labels": [r["label"] for r in runs],
        "partial": partial.tolist(),
        "fit": fit.to_dict() if fit is not None else None,
        "comparison": _scaling.compare_laws(pi2[ok], piR[ok], fit),
        "paper": dict(_scaling.PAPER_LAW),
        "experiments": [dict(l) for l in _scaling.EXPERIMENTAL_LAWS],
        "note": note,
    }


def group_summary(runs) -> list[dict]:
    """Run groups (module docstring): members, the runs used (complete ones, else all, marked
    partial), per quantity the mean, the scatter (sample std over the used runs of one setup,
    None with a reason otherwise) and the number of values."""
    order, members = [], {}
    for r in runs:
        g = r.get("group") or r["label"]
        if g not in members:
            order.append(g)
            members[g] = []
        members[g].append(r)
    out = []
    for g in order:
        rs = members[g]
        used = [r for r in rs if not is_partial(r)] or rs
        partial = all(is_partial(r) for r in used)
        hashes = {((r.get("run_info") or {}).get("deck_info") or {}).get("setup_hash") for r in used}
        same = len(hashes) == 1
        stats = {}
        for key, *_ in QUANTITIES:
            vals = [run_quantities(r)[key] for r in used]
            vals = [float(v) for v in vals if v is not None and math.isfinite(float(v))]
            mean = float(np.mean(vals)) if vals else None
            if len(vals) >= 2 and same:
                std, why = float(np.std(vals, ddof=1)), None
            elif len(vals) >= 2:
                std, why = None, "n/a (the runs differ in more than the seed)"
            else:
                std, why = None, "n/a (one seed)"
            stats[key] = {"mean": mean, "std": std, "scatter_note": why, "n": len(vals)}
        first = used[0]
        out.append({"group": g, "runs": [r["label"] for r in rs], "used": [r["label"] for r in used],
                    "partial": partial, "same_setup": same, "impact": first["impact"],
                    "pi_2": first["pi_2"], "matches_paper_run": _paper.matches_paper_run(first["impact"]),
                    "stats": stats})
    return out


# ---- JSON summaries ---------------------------------------------------------------------------

def dumps(obj, indent=1, _level=0) -> str:
    """JSON text with dicts and lists of containers indented and lists of numbers/strings on one
    line (the figure data stays compact).  ``obj`` must be jsonable (no nan)."""
    pad = " " * (indent * (_level + 1))
    end = " " * (indent * _level)
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        items = [f"{pad}{json.dumps(str(k))}: {dumps(v, indent, _level + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + end + "}"
    if isinstance(obj, list):
        if not obj:
            return "[]"
        if all(not isinstance(v, (dict, list)) for v in obj):
            return json.dumps(obj, separators=(",", ":"), allow_nan=False)
        return "[\n" + ",\n".join(pad + dumps(v, indent, _level + 1) for v in obj) + "\n" + end + "]"
    return json.dumps(obj, allow_nan=False)


def _write_json(path, obj):
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as fh:
        fh.write(dumps(obj))
        fh.write("\n")
    os.replace(tmp, path)


def run_file_name(label) -> str:
    return f"{label}.json"


def load_summary_file(path) -> list[dict]:
    """The runs and beds of a JSON summary: a per-run file ("cratersim-run") or a combined
    summary ("cratersim-analysis", whose runs take their figure data from the per-run files it
    names, where those exist beside it).  FileFormatError for anything else."""
    p = Path(os.fspath(path))
    if not p.exists():
        raise FileFormatError(f"{p}: no such file")
    try:
        d = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise FileFormatError(f"{p}: not a readable JSON summary ({exc})") from None
    fmt = d.get("format") if isinstance(d, dict) else None
    if fmt not in (RUN_FORMAT, SUMMARY_FORMAT):
        raise FileFormatError(f"{p}: not a cratersim summary (format = {fmt!r}, expected {RUN_FORMAT!r} "
                              f"or {SUMMARY_FORMAT!r})")
    ver = d.get("format_version")
    if not isinstance(ver, int) or ver > SUMMARY_VERSION:
        raise FileFormatError(f"{p}: summary format version {ver!r} is not one this cratersim reads "
                              f"(<= {SUMMARY_VERSION})")
    if fmt == RUN_FORMAT:
        item = d.get("run")
        if not isinstance(item, dict) or item.get("kind") not in ("impact", "bed"):
            raise FileFormatError(f"{p}: a {RUN_FORMAT!r} file without a run")
        return [item]
    items = []
    for r in list(d.get("runs") or []) + list(d.get("beds") or []):
        name = r.pop("summary_file", None)
        q = p.parent / name if name else None
        if q is not None and q.exists() and q.resolve() != p.resolve():
            try:
                sub = load_summary_file(q)
                if sub and sub[0].get("run_id") == r.get("run_id"):
                    r = sub[0]
            except FileFormatError:
                pass
        items.append(r)
    return items


def _input_kind(p) -> str:
    if p.suffix.lower() == ".json":
        load_summary_file(p)
        return "json"
    with open_checked(p) as (f, kind):
        pass
    if kind == "checkpoint":
        raise FileFormatError(f"{p}: is a checkpoint (kind 'checkpoint'); analyse the run's "
                              f"output file instead")
    return kind


def _dedupe(items):
    """One item per run_id (a run given both as its own file and in a combined summary): the
    one with figure data wins."""
    out, where = [], {}
    for it in items:
        rid = it.get("run_id") or (it.get("kind"), it.get("label"), it.get("path"))
        if rid in where:
            k = where[rid]
            if "figure_data" not in out[k] and "figure_data" in it:
                out[k] = it
            continue
        where[rid] = len(out)
        out.append(it)
    return out


def analyse_files(paths, outdir, plots=True, page=True) -> dict:
    """Analyse files (impact runs, beds, JSON summaries), write the per-run summaries,
    ``outdir/summary.json``, the figures and the reproduction page (``page``: its path, True
    for :func:`default_page`, False for none).

    Every input is checked first (FileFormatError for a missing, foreign or checkpoint file or a
    foreign JSON file, before anything is written).  Returns the summary dict (as written).
    """
    paths = [Path(os.fspath(p)) for p in paths]
    if not paths:
        raise ValueError("no files to analyse")
    kinds = [_input_kind(p) for p in paths]
    out = Path(os.fspath(outdir))
    items, files = [], []
    for p, k in zip(paths, kinds):
        if k == "json":
            got = load_summary_file(p)
        elif k == "bed":
            got = [analyse_bed(p)]
        else:
            got = [analyse_run(p)]
        items.extend(got)
        files.append({"path": str(p), "kind": k, "labels": [it["label"] for it in got]})
    items = _dedupe(items)
    for it in items:
        if it["label"] == "summary":
            it["label"] = "summary_run"
    _unique_labels(items)
    out.mkdir(parents=True, exist_ok=True)
    runs = [it for it in items if it["kind"] == "impact"]
    beds = [it for it in items if it["kind"] == "bed"]
    for r in runs:
        r.setdefault("group", r["label"])
        r["status"] = run_status(r)          # the rules of this version, also for loaded summaries
    from .. import __version__
    summary = {
        "format": SUMMARY_FORMAT, "format_version": SUMMARY_VERSION, "code_version": __version__,
        "created": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "files": [{"path": f["path"], "kind": f["kind"], "label": ", ".join(f["labels"])} for f in files],
        "runs": runs, "beds": beds,
        "scaling": scaling_summary(runs) if runs else None,
        "groups": group_summary(runs) if runs else [],
        "figures": [], "page": None,
        "notes": [f"{it['label']}: {n}" for it in items for n in it.get("notes") or []],
    }
    if plots:
        try:
            from . import plots as _plots
            summary["figures"] = _plots.make_figures(summary, out)
        except ImportError as exc:
            summary["notes"].append(f"figures skipped: matplotlib is not available ({exc})")
    summary = jsonable(summary)
    for it in summary["runs"] + summary["beds"]:
        _write_json(out / run_file_name(it["label"]),
                    {"format": RUN_FORMAT, "format_version": SUMMARY_VERSION, "run": it})
    if page:
        from . import page as _page
        pp = default_page(out) if page is True else Path(os.fspath(page))
        _page.write_page(summary, out, pp)
        summary["page"] = str(pp)
    for it in summary["runs"]:
        it.pop("figure_data", None)
        it["summary_file"] = run_file_name(it["label"])
    for it in summary["beds"]:
        it["summary_file"] = run_file_name(it["label"])
    _write_json(out / "summary.json", summary)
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
    """Print a summary (from analyse_files or analyse_run) as rich tables on ``console``; at a
    width too narrow for a table, one key/value block per run (cratersim.console.fit_tables)."""
    from ..console import print_table

    if "runs" not in summary:                      # a single analyse_run / analyse_bed dict
        summary = jsonable({"runs": [summary] if summary.get("kind") == "impact" else [],
                            "beds": [summary] if summary.get("kind") == "bed" else [], "scaling": None})
    runs, beds = summary.get("runs") or [], summary.get("beds") or []
    if runs:
        cols = ("run", "U m/s", "a mm", "R_tr cm", "depth max cm", "t(max depth) ms", "pi_2", "pi_R",
                "ejecta", "V(>v) exponent", "angle deg", "Z", "z_c / a", "status")
        rows = []
        for r in runs:
            imp = r.get("impact") or {}
            ej = r.get("ejecta") or {}
            zm = r.get("zmodel") or {}
            a = imp.get("radius")
            rows.append((r["label"], _fmt(imp.get("velocity"), "{:.0f}"), _fmt(a, "{:.2f}", 1e3),
                         _fmt(r.get("transient_radius"), "{:.2f}", 1e2), _fmt(r.get("max_depth"), "{:.2f}", 1e2),
                         _fmt(r.get("t_max_depth"), "{:.1f}", 1e3), _fmt(r.get("pi_2"), "{:.3e}"),
                         _fmt(r.get("pi_R"), "{:.3f}"), str(ej.get("n_ejecta", "-")),
                         _pm(ej.get("e"), ej.get("e_err"), "{:.2f}"),
                         _fmt((ej.get("angle") or {}).get("mean"), "{:.1f}"), _fmt(zm.get("Z"), "{:.2f}"),
                         _fmt(zm.get("depth") / a if zm.get("depth") is not None and a else None, "{:.2f}"),
                         "PARTIAL" if is_partial(r) else ("complete" if r.get("status") else "-")))
        print_table(console, "Impact runs (transient crater = largest radius; times after contact)", cols, rows,
                    ["left" if c == "run" else "right" for c in cols])
    sc = summary.get("scaling")
    if sc:
        cols = ("law", "K", "beta", "rms ln(pi_R / law)", "reference")
        rows = [(row["name"], _pm(row["K"], row.get("K_err")), _pm(row["beta"], row.get("beta_err")),
                 _fmt(row.get("rms_log_dev"), "{:.3f}"), row.get("reference", ""))
                for row in sc.get("comparison") or []]
        print_table(console, "pi-scaling  pi_R = K pi_2^(-beta)" + (f"  ({sc['note']})" if sc.get("note") else ""),
                    cols, rows, ["left" if c in ("law", "reference") else "right" for c in cols])
    if beds:
        cols = ("bed", "grains", "surface height cm", "porosity", "bulk density kg/m^3", "contacts/grain",
                "settled")
        rows = [(b["label"], str(b.get("n_grains", "-")), _fmt(b.get("surface_height"), "{:.3f}", 1e2),
                 _fmt(b.get("porosity"), "{:.3f}"), _fmt(b.get("bulk_density"), "{:.0f}"),
                 _fmt(b.get("contacts_per_grain"), "{:.2f}"), str(b.get("settled", "-")))
                for b in beds]
        print_table(console, "Beds", cols, rows, ["left" if c == "bed" else "right" for c in cols])
    for fig in summary.get("figures") or []:
        console.print(f"figure: {fig}")
    for note in summary.get("notes") or []:
        console.print(f"note: {note}")
