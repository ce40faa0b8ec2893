"""PNG figures in the style of the paper's Figs. 3-6 (matplotlib, imported here only).

Only :mod:`cratersim.analysis.report` imports this module, and only when figures are asked
for; matplotlib is driven through its object API (Figure + Agg canvas), never pyplot, so no
global state or display is touched.

* ``<run>_cross_sections.png`` (Fig. 3): grains whose centre lies within ``slab`` (default
  2 grain radii) of the vertical x-z plane through the impact point, drawn at true size at
  four snapshot times (early = nearest to 20 % of the time to maximum depth, maximum depth,
  transient crater, last; distinct, filled with evenly spaced snapshots); the bed coloured in
  bands of 10 grain radii of initial depth, grains launched by then in orange, the projectile
  in grey.
* ``<run>_crater.png``: crater radius and depth against time since contact.
* ``<run>_zmodel.png`` (Fig. 6): initial positions of the ejecta (signed horizontal distance
  from the impact axis, sign of x - x_impact, against height below the surface, both over R;
  shown out to 1.3 R), coloured by launch distance x / R; Z = 3 streamlines with the flow
  centre at the surface (dashed) and the fitted Z-model (solid) ending at x / R = 0.2 ... 1.0.
* ``pi_scaling.png`` (Fig. 4): pi_2 - pi_R, runs, fit, paper and experimental laws.
* ``ejecta_velocity.png`` (Fig. 5): V(>v)/R^3 against v/sqrt(gR) per run with its fit.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _figure(w=6.4, h=4.8):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h))
    FigureCanvasAgg(fig)
    return fig


def _adjust(fig):
    # fixed margins: tight_layout costs more than the drawing itself
    fig.subplots_adjust(left=0.14, right=0.96, bottom=0.12, top=0.92)


def _save(fig, path):
    fig.savefig(str(path), dpi=110)
    return str(path)


def _pick_snapshots(run, k=4):
    cs = run["crater"]
    t = np.asarray(cs["time"], dtype=float)
    S = t.size
    if S == 0:
        return []
    tc = run["impact"].get("t_contact")
    t0 = tc if tc is not None and np.isfinite(tc) else t[0]
    idx = []
    i_d = cs["max_depth"]["index"]
    i_t = cs["transient"]["index"]
    if i_d is not None:
        idx.append(int(np.argmin(np.abs(t - (t0 + 0.2 * (t[i_d] - t0))))))
        idx.append(int(i_d))
    if i_t is not None:
        idx.append(int(i_t))
    idx.append(S - 1)
    idx = sorted(set(idx))
    for j in np.linspace(0, S - 1, k + 2).round().astype(int):
        if len(idx) >= min(k, S):
            break
        if int(j) not in idx:
            idx.append(int(j))
    return sorted(idx)[:k]


def plot_cross_sections(path, run, png, slab=None):
    """Fig. 3 style cross sections of one impact file (see the module docstring)."""
    import h5py
    from matplotlib.collections import EllipseCollection

    imp = run["impact"]
    rg = imp["grain_radius"]
    L = imp["surface_height"]
    xi, yi = imp["impact_point"]
    slab = 2.0 * rg if slab is None else slab
    R = run.get("transient_radius") or 10 * imp["radius"]
    idx = _pick_snapshots(run)
    with h5py.File(path, "r") as f:
        t = np.asarray(f["snapshots/time"], dtype=float)
        rad = np.asarray(f["grains/radius"], dtype=float)
        p0 = np.asarray(f["snapshots/pos"][0])
        lt = (np.asarray(f["ejecta/launch_time"], dtype=float) if "ejecta/launch_time" in f
              else np.full(len(rad), np.nan))
        proj = None
        if "projectile" in f and "time" in f["projectile"] and f["projectile/time"].shape[0]:
            proj = (np.asarray(f["projectile/time"]), np.asarray(f["projectile/pos"]))
        box = run["crater"]["box_xy"]
        snaps = [np.asarray(f["snapshots/pos"][i]) for i in idx]
    band = np.floor((L - p0[:, 2]) / (10 * rg)).astype(np.int64) % 2
    half = min(1.6 * R, max(xi - box[0], box[1] - xi))
    zlo = max(float(np.nanmin(p0[:, 2] - rad)), L - 1.5 * R)
    zhi = L + 0.8 * R
    n = max(len(idx), 1)
    fig = _figure(4.0 * min(n, 2) + 0.5, 3.2 * ((n + 1) // 2) + 0.3)
    tc = imp.get("t_contact")
    t0 = tc if tc is not None and np.isfinite(tc) else t[0]
    for k, (i, p) in enumerate(zip(idx, snaps)):
        ax = fig.add_subplot((n + 1) // 2, min(n, 2), k + 1)
        m = np.all(np.isfinite(p), axis=1) & (np.abs(p[:, 1] - yi) < slab)
        m &= (np.abs(p[:, 0] - xi) < half + 2 * rg) & (p[:, 2] > zlo - 2 * rg) & (p[:, 2] < zhi + 2 * rg)
        flown = np.isfinite(lt) & (lt <= t[i])
        col = np.where(band[m, None] == 0, np.array([[0.82, 0.72, 0.50]]), np.array([[0.62, 0.52, 0.34]]))
        col[flown[m]] = (0.93, 0.45, 0.10)
        ec = EllipseCollection(2e3 * rad[m], 2e3 * rad[m], np.zeros(int(m.sum())), units="xy",
                               offsets=np.column_stack([1e3 * (p[m, 0] - xi), 1e3 * (p[m, 2] - L)]),
                               offset_transform=ax.transData, facecolors=col, edgecolors="none")
        ax.add_collection(ec)
        if proj is not None:
            pp = np.array([np.interp(t[i], proj[0], proj[1][:, c]) for c in range(3)])
            if abs(pp[1] - yi) < imp["radius"] + slab:
                from matplotlib.patches import Circle
                ax.add_patch(Circle((1e3 * (pp[0] - xi), 1e3 * (pp[2] - L)), 1e3 * imp["radius"],
                                    facecolor="0.45", edgecolor="k", lw=0.5))
        ax.axhline(0.0, color="k", lw=0.5, ls=":")
        ax.set_xlim(-1e3 * half, 1e3 * half)
        ax.set_ylim(1e3 * (zlo - L), 1e3 * (zhi - L))
        ax.set_aspect("equal")
        ax.set_title(f"t = {1e3 * (t[i] - t0):.1f} ms after contact", fontsize=9)
        ax.set_xlabel("x - x_impact (mm)", fontsize=8)
        ax.set_ylabel("z - surface (mm)", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle(f"{run['label']}: cross sections |y - y_impact| < {1e3 * slab:.1f} mm", fontsize=10)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.09, top=0.9, wspace=0.25, hspace=0.4)
    return _save(fig, png)


def plot_crater_timeseries(run, png):
    cs = run["crater"]
    t = np.asarray(cs["time"], dtype=float)
    tsc = cs.get("time_since_contact")
    ts = np.asarray(tsc, dtype=float) if tsc is not None else t - t[0]
    R = np.asarray(cs["radius"], dtype=float)
    D = np.asarray(cs["depth"], dtype=float)
    fig = _figure(6.0, 4.0)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(1e3 * ts, 1e2 * R, "o-", ms=3, label="radius")
    ax.plot(1e3 * ts, 1e2 * D, "s-", ms=3, label="depth")
    for key, c in (("max_depth", "C1"), ("transient", "C0")):
        i = cs[key]["index"]
        if i is not None:
            ax.axvline(1e3 * ts[i], color=c, lw=0.8, ls="--")
    ax.set_xlabel("time since contact (ms)")
    ax.set_ylabel("cm")
    ax.set_title(f"{run['label']}: crater radius and depth (dashed: max depth, transient)", fontsize=9)
    ax.legend()
    _adjust(fig)
    return _save(fig, png)


def plot_zmodel(path, run, png):
    """Fig. 6 style initial positions of ejecta coloured by launch distance, with streamlines."""
    import h5py

    from .zmodel import streamline

    imp = run["impact"]
    xi, yi = imp["impact_point"]
    R = run.get("transient_radius")
    scale = R if R else 1e-3
    unit = "R" if R else "mm"
    with h5py.File(path, "r") as f:
        lt = np.asarray(f["ejecta/launch_time"], dtype=float)
        m = np.isfinite(lt)
        ip = np.asarray(f["ejecta/initial_pos"], dtype=float)[m]
        lp = np.asarray(f["ejecta/launch_pos"], dtype=float)[m]
        level = float(np.asarray(f["ejecta"].attrs.get("surface_level", imp["surface_height"])).reshape(-1)[0])
    x = np.hypot(lp[:, 0] - xi, lp[:, 1] - yi)
    s = np.where(ip[:, 0] >= xi, 1.0, -1.0) * np.hypot(ip[:, 0] - xi, ip[:, 1] - yi)
    fig = _figure(7.0, 4.2)
    ax = fig.add_subplot(1, 1, 1)
    if ip.size:
        sc = ax.scatter(s / scale, (ip[:, 2] - level) / scale, c=x / scale, s=4, cmap="jet",
                        vmin=0.0, vmax=1.2 if R else None, linewidths=0)
        fig.colorbar(sc, ax=ax, shrink=0.7, label=f"launch distance x / {unit}" if R else "launch distance (mm)")
    zf = run.get("zmodel") or {}
    curves = [(3.0, 0.0, "k--", "Z = 3, centre at surface")]
    if zf.get("Z") is not None and np.isfinite(zf["Z"]):
        curves.append((zf["Z"], zf["depth"], "m-", f"fit Z = {zf['Z']:.2f}, depth = {1e3 * zf['depth']:.1f} mm"))
    for Z, dep, sty, lab in curves:
        for q, xr in enumerate((0.2, 0.4, 0.6, 0.8, 1.0)):
            rho, z = streamline(Z, dep, xr * (R if R else 10 * imp["radius"]))
            for sign in (1, -1):
                ax.plot(sign * rho / scale, z / scale, sty, lw=0.9, label=lab if (q == 0 and sign == 1) else None)
    th = np.linspace(0, np.pi, 60)
    a = imp["radius"]
    ax.fill(a * np.cos(th) / scale, a * np.sin(th) / scale, color="0.5")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_aspect("equal")
    if R:
        zmin = min(-0.6, float(np.nanmin((ip[:, 2] - level) / scale)) if ip.size else -0.6)
        ax.set_xlim(-1.3, 1.3)
        ax.set_ylim(max(zmin, -1.3) - 0.05, max(0.25, 1.2 * a / scale))
    ax.set_xlabel(f"horizontal distance from the impact axis / {unit}")
    ax.set_ylabel(f"height below the surface / {unit}")
    ax.set_title(f"{run['label']}: initial positions of ejecta", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    _adjust(fig)
    return _save(fig, png)


def plot_pi_scaling(summary, png):
    """Fig. 4 style pi_2 - pi_R plot with the paper's and the experimental laws."""
    from .scaling import EXPERIMENTAL_LAWS, PAPER_LAW, law

    sc = summary["scaling"]
    x = np.asarray(sc["pi_2"], dtype=float)
    y = np.asarray(sc["pi_R"], dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    lo, hi = (x[ok].min() / 3, x[ok].max() * 3) if ok.any() else (1e-7, 1e-4)
    lo, hi = min(lo, 1e-7), max(hi, 3e-5)
    xx = np.geomspace(lo, hi, 50)
    fig = _figure(6.0, 4.5)
    ax = fig.add_subplot(1, 1, 1)
    ax.loglog(x[ok], y[ok], "ko", label="this work (runs)")
    fit = sc.get("fit")
    if fit:
        ax.loglog(xx, law(xx, fit["K"], fit["beta"]), "k-",
                  label=f"fit {fit['K']:.2f} pi_2^({-fit['beta']:+.3f})")
    ax.loglog(xx, law(xx, PAPER_LAW["K"], PAPER_LAW["beta"]), "b-", lw=0.8,
              label=f"paper {PAPER_LAW['K']} pi_2^-{PAPER_LAW['beta']}")
    for l, st in zip(EXPERIMENTAL_LAWS, (":", "--", "-.")):
        ax.loglog(xx, law(xx, l["K"], l["beta"]), "k" + st, lw=0.8,
                  label=f"{l['name']} ({l['reference']}) {l['K']} pi_2^-{l['beta']}")
    ax.set_xlabel("pi_2 = 3.22 g a / U^2")
    ax.set_ylabel("pi_R = R (rho_t / m_p)^(1/3)")
    ax.legend(fontsize=7)
    _adjust(fig)
    return _save(fig, png)


def plot_ejecta_velocity(summary, png):
    """Fig. 5 style cumulative ejecta volume against launch speed, normalised by R."""
    fig = _figure(6.0, 4.5)
    ax = fig.add_subplot(1, 1, 1)
    any_norm = False
    for k, r in enumerate(summary["runs"]):
        ej = r.get("ejecta") or {}
        v = np.asarray(ej.get("v") or [], dtype=float)
        V = np.asarray(ej.get("V") or [], dtype=float)
        if v.size == 0:
            continue
        any_norm |= bool(ej.get("normalised"))
        ax.loglog(v, V, "-", drawstyle="steps-pre", color=f"C{k % 10}", label=r["label"])
        if ej.get("e") is not None and ej.get("fit_lo") and ej.get("fit_hi"):
            xx = np.geomspace(ej["fit_lo"], ej["fit_hi"], 20)
            ax.loglog(xx, ej["C"] * xx ** (-ej["e"]), "--", color=f"C{k % 10}", lw=1.5,
                      label=f"fit e = {ej['e']:.2f}")
    if any_norm:
        ax.set_xlabel("v / sqrt(g R)")
        ax.set_ylabel("V(>v) / R^3")
    else:
        ax.set_xlabel("launch speed v (m/s)")
        ax.set_ylabel("V(>v) (m^3)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no ejecta", transform=ax.transAxes, ha="center")
    _adjust(fig)
    return _save(fig, png)


def make_figures(summary, outdir) -> list[str]:
    """All figures of a summary (before JSON conversion) into ``outdir``; returns their paths."""
    import matplotlib  # noqa: F401  (ImportError here: no figures)

    out = Path(outdir)
    figs = []
    for r in summary["runs"]:
        lab = r["label"]
        figs.append(plot_crater_timeseries(r, out / f"{lab}_crater.png"))
        figs.append(plot_cross_sections(r["path"], r, out / f"{lab}_cross_sections.png"))
        if r.get("ejecta") is not None:
            figs.append(plot_zmodel(r["path"], r, out / f"{lab}_zmodel.png"))
    if summary["runs"]:
        figs.append(plot_pi_scaling(summary, out / "pi_scaling.png"))
        figs.append(plot_ejecta_velocity(summary, out / "ejecta_velocity.png"))
    return figs
