"""Synthetic cratersim files with known answers, for tests and for trying the analysis.

:func:`write_synthetic_impact` writes an impact output file in the layout of
:mod:`cratersim.io.schema` (root attributes, /grains, /snapshots, /energy, /state, /bed,
/deposit, /impact, /projectile, /ejecta, /escaped) without running a simulation:

* Bed: a simple cubic lattice of equal grains (spacing 2 r, x-y jitter), the top at
  ``L = 2 r nz`` exactly, footprint [0, Lx] x [0, Ly], floor at 0.
* Crater: a spherical cap of radius ``R(t)`` at the surface and depth ``D(t)`` below ``L``;
  grains overlapping the cap are pushed radially (from the cap's sphere centre) just outside
  it, and a rim up to 0.08 R high is raised outside R (tapering to nothing at the floor).
  ``R(t) = R_f (t/T)^(mu/(1+mu))`` (t since contact, T the last snapshot; the point-source
  growth of Housen et al. 1983), so R is largest at the end (the transient crater, radius R_f);
  ``D(t) = D_max sqrt(t/t_D)`` up to ``t_D`` then falling linearly by 15 % to T (the time of
  maximum depth is t_D), never deeper than R(t).
* Ejecta: the grains whose Z-model launch distance (``Z``, flow centre ``zmodel_depth`` below
  the surface, :func:`cratersim.analysis.zmodel.predict_launch_distance`) is at most R_f.  A
  grain is launched when R(t) reaches its launch distance x, from the surface point at x
  (its own azimuth), at three times the speed of the crater edge then,
  ``v = 3 dR/dt = 3 mu/(1+mu) x / t(x)``, i.e. ``v ~ x^(-1/mu)`` (capped at 0.3 U), about 45 deg
  above the horizontal, so that the curtain runs ahead of the growing crater; it then flies
  ballistically and rests on the surface where it lands.  Grains leaving the footprint are listed in /escaped and their later
  snapshot positions are nan.  The cumulative volume then falls as V(>v) ~ v^(-3 mu) for
  a centre at the surface (the excavated volume inside x grows as x^3).
* /state holds the final grain arrays (pos, vel, omega, radius, id, material): a minimal
  stand-in for the solver's full state, enough for tools that only read positions.

The function returns the true values (times, R(t), D(t), t_D, R_f, Z, depth, mu, pi groups).
"""
from __future__ import annotations

import datetime as _dt
import json
import math
from pathlib import Path

import numpy as np

from ..io.schema import ENERGY_COLUMNS, FORMAT, FORMAT_VERSION

_DECK = """# synthetic file written by cratersim.analysis.synthetic (no simulation was run)
title = "synthetic"
[box]
size = [{Lx!r}, {Ly!r}, {Lz!r}]
[particles]
radius = {r!r}
count = {n}
material = "quartz"
[materials.quartz]
density = {rho!r}
youngs_modulus = 9.4e10
poisson_ratio = 0.17
[materials.projectile]
density = {rho_p!r}
youngs_modulus = 7.0e10
poisson_ratio = 0.33
[gravity]
g = {g!r}
[projectile]
radius = {a!r}
velocity = {U!r}
"""


def lattice_bed(nx, ny, nz, r, jitter=0.0, rng=None):
    """Simple cubic lattice of ``nx*ny*nz`` grain centres (spacing 2r) in [0, 2r nx] x [0, 2r ny],
    bottom layer at z = r, top of the top layer at ``2 r nz``; x and y jittered by up to
    ``jitter * r``.  Returns (pos (N, 3), surface level)."""
    ix, iy, iz = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    pos = np.stack([(ix.ravel() + 0.5) * 2 * r, (iy.ravel() + 0.5) * 2 * r,
                    (iz.ravel() + 0.5) * 2 * r], axis=1).astype(float)
    if jitter:
        rng = np.random.default_rng(0) if rng is None else rng
        pos[:, :2] += rng.uniform(-jitter * r, jitter * r, size=(len(pos), 2))
    return pos, 2.0 * r * nz


def carve_hemisphere(pos, centre, R0):
    """Remove the grains whose centre lies inside the sphere of radius R0 about ``centre``
    (x, y, surface z): a hemispherical crater of radius R0 and depth R0 whose boundary passes
    through the centres of the grains lining it (the material surface lies within one grain
    radius of it)."""
    pos = np.asarray(pos)
    d = np.linalg.norm(pos - np.asarray(centre, dtype=float)[None, :], axis=1)
    return pos[d >= R0]


def zmodel_sample(n, Z, depth, R, rng=None, x_min=None, surface_level=0.0, impact_point=(0.0, 0.0)):
    """``n`` grains below the surface whose launch points follow the Z-model exactly.

    Initial positions uniform in the half box |x|, |y| < R, -R/2 < z - L < 0 about the impact
    point, kept where the streamline reaches the surface at x_min < x < R.  Returns
    (initial_pos (n, 3), launch_pos (n, 3)) with launch points on the surface plane.
    """
    from .zmodel import predict_launch_distance

    rng = np.random.default_rng(0) if rng is None else rng
    x_min = 0.02 * R if x_min is None else x_min
    xs, ps = [], []
    got = 0
    while got < n:
        m = 4 * n
        p = np.column_stack([rng.uniform(-R, R, m) + impact_point[0], rng.uniform(-R, R, m) + impact_point[1],
                             surface_level - rng.uniform(0, 0.5 * R, m)])
        x = predict_launch_distance(p, impact_point, surface_level, Z, depth)
        ok = np.isfinite(x) & (x > x_min) & (x < R)
        ps.append(p[ok])
        xs.append(x[ok])
        got += int(ok.sum())
    p = np.concatenate(ps)[:n]
    x = np.concatenate(xs)[:n]
    phi = np.arctan2(p[:, 1] - impact_point[1], p[:, 0] - impact_point[0])
    lp = np.column_stack([impact_point[0] + x * np.cos(phi), impact_point[1] + x * np.sin(phi),
                          np.full(n, surface_level)])
    return p, lp


def _root_attrs(f, kind, deck):
    from .. import __version__

    f.attrs["format"] = FORMAT
    f.attrs["format_version"] = FORMAT_VERSION
    f.attrs["kind"] = kind
    f.attrs["code_version"] = __version__
    f.attrs["created"] = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    f.attrs["deck"] = deck


def _write_common(f, pos_s, vel_s, times, radius, rho, L, region, porosity, cpg, N):
    S = len(times)
    g = f.create_group("grains")
    g.create_dataset("id", data=np.arange(N, dtype=np.int64))
    g.create_dataset("radius", data=np.asarray(radius, dtype=float))
    g.create_dataset("material", data=np.zeros(N, dtype=np.int64))
    g.attrs["material_names"] = ["quartz", "projectile"]
    s = f.create_group("snapshots")
    s.create_dataset("time", data=np.asarray(times, dtype=float))
    s.create_dataset("step", data=np.arange(S, dtype=np.int64) * 1000)
    s.create_dataset("pos", data=pos_s, chunks=(1, N, 3))
    s.create_dataset("vel", data=vel_s, chunks=(1, N, 3))
    st = f.create_group("state")
    st.create_dataset("pos", data=pos_s[-1])
    st.create_dataset("vel", data=vel_s[-1])
    st.create_dataset("omega", data=np.zeros((N, 3)))
    st.create_dataset("radius", data=np.asarray(radius, dtype=float))
    st.create_dataset("id", data=np.arange(N, dtype=np.int64))
    st.create_dataset("material", data=np.zeros(N, dtype=np.int64))
    st.attrs["time"] = float(times[-1])
    b = f.create_group("bed")
    b.attrs["surface_height"] = float(L)
    b.attrs["porosity"] = float(porosity)
    b.attrs["bulk_density"] = float(rho * (1.0 - porosity))
    b.attrs["contacts_per_grain"] = float(cpg)
    b.attrs["region"] = np.asarray(region, dtype=float)
    b.attrs["settled"] = True
    b.attrs["settle_time"] = 0.1
    b.attrs["youngs_modulus_fall"] = 9.4e8
    d = f.create_group("deposit")
    d.create_dataset("youngs_modulus", data=np.array([9.4e8, 9.4e9, 9.4e10]))
    d.create_dataset("dt", data=np.array([1e-6, 3e-7, 1e-7]))
    d.create_dataset("time", data=np.array([0.08, 0.09, 0.1]))
    d.create_dataset("surface_height", data=np.full(3, float(L)))
    d.create_dataset("contacts_per_grain", data=np.full(3, float(cpg)))
    d.create_dataset("max_speed", data=np.array([1e-2, 5e-3, 1e-3]))


def _energy(f, t, ke0):
    e = f.create_group("energy")
    t = np.asarray(t, dtype=float)
    e.create_dataset("time", data=t)
    decay = np.exp(-t / max(t[-1] / 5.0, 1e-30)) if t.size else t
    cols = {c: np.zeros_like(t) for c in ENERGY_COLUMNS}
    cols["kinetic"] = ke0 * decay
    cols["dissipated_normal"] = 0.6 * ke0 * (1 - decay)
    cols["dissipated_tangential"] = 0.4 * ke0 * (1 - decay)
    cols["total"] = sum(cols[c] for c in ENERGY_COLUMNS if c not in ("total", "contacts"))
    cols["contacts"] = np.full_like(t, 1000.0)
    for c in ENERGY_COLUMNS:
        e.create_dataset(c, data=cols[c])


def _contacts_per_grain(nx, ny, nz):
    pairs = (nx - 1) * ny * nz + nx * (ny - 1) * nz + nx * ny * (nz - 1)
    return 2.0 * pairs / (nx * ny * nz)


def write_synthetic_bed(path, *, nx=16, ny=16, nz=8, grain_radius=1e-3, density=2650.0, g=9.8,
                        jitter=0.2, seed=0) -> dict:
    """A bed file (kind "bed") of a lattice bed; returns its true surface height and porosity."""
    import h5py

    r = float(grain_radius)
    rng = np.random.default_rng(seed)
    pos, L = lattice_bed(nx, ny, nz, r, jitter, rng)
    N = len(pos)
    Lx, Ly, Lz = 2 * r * nx, 2 * r * ny, 4 * r * nz
    porosity = 1.0 - math.pi / 6.0
    cpg = _contacts_per_grain(nx, ny, nz)
    times = np.array([0.0, 0.05, 0.1])
    pos_s = np.repeat(pos[None], len(times), axis=0)
    with h5py.File(path, "w") as f:
        _root_attrs(f, "bed", _DECK.format(Lx=Lx, Ly=Ly, Lz=Lz, r=r, n=N, rho=density, rho_p=2700.0,
                                           g=g, a=3e-3, U=300.0))
        _write_common(f, pos_s, np.zeros_like(pos_s), times, np.full(N, r), density, L,
                      (0.0, Lx, 0.0, Ly, 0.0, Lz), porosity, cpg, N)
        _energy(f, np.linspace(0, 0.1, 11), 0.0)
    return {"surface_height": L, "porosity": porosity, "bulk_density": density * (1 - porosity),
            "contacts_per_grain": cpg, "n_grains": N}


def write_synthetic_impact(path, *, n_side=28, nz=16, grain_radius=1e-3, crater_radius=16.0,
                           depth_ratio=0.5, n_snapshots=12, t_end=0.04, t_max_depth=0.025,
                           t_contact=0.0, Z=3.0, zmodel_depth=0.0, mu=0.41,
                           velocity=300.0, proj_radius=3e-3, proj_density=2700.0, density=2650.0,
                           g=9.8, jitter=0.2, impact_offset=(0.3, -0.2), seed=0, complete=True,
                           title="synthetic", wall_time=100.0, steps=None, shuffle=False) -> dict:
    """Write a synthetic impact file (see the module docstring); return the true values.

    Lengths crater_radius (R_f) and zmodel_depth are in grain radii; impact_offset is the
    impact point's offset from the footprint centre in grain radii; times in s after contact
    except t_contact (the contact time itself; snapshots run from t_contact to t_contact + t_end).
    complete, wall_time, steps (default 1000 per snapshot interval): the root attributes a run
    that reached its end writes (complete False: none of them, as a run stopped by --until);
    title: the deck's title.  shuffle: store the grains in a random order (as a deposited bed's
    ids are, rather than in lattice order); the per-grain random draws (push, launch angle)
    then fall on other grains: an equivalent synthetic run, not the same one reordered.
    """
    import h5py

    r = float(grain_radius)
    rng = np.random.default_rng(seed)
    pos0, L = lattice_bed(n_side, n_side, nz, r, jitter, rng)
    N = len(pos0)
    if shuffle:
        pos0 = pos0[np.random.default_rng(seed + 7919).permutation(N)]
    Lx = Ly = 2 * r * n_side
    Lz = 4 * r * nz
    xi = 0.5 * Lx + impact_offset[0] * r
    yi = 0.5 * Ly + impact_offset[1] * r
    Rf = crater_radius * r
    Dmax = depth_ratio * Rf
    zc = zmodel_depth * r
    m_p = 4.0 / 3.0 * math.pi * proj_radius ** 3 * proj_density
    porosity = 1.0 - math.pi / 6.0
    rho_t = density * (1.0 - porosity)
    T = float(t_end)
    tau = np.linspace(0.0, T, n_snapshots)
    times = t_contact + tau
    growth = mu / (1.0 + mu)

    def R_of(t):
        return Rf * np.clip(np.asarray(t, dtype=float) / T, 0.0, None) ** growth

    def D_of(t):
        t = np.asarray(t, dtype=float)
        d = np.where(t <= t_max_depth, Dmax * np.sqrt(np.clip(t / t_max_depth, 0, None)),
                     Dmax * (1.0 - 0.15 * (t - t_max_depth) / max(T - t_max_depth, 1e-30)))
        return np.minimum(d, R_of(t))

    from .zmodel import predict_launch_distance

    x_pred = predict_launch_distance(pos0, (xi, yi), L, Z, zc)
    ej = np.isfinite(x_pred) & (x_pred <= Rf) & (x_pred > 0)
    x_l = np.where(ej, x_pred, np.nan)
    with np.errstate(invalid="ignore"):
        t_l = T * (x_l / Rf) ** (1.0 / growth)                      # R(t_l) = x
    phi = np.arctan2(pos0[:, 1] - yi, pos0[:, 0] - xi)
    with np.errstate(divide="ignore", invalid="ignore"):
        speed = np.minimum(3.0 * growth * x_l / t_l, 0.3 * velocity)
    alpha = np.radians(45.0 + 5.0 * rng.standard_normal(N))
    lvel = np.column_stack([speed * np.cos(alpha) * np.cos(phi), speed * np.cos(alpha) * np.sin(phi),
                            speed * np.sin(alpha)])
    lpos = np.column_stack([xi + x_l * np.cos(phi), yi + x_l * np.sin(phi), np.where(ej, L, np.nan)])
    lvel[~ej] = np.nan
    t_land = 2.0 * lvel[:, 2] / g                              # flight time back to z = L

    pos_s = np.empty((n_snapshots, N, 3))
    vel_s = np.zeros((n_snapshots, N, 3))
    push = rng.uniform(0.0, 0.5, N)
    esc_id, esc_t, esc_p, esc_v = [], [], [], []
    escaped = np.zeros(N, dtype=bool)
    for s, t in enumerate(tau):
        p = pos0.copy()
        R, D = float(R_of(t)), float(D_of(t))
        flying = ej & (t_l <= t)
        if R > 0 and D > 0:
            Rs = (R * R + D * D) / (2 * D)
            c = np.array([xi, yi, L - D + Rs])
            d = p - c
            dist = np.linalg.norm(d, axis=1)
            inside = (~flying) & (dist < Rs + r) & (p[:, 2] < L + r)
            p[inside] = c + d[inside] * ((Rs + r * (1.0 + push[inside])) / dist[inside])[:, None]
            rho = np.hypot(p[:, 0] - xi, p[:, 1] - yi)
            w = 0.5 * R
            rim = (~flying) & (rho >= R) & (rho < R + w)
            h = 0.08 * R * (1.0 - (rho[rim] - R) / w)
            p[rim, 2] += h * np.clip(p[rim, 2] / L, 0.0, 1.0)
        if flying.any():
            dt = t - t_l[flying]
            tf = np.minimum(dt, t_land[flying])
            q = lpos[flying] + lvel[flying] * tf[:, None]
            q[:, 2] -= 0.5 * g * tf ** 2
            landed = dt >= t_land[flying]
            q[landed, 2] = L + r
            v = lvel[flying].copy()
            v[:, 2] -= g * tf
            v[landed] = 0.0
            out = (q[:, 0] < 0) | (q[:, 0] >= Lx) | (q[:, 1] < 0) | (q[:, 1] >= Ly)
            ids = np.flatnonzero(flying)
            new = out & ~escaped[ids]
            for k in np.flatnonzero(new):
                esc_id.append(ids[k]); esc_t.append(times[s]); esc_p.append(q[k]); esc_v.append(v[k])
            escaped[ids[new]] = True
            q[out] = np.nan
            v[out] = np.nan
            p[flying] = q
            vel_s[s, flying] = v
        pos_s[s] = p

    with h5py.File(path, "w") as f:
        _root_attrs(f, "impact", _DECK.format(Lx=Lx, Ly=Ly, Lz=Lz, r=r, n=N, rho=density, rho_p=proj_density,
                                              g=g, a=proj_radius, U=velocity).replace(
                                                  'title = "synthetic"', "title = " + json.dumps(str(title))))
        if complete:
            f.attrs["complete"] = True
            f.attrs["wall_time"] = float(wall_time)
            f.attrs["steps"] = int(1000 * (n_snapshots - 1) if steps is None else steps)
            f.attrs["final_time"] = float(times[-1])
            f.attrs["energy_error"] = 0.0
        _write_common(f, pos_s, vel_s, times, np.full(N, r), density, L, (0.0, Lx, 0.0, Ly, 0.0, Lz),
                      porosity, _contacts_per_grain(n_side, n_side, nz), N)
        _energy(f, np.linspace(t_contact, t_contact + T, 41), 0.5 * m_p * velocity ** 2)
        im = f.create_group("impact")
        im.attrs["velocity"] = float(velocity)
        im.attrs["angle"] = 0.0
        im.attrs["radius"] = float(proj_radius)
        im.attrs["mass"] = float(m_p)
        im.attrs["density"] = float(proj_density)
        im.attrs["material"] = "projectile"
        im.attrs["g"] = float(g)
        im.attrs["surface_height"] = float(L)
        im.attrs["impact_point"] = np.array([xi, yi])
        im.attrs["bulk_density"] = float(rho_t)
        im.attrs["grain_radius"] = r
        im.attrs["t_contact"] = float(t_contact)
        im.attrs["bed_file"] = "synthetic-bed.h5"
        pr = f.create_group("projectile")
        tp = np.linspace(0.0, T, 50)
        zp = L + proj_radius - D_of(tp)
        vz = np.gradient(zp, tp)
        pr.create_dataset("time", data=t_contact + tp)
        pr.create_dataset("pos", data=np.column_stack([np.full(50, xi), np.full(50, yi), zp]))
        pr.create_dataset("vel", data=np.column_stack([np.zeros(50), np.zeros(50), vz]))
        pr.create_dataset("force", data=np.column_stack([np.zeros(50), np.zeros(50), m_p * np.gradient(vz, tp)]))
        e = f.create_group("ejecta")
        e.create_dataset("launch_time", data=np.where(ej, t_contact + t_l, np.nan))
        e.create_dataset("launch_pos", data=lpos)
        e.create_dataset("launch_vel", data=lvel)
        e.create_dataset("initial_pos", data=pos0)
        e.attrs["surface_level"] = float(L)
        es = f.create_group("escaped")
        M = len(esc_id)
        es.create_dataset("id", data=np.asarray(esc_id, dtype=np.int64).reshape(M))
        es.create_dataset("time", data=np.asarray(esc_t, dtype=float).reshape(M))
        es.create_dataset("pos", data=np.asarray(esc_p, dtype=float).reshape(M, 3))
        es.create_dataset("vel", data=np.asarray(esc_v, dtype=float).reshape(M, 3))

    i_d = int(np.argmax(D_of(tau)))
    return {
        "path": str(Path(path)), "n_grains": N, "grain_radius": r, "surface_height": L,
        "impact_point": (xi, yi), "time": times, "radius": R_of(tau), "depth": D_of(tau),
        "t_max_depth": float(times[i_d]), "max_depth": float(D_of(tau)[i_d]),
        "transient_radius": float(R_of(T)), "transient_time": float(times[-1]),
        "Z": float(Z), "zmodel_depth": float(zc), "mu": float(mu), "e_expected": 3.0 * mu,
        "n_ejecta": int(ej.sum()), "velocity": float(velocity), "proj_radius": float(proj_radius),
        "mass": m_p, "bulk_density": rho_t, "g": float(g),
        "pi_2": 3.22 * g * proj_radius / velocity ** 2,
        "pi_R": float(R_of(T)) * (rho_t / m_p) ** (1.0 / 3.0),
    }
