"""PNG figures in the style of the paper's Figs. 2-6 (matplotlib, imported here only), drawn from
the summaries alone (the figure data of :mod:`cratersim.analysis.figdata`), never the HDF5 files.

Only :mod:`cratersim.analysis.report` imports this module, and only when figures are asked
for; matplotlib is driven through its object API (Figure + Agg canvas), never pyplot, so no
global state or display is touched.  A partial run (report: Partial runs) says so in the title
of each of its figures, and is drawn with open markers or dashed lines in the figures of all runs.

* ``<run>_bed.png`` (Fig. 2): the bed before impact, the grains within 2 grain radii of the
  vertical x-z plane through the impact point, at true size over the whole box, coloured in
  bands of 10 grain radii of initial depth.
* ``<run>_cross_sections.png`` (Fig. 3): the same slab at four distinct snapshots, each titled
  with its own time: the first (the bed) and those nearest the paper's 5, 25 and 40 ms after
  contact (scaled to the run, see figdata), out to 1.6 R; grains launched by then in orange, the
  projectile in grey.
* ``<run>_crater.png``: crater radius and depth against time since contact.
* ``<run>_zmodel.png`` (Fig. 6): initial positions of the ejecta (signed horizontal distance
  from the impact axis against height below the surface, both over R; out to 1.3 R), coloured
  by launch distance x / R; Z = 3 streamlines with the flow centre at the surface (dashed) and
  the fitted Z-model (solid) ending at x / R = 0.2 ... 1.0.
* ``pi_scaling.png`` (Fig. 4): pi_2 - pi_R of all runs, the fit (with its 1-sigma K and beta
  from three runs on), the paper's law and the experimental lines.
* ``ejecta_velocity.png`` (Fig. 5): V(>v)/R^3 against v/sqrt(gR) per run with its fitted
  slope (dashed, over the fitted range), and the slope -3 mu (mu = 0.41) of Housen & Holsapple
  (2011) for sand.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import paper as _paper

SAND = np.array([[0.85, 0.75, 0.52], [0.60, 0.50, 0.33]])
EJECTED = (0.93, 0.45, 0.10)


def _figure(w=6.4, h=4.8):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h))
    FigureCanvasAgg(fig)
    return fig


def _adjust(fig):
    # fixed margins: tight_layout costs more than the drawing itself
    fig.subplots_adjust(left=0.14, right=0.96, bottom=0.12, top=0.90)


DPI = 110


def _save(fig, path):
    fig.savefig(str(path), dpi=DPI)
    return str(path)


def _partial(run) -> bool:
    return bool((run.get("status") or {}).get("partial"))


def _title(run, what) -> str:
    t = f"{run['label']}: {what}"
    return ("PARTIAL RUN - " + t) if _partial(run) else t


def _scale_R(run) -> float:
    R = run.get("transient_radius")
    if R:
        return float(R)
    try:
        return float(_paper.law_radius(run["impact"]))
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return 10.0 * run["impact"]["radius"]


def disc_image(x, z, r, colours, xlim, zlim, px):
    """An RGB image (rows from the top, zlim[1], down) of discs of radius r at (x, z) in their
    colours on white, ``px`` pixels per unit length: the grains at true size, drawn by stamping
    one disc mask per radius class instead of one vector path per grain (a 384,000-grain
    bed's slab is 8,000 grains)."""
    W = max(1, int(round((xlim[1] - xlim[0]) * px)))
    H = max(1, int(round((zlim[1] - zlim[0]) * px)))
    img = np.ones((H, W, 3))
    if len(x) == 0:
        return img
    cx = (np.asarray(x) - xlim[0]) * px - 0.5               # pixel centres at integer + 0.5
    cz = (zlim[1] - np.asarray(z)) * px - 0.5
    rp = np.asarray(r) * px
    rmax = int(np.ceil(float(rp.max()))) + 1
    oy, ox = np.mgrid[-rmax:rmax + 1, -rmax:rmax + 1]
    ox, oy = ox.ravel(), oy.ravel()
    ix0, iy0 = np.rint(cx).astype(np.int64), np.rint(cz).astype(np.int64)
    X = ix0[:, None] + ox[None, :]
    Y = iy0[:, None] + oy[None, :]
    inside = (X - cx[:, None]) ** 2 + (Y - cz[:, None]) ** 2 <= rp[:, None] ** 2
    inside &= (X >= 0) & (X < W) & (Y >= 0) & (Y < H)
    g = np.broadcast_to(np.arange(len(cx))[:, None], X.shape)
    img[Y[inside], X[inside]] = np.asarray(colours, dtype=float)[g[inside]]
    return img


def _draw_section(ax, sec, fd, xlim, zlim, colour_ejected=True, px=None):
    from matplotlib.patches import Circle

    x = np.asarray(sec["x"], dtype=float)
    z = np.asarray(sec["z"], dtype=float)
    r = np.broadcast_to(np.asarray(sec["r"], dtype=float), x.shape)
    layer = np.asarray(sec["layer"], dtype=np.int64)
    ej = np.asarray(sec["ejected"], dtype=bool)
    m = (x > xlim[0] - 2 * r) & (x < xlim[1] + 2 * r) & (z > zlim[0] - 2 * r) & (z < zlim[1] + 2 * r)
    col = SAND[np.mod(layer[m], 2)].copy()
    if colour_ejected:
        col[ej[m]] = EJECTED
    if px is None:
        # the axes' own resolution (equal aspect: the smaller of the two scales), at least 3
        # pixels per grain radius
        fig = ax.figure
        b = ax.get_position()
        wpx, hpx = b.width * fig.get_figwidth() * DPI, b.height * fig.get_figheight() * DPI
        px = min(wpx / (xlim[1] - xlim[0]), hpx / (zlim[1] - zlim[0]))
        px = max(px, 3.0 / max(float(np.min(r)) if r.size else 1e-3, 1e-9))
    img = disc_image(x[m], z[m], r[m], col, xlim, zlim, px)
    ax.imshow(img, extent=(1e3 * xlim[0], 1e3 * xlim[1], 1e3 * zlim[0], 1e3 * zlim[1]),
              interpolation="nearest", origin="upper")
    if sec.get("projectile") is not None:
        qx, qz = sec["projectile"]
        ax.add_patch(Circle((1e3 * qx, 1e3 * qz), 1e3 * fd["projectile_radius"], facecolor="0.45",
                            edgecolor="k", lw=0.5))
    ax.axhline(0.0, color="k", lw=0.5, ls=":")
    ax.set_xlim(1e3 * xlim[0], 1e3 * xlim[1])
    ax.set_ylim(1e3 * zlim[0], 1e3 * zlim[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x - x_impact (mm)", fontsize=8)
    ax.set_ylabel("z - surface (mm)", fontsize=8)
    ax.tick_params(labelsize=7)


def _sections(run):
    fd = (run.get("figure_data") or {}).get("sections")
    if not fd or not fd.get("sections"):
        raise ValueError(f"{run['label']}: no cross-section data in the summary")
    return fd


def plot_bed_section(run, png):
    """Fig. 2 style cross section of the bed before impact (module docstring)."""
    fd = _sections(run)
    sec = fd["sections"][0]
    z = np.asarray(sec["z"], dtype=float)
    bx = fd["box_x"]
    zlo = fd["floor_z"]
    zhi = max(float(np.max(z)) + 3 * float(np.max(sec["r"])) if z.size else 0.0, 0.01 * (bx[1] - bx[0]))
    w = bx[1] - bx[0]
    ax_h = 9.0 * 0.92 * (zhi - zlo) / w           # the axes' height at equal aspect (inches)
    fig = _figure(9.0, max(1.8, ax_h / 0.72))
    ax = fig.add_subplot(1, 1, 1)
    fig.subplots_adjust(left=0.07, right=0.99, bottom=0.16, top=0.88)
    _draw_section(ax, sec, fd, (bx[0], bx[1]), (zlo, zhi), colour_ejected=False)
    ax.set_title(_title(run, f"the bed before impact (first snapshot), |y - y_impact| < "
                             f"{1e3 * fd['slab']:.1f} mm, {len(sec['x'])} grains; bands of "
                             f"{1e3 * fd['layer_thickness']:.0f} mm of initial depth"), fontsize=9)
    return _save(fig, png)


def plot_cross_sections(run, png):
    """Fig. 3 style cross sections: the bed and the paper's 5 / 25 / 40 ms (module docstring), one
    panel per distinct snapshot."""
    fd = _sections(run)
    secs, seen = [], set()
    for sec in fd["sections"]:
        if sec["index"] not in seen:          # a run with too few snapshots: each one panel
            seen.add(sec["index"])
            secs.append(sec)
    R = _scale_R(run)
    bx = fd["box_x"]
    half = min(1.6 * R, max(-bx[0], bx[1]))
    zlo = max(fd["floor_z"], -1.5 * R)
    zhi = 0.8 * R
    n = len(secs)
    fig = _figure(3.6 * n + 0.4, 0.8 * 3.6 * (zhi - zlo) / (2 * half) / 0.64)
    k = fd.get("time_scale")
    axes = [fig.add_subplot(1, n, j + 1) for j in range(n)]
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.16, top=0.80, wspace=0.28)
    d = next((d for d in range(1, 5) if len({f"{1e3 * s['time']:.{d}f}" for s in secs}) == n), 4)
    for ax, sec in zip(axes, secs):
        _draw_section(ax, sec, fd, (-half, half), (zlo, zhi))
        target = (f"paper's {sec['name']}" + (f" x {k:.2f}" if k and abs(k - 1) > 0.005 else "")
                  if sec.get("target") is not None else "the first snapshot: the bed")
        extra = " - BEYOND THE RUN'S END" if sec.get("beyond_end") else ""
        when = (f"t = {1e3 * sec['time']:.{d}f} ms after contact" if sec["time"] >= 0
                else f"{1e3 * -sec['time']:.2g} ms before contact")
        ax.set_title(f"{when}\n({target}){extra}", fontsize=8)
    fig.suptitle(_title(run, f"cross sections |y - y_impact| < {1e3 * fd['slab']:.1f} mm "
                             f"(orange: launched ejecta)"), fontsize=9)
    return _save(fig, png)


def plot_crater_timeseries(run, png):
    cs = run["crater"]
    t = np.asarray(cs["time"], dtype=float)
    tsc = cs.get("time_since_contact")
    ts = np.asarray(tsc, dtype=float) if tsc is not None else t - t[0]
    R = np.asarray([np.nan if v is None else v for v in cs["radius"]], dtype=float)
    D = np.asarray([np.nan if v is None else v for v in cs["depth"]], dtype=float)
    fig = _figure(6.0, 4.0)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(1e3 * ts, 1e2 * R, "o-", ms=3, label="radius")
    ax.plot(1e3 * ts, 1e2 * D, "s-", ms=3, label="depth")
    for key, c, lab in (("max_depth", "C1", "max depth"), ("transient", "C0", "transient crater")):
        i = cs[key]["index"]
        if i is not None:
            ax.axvline(1e3 * ts[i], color=c, lw=0.8, ls="--", label=lab)
    k = _paper.time_scale(run["impact"])
    if np.isfinite(k):
        ax.axvline(1e3 * k * _paper.T_TRANSIENT, color="0.4", lw=0.8, ls=":",
                   label=f"paper's 40 ms{f' x {k:.2f}' if abs(k - 1) > 0.005 else ''}")
    ax.set_xlabel("time since contact (ms)")
    ax.set_ylabel("cm")
    ax.set_title(_title(run, "crater radius and depth"), fontsize=9)
    ax.legend(fontsize=7)
    _adjust(fig)
    return _save(fig, png)


def plot_zmodel(run, png):
    """Fig. 6 style initial positions of ejecta coloured by launch distance, with streamlines."""
    from .zmodel import streamline

    zd = (run.get("figure_data") or {}).get("zmodel")
    if zd is None:
        raise ValueError(f"{run['label']}: no Z-model data in the summary")
    imp = run["impact"]
    R = run.get("transient_radius")
    scale = R if R else 1e-3
    unit = "R" if R else "mm"
    s = np.asarray(zd["s"], dtype=float)
    z = np.asarray(zd["z"], dtype=float)
    x = np.asarray(zd["x_launch"], dtype=float)
    fig = _figure(7.0, 4.2)
    ax = fig.add_subplot(1, 1, 1)
    if s.size:
        sc = ax.scatter(s / scale, z / scale, c=x / scale, s=4, cmap="jet", vmin=0.0,
                        vmax=1.2 if R else None, linewidths=0, rasterized=True)
        fig.colorbar(sc, ax=ax, shrink=0.7, label=f"launch distance x / {unit}" if R else "launch distance (mm)")
    zf = run.get("zmodel") or {}
    curves = [(_paper.Z, _paper.CENTRE_DEPTH, "k--", "Z = 3, centre at the surface (the paper)")]
    if zf.get("Z") is not None and np.isfinite(zf["Z"]):
        curves.append((zf["Z"], zf["depth"], "m-", f"fit Z = {zf['Z']:.2f}, centre depth {1e3 * zf['depth']:.1f} mm"))
    for Z, dep, sty, lab in curves:
        for q, xr in enumerate((0.2, 0.4, 0.6, 0.8, 1.0)):
            rho, zz = streamline(Z, dep, xr * (R if R else 10 * imp["radius"]))
            for sign in (1, -1):
                ax.plot(sign * rho / scale, zz / scale, sty, lw=0.9, label=lab if (q == 0 and sign == 1) else None)
    th = np.linspace(0, np.pi, 60)
    a = imp["radius"]
    ax.fill(a * np.cos(th) / scale, a * np.sin(th) / scale, color="0.5")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_aspect("equal")
    if R:
        zmin = min(-0.6, float(np.nanmin(z / scale)) if z.size else -0.6)
        ax.set_xlim(-1.3, 1.3)
        ax.set_ylim(max(zmin, -1.3) - 0.05, max(0.25, 1.2 * a / scale))
    ax.set_xlabel(f"horizontal distance from the impact axis / {unit}")
    ax.set_ylabel(f"height below the surface / {unit}")
    shown = f"{zd['n_shown']} of {zd['n_total']} ejecta" if zd.get("subsampled") else f"{zd['n_total']} ejecta"
    ax.set_title(_title(run, f"initial positions of ejecta ({shown})"), fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    _adjust(fig)
    return _save(fig, png)


def plot_pi_scaling(summary, png):
    """Fig. 4 style pi_2 - pi_R plot with the paper's and the experimental laws."""
    from .scaling import EXPERIMENTAL_LAWS, PAPER_LAW, law

    sc = summary["scaling"]
    x = np.asarray([np.nan if v is None else v for v in sc["pi_2"]], dtype=float)
    y = np.asarray([np.nan if v is None else v for v in sc["pi_R"]], dtype=float)
    part = np.asarray(sc.get("partial") or [False] * x.size, dtype=bool)
    ok = np.isfinite(x) & np.isfinite(y)
    lo, hi = (x[ok].min() / 3, x[ok].max() * 3) if ok.any() else (1e-7, 1e-4)
    lo, hi = min(lo, 1e-7), max(hi, 3e-5)
    xx = np.geomspace(lo, hi, 50)
    fig = _figure(6.4, 4.8)
    ax = fig.add_subplot(1, 1, 1)
    if (ok & ~part).any():
        ax.loglog(x[ok & ~part], y[ok & ~part], "ko", label="cratersim runs")
    if (ok & part).any():
        ax.loglog(x[ok & part], y[ok & part], "o", mfc="none", mec="r",
                  label="PARTIAL runs (radius a lower bound; not fitted)")
    fit = sc.get("fit")
    if fit:
        err = ""
        if fit.get("K_err") is not None and fit.get("beta_err") is not None:
            err = f" (K {fit['K']:.2f} +- {fit['K_err']:.2f}, beta {fit['beta']:.3f} +- {fit['beta_err']:.3f}, 1 sigma)"
        ax.loglog(xx, law(xx, fit["K"], fit["beta"]), "k-", lw=1.6,
                  label=f"fit {fit['K']:.2f} pi_2^{-fit['beta']:.3f}, {fit['n']} runs{err}")
    ax.loglog(xx, law(xx, PAPER_LAW["K"], PAPER_LAW["beta"]), "b-", lw=0.9,
              label=f"paper (DEM) {PAPER_LAW['K']} pi_2^-{PAPER_LAW['beta']}")
    for l, st in zip(EXPERIMENTAL_LAWS, (":", "--", "-.")):
        ax.loglog(xx, law(xx, l["K"], l["beta"]), "k" + st, lw=0.8,
                  label=f"{l['name']} ({l['reference']}) {l['K']} pi_2^-{l['beta']}")
    ax.set_xlabel("pi_2 = 3.22 g a / U^2")
    ax.set_ylabel("pi_R = R (rho_t / m_p)^(1/3)")
    ax.set_title("pi-scaling of the transient crater radius" + (f" ({sc['note']})" if sc.get("note") else ""),
                 fontsize=8)
    ax.legend(fontsize=6.5)
    _adjust(fig)
    return _save(fig, png)


def plot_ejecta_velocity(summary, png):
    """Fig. 5 style cumulative ejecta volume against launch speed, normalised by R."""
    fig = _figure(6.4, 4.8)
    ax = fig.add_subplot(1, 1, 1)
    any_norm = False
    anchor = None
    for k, r in enumerate(summary["runs"]):
        ej = r.get("ejecta") or {}
        v = np.asarray(ej.get("v") or [], dtype=float)
        V = np.asarray(ej.get("V") or [], dtype=float)
        if v.size == 0:
            continue
        any_norm |= bool(ej.get("normalised"))
        part = _partial(r)
        c = f"C{k % 10}"
        fitted = ej.get("e") is not None and ej.get("fit_lo") and ej.get("fit_hi")
        slope = (f": fitted slope {-ej['e']:.2f}" + (f" +- {ej['e_err']:.2f}" if ej.get("e_err") else "")
                 if fitted else "")
        ax.loglog(v, V, ":" if part else "-", drawstyle="steps-pre", color=c,
                  label=r["label"] + (" (PARTIAL)" if part else "") + slope)
        if fitted:
            xx = np.geomspace(ej["fit_lo"], ej["fit_hi"], 20)
            ax.loglog(xx, ej["C"] * xx ** (-ej["e"]), "--", color=c, lw=1.5)
            if anchor is None or (anchor[2] and not part):
                xm = float(np.sqrt(ej["fit_lo"] * ej["fit_hi"]))
                anchor = (xm, ej["C"] * xm ** (-ej["e"]), part, ej["fit_lo"], ej["fit_hi"])
    if anchor is not None and any_norm:
        xm, ym, _, flo, fhi = anchor
        xx = np.geomspace(flo / 2, fhi * 2, 20)
        ax.loglog(xx, ym * (xx / xm) ** _paper.HH_SLOPE, "k-.", lw=1.0,
                  label=f"Housen & Holsapple 2011 sand: slope -3 mu = {_paper.HH_SLOPE:.2f} (mu = {_paper.HH_MU})")
    if any_norm:
        ax.set_xlabel("v / sqrt(g R)")
        ax.set_ylabel("V(>v) / R^3")
    else:
        ax.set_xlabel("launch speed v (m/s)")
        ax.set_ylabel("V(>v) (m^3)")
    ax.set_title("cumulative ejecta volume faster than v", fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6.5)
    else:
        ax.text(0.5, 0.5, "no ejecta", transform=ax.transAxes, ha="center")
    _adjust(fig)
    return _save(fig, png)


def make_figures(summary, outdir) -> list[str]:
    """All figures of a summary into ``outdir``; returns their paths.  Raises when a figure
    cannot be made from the data (a summary without figure data gets its crater figure only,
    and a note)."""
    import matplotlib  # noqa: F401  (ImportError here: no figures)

    out = Path(outdir)
    figs = []
    for r in summary["runs"]:
        lab = r["label"]
        figs.append(plot_crater_timeseries(r, out / f"{lab}_crater.png"))
        fd = r.get("figure_data") or {}
        if fd.get("sections"):
            figs.append(plot_bed_section(r, out / f"{lab}_bed.png"))
            figs.append(plot_cross_sections(r, out / f"{lab}_cross_sections.png"))
        else:
            summary["notes"].append(f"{lab}: no cross-section data in its summary: Figs. 2 and 3 not drawn")
        if r.get("ejecta") is not None and fd.get("zmodel") is not None:
            figs.append(plot_zmodel(r, out / f"{lab}_zmodel.png"))
        elif r.get("ejecta") is not None:
            summary["notes"].append(f"{lab}: no Z-model data in its summary: Fig. 6 not drawn")
    if summary["runs"]:
        figs.append(plot_pi_scaling(summary, out / "pi_scaling.png"))
        figs.append(plot_ejecta_velocity(summary, out / "ejecta_velocity.png"))
    return figs
