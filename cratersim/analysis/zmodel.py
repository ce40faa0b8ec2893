"""Maxwell's Z-model of the excavation flow, and its fit to the ejecta (paper section 4.3).

Geometry.  The flow centre lies on the impact axis (through the impact point, vertical) at
depth ``z_c >= 0`` below the surface plane ``z = L``: C = (x_i, y_i, L - z_c).  A point is
described from C by its distance ``r`` and the angle ``theta`` from the downward vertical.
The steady, incompressible flow ``u_r ~ r^(-Z)`` has the streamlines (Maxwell 1977)

    r = r0 (1 - cos theta)^(1/(Z-2))          r0: the streamline's label,

r0 being the streamline's distance from C on the horizontal plane through C (theta = 90 deg).

Centre at the surface (z_c = 0, the paper's Fig. 6).  The surface *is* that plane, so a
grain starting at (r, theta) is launched at the horizontal distance
``x = r0 = r / (1 - cos theta)^(1/(Z-2))`` from the impact point.

Centre below the surface (z_c > 0; Croft 1980's generalisation).  The streamlines are the
same curves about C; they rise through the plane of C and end where they meet the surface,
the plane at height z_c above C.  A surface point at horizontal distance x lies at
``r_s = sqrt(x^2 + z_c^2)``, ``cos theta_s = -z_c / r_s`` from C, on the streamline

    r0(x) = r_s (1 + z_c / r_s)^(-1/(Z-2)),

which grows monotonically from ``z_c 2^(-1/(Z-2))`` (x = 0) to infinity, so the launch
distance predicted for a grain is the unique root x of r0(x) = r0(grain) (Newton's method
in ln r_s: the equation is concave and increasing there, so it converges from any start).
A grain whose r0 is at most ``z_c 2^(-1/(Z-2))`` is on a streamline that meets the upward
axis below the surface: no prediction (nan).  z_c = 0 gives back the formula above.

Fit.  For the ejected grains (finite launch time, initial position below the surface, launch
distance > 0 and, when ``x_max`` is given, at most ``x_max``: the report passes the transient
crater radius, since the flow describes the excavation of the crater and grains that cross
the surface level further out are rim uplift or grains jostled by the passing wave) the residual of a grain is ``ln(x_predicted / x_actual)``, clipped to
+-ln(10) (a grain with no prediction counts as the clip); the objective is the rms of these
residuals.  It is minimised over Z in [2.05, 8] by a golden-section search (bracketed by a
coarse scan) for each depth of a grid of ``n_depth`` depths over [0, depth_max] (default:
the median launch distance), then refined by a golden-section search in depth between the
neighbours of the best grid depth (tolerances Z_TOL = 1e-4 in Z, DEPTH_TOL = 1e-4 depth_max).
The search uses at most ``max_grains`` grains (a fixed, seeded subsample); the reported
residual is over all grains used.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

CLIP = float(np.log(10.0))
Z_BOUNDS = (2.05, 8.0)
Z_TOL = 1e-4          # golden-section tolerance in Z
DEPTH_TOL = 1e-4      # ... in the centre depth, as a share of depth_max
_GR = (np.sqrt(5.0) - 1.0) / 2.0


def golden_section(fun, a, b, tol=1e-6, maxiter=200):
    """Minimise a unimodal ``fun`` on [a, b] by golden-section search: (x, f(x), n_evals)."""
    a, b = float(a), float(b)
    c = b - _GR * (b - a)
    d = a + _GR * (b - a)
    fc, fd = fun(c), fun(d)
    n = 2
    while abs(b - a) > tol and n < maxiter:
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - _GR * (b - a)
            fc = fun(c)
        else:
            a, c, fc = c, d, fd
            d = a + _GR * (b - a)
            fd = fun(d)
        n += 1
    x, fx = (c, fc) if fc <= fd else (d, fd)
    return x, fx, n


def _rel(initial_pos, impact_point, surface_level, depth):
    p = np.asarray(initial_pos, dtype=float).reshape(-1, 3)
    dx = p[:, 0] - impact_point[0]
    dy = p[:, 1] - impact_point[1]
    dz = p[:, 2] - (surface_level - depth)           # height above the flow centre
    rho = np.hypot(dx, dy)
    r = np.hypot(rho, dz)
    return rho, dz, r


def log_streamline_constant(rho, dz, r, Z):
    """ln r0 of the streamline through (horizontal distance rho, height dz above the centre)."""
    k = 1.0 / (Z - 2.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        # 1 - cos(theta) with cos(theta) = -dz / r, written without cancellation below the centre
        omc = np.where(dz >= 0, (r + dz) / r, rho ** 2 / (r * (r - dz)))
        return np.log(r) - k * np.log(omc)


def streamline_constant(initial_pos, impact_point, surface_level, Z, depth=0.0):
    """r0 of the streamline through each point (see the module docstring)."""
    rho, dz, r = _rel(initial_pos, impact_point, surface_level, depth)
    return np.exp(log_streamline_constant(rho, dz, r, Z))


def _log_x_from_log_r0(lr0, Z, depth):
    """ln of the surface distance where the streamline labelled r0 = exp(lr0) emerges; nan if none."""
    if depth <= 0:
        return np.array(lr0, dtype=float, copy=True)
    k = 1.0 / (Z - 2.0)
    lz = np.log(depth)
    valid = lr0 > lz - k * np.log(2.0)
    lr = np.where(valid, lr0, lz)
    # fixed-point start r_s ~ r0 (1 + z_c / r0)^k, then Newton on
    # F(y) = (1 + k) y - k ln(e^y + z_c) - ln r0, y = ln r_s  (F' in [1, 1 + k], F concave)
    y = lr + k * np.log1p(depth * np.exp(-lr))
    for _ in range(60):
        ey = np.exp(y)
        F = (1.0 + k) * y - k * np.log(ey + depth) - lr
        dF = (1.0 + k) - k * ey / (ey + depth)
        step = F / dF
        y = y - step
        if not valid.any() or np.max(np.abs(step[valid])) < 1e-13:
            break
    rs = np.exp(y)
    with np.errstate(invalid="ignore", divide="ignore"):
        lx = 0.5 * np.log(np.maximum(rs * rs - depth * depth, 0.0))
    return np.where(valid, lx, np.nan)


def predict_launch_distance(initial_pos, impact_point, surface_level, Z, depth=0.0):
    """Horizontal distance from the impact point at which the Z-model streamline through each
    initial position meets the surface (nan where it does not)."""
    rho, dz, r = _rel(initial_pos, impact_point, surface_level, depth)
    lr0 = log_streamline_constant(rho, dz, r, Z)
    return np.exp(_log_x_from_log_r0(lr0, Z, depth))


def streamline(Z, depth, x_launch, n=200):
    """Points (rho, z) of the streamline that reaches the surface at distance ``x_launch``:
    rho horizontal distance from the impact axis, z height relative to the surface (<= 0),
    from the flow centre (rho = 0, z = -depth) to the surface."""
    k = 1.0 / (Z - 2.0)
    rs = np.hypot(x_launch, depth)
    cos_s = -depth / rs
    r0 = rs / (1.0 - cos_s) ** k
    th = np.linspace(0.0, np.arccos(cos_s), n)
    r = r0 * (1.0 - np.cos(th)) ** k
    return r * np.sin(th), -r * np.cos(th) - depth


@dataclass(frozen=True)
class ZModelFit:
    """Best-fitting Z and flow-centre depth (m below the surface), rms ln residual, grains used."""
    Z: float
    depth: float
    residual: float
    n: int
    surface_level: float
    residual_paper: float          # the objective at the paper's Z = 3, centre at the surface
    fraction_predicted: float      # share of the grains whose streamline reaches the surface
    depth_max: float
    x_max: float | None = None     # launch distances used: at most this (None: all)

    def to_dict(self) -> dict:
        return asdict(self)


def _objective_factory(rho, dz0, lx_act, clip):
    def obj(Z, depth):
        dz = dz0 + depth
        r = np.hypot(rho, dz)
        lx = _log_x_from_log_r0(log_streamline_constant(rho, dz, r, Z), Z, depth)
        res = lx - lx_act
        res = np.where(np.isfinite(res), np.clip(res, -clip, clip), clip)
        return float(np.sqrt(np.mean(res * res)))
    return obj


def select_ejecta(initial_pos, launch_pos, impact_point, surface_level, x_max=None):
    """Mask of the grains usable for the fit: finite data, initial position below the surface,
    launch distance > 0 (and <= x_max if given)."""
    ip = np.asarray(initial_pos, dtype=float).reshape(-1, 3)
    lp = np.asarray(launch_pos, dtype=float).reshape(-1, 3)
    x = np.hypot(lp[:, 0] - impact_point[0], lp[:, 1] - impact_point[1])
    m = np.all(np.isfinite(ip), axis=1) & np.isfinite(x) & (x > 0) & (ip[:, 2] < surface_level)
    if x_max is not None:
        m &= x <= x_max
    return m


def fit_zmodel(initial_pos, launch_pos, impact_point, surface_level, *, Z_bounds=Z_BOUNDS,
               depth_max=None, n_depth=16, max_grains=4000, clip=CLIP, seed=0,
               fit_depth=True, x_max=None) -> ZModelFit:
    """Fit Z and the flow-centre depth to ejecta (definitions: module docstring).

    initial_pos, launch_pos: (n, 3) of the ejected grains; impact_point (x, y); surface_level:
    the height of the surface plane.  fit_depth False: the centre stays at the surface.
    x_max: use only grains launched within this distance of the impact point.
    """
    ip = np.asarray(initial_pos, dtype=float).reshape(-1, 3)
    lp = np.asarray(launch_pos, dtype=float).reshape(-1, 3)
    m = select_ejecta(ip, lp, impact_point, surface_level, x_max)
    ip, lp = ip[m], lp[m]
    n = int(ip.shape[0])
    nan = float("nan")
    if n < 3:
        return ZModelFit(nan, nan, nan, n, float(surface_level), nan, nan, nan, x_max)
    x_act = np.hypot(lp[:, 0] - impact_point[0], lp[:, 1] - impact_point[1])
    rho = np.hypot(ip[:, 0] - impact_point[0], ip[:, 1] - impact_point[1])
    dz0 = ip[:, 2] - surface_level                     # height above the surface (< 0)
    full = _objective_factory(rho, dz0, np.log(x_act), clip)
    if n > max_grains:
        sub = np.sort(np.random.default_rng(seed).choice(n, size=max_grains, replace=False))
        obj = _objective_factory(rho[sub], dz0[sub], np.log(x_act[sub]), clip)
    else:
        obj = full
    if depth_max is None:
        depth_max = float(np.median(x_act))
    zlo, zhi = float(Z_bounds[0]), float(Z_bounds[1])
    # coarse scan in ln(Z - 2) brackets the golden-section search
    zs = 2.0 + np.exp(np.linspace(np.log(zlo - 2.0), np.log(zhi - 2.0), 10))

    def best_Z(depth, bracket=None):
        if bracket is None:
            vals = [obj(z, depth) for z in zs]
            i = int(np.argmin(vals))
            a, b = zs[max(i - 1, 0)], zs[min(i + 1, len(zs) - 1)]
        else:
            a, b = bracket
        Z, fz, _ = golden_section(lambda z: obj(z, depth), a, b, tol=Z_TOL)
        return Z, fz

    depths = np.linspace(0.0, depth_max, n_depth) if fit_depth and depth_max > 0 else np.array([0.0])
    grid = [best_Z(d) for d in depths]
    i = int(np.argmin([g[1] for g in grid]))
    Zb, db = grid[i][0], float(depths[i])
    if depths.size > 1:
        lo, hi = depths[max(i - 1, 0)], depths[min(i + 1, depths.size - 1)]
        zbr = (max(zlo, Zb - 1.0), min(zhi, Zb + 1.0))
        cache = {}

        def fd(d):
            Z, fz = best_Z(d, zbr)
            cache[d] = Z
            return fz

        dref, fref, _ = golden_section(fd, lo, hi, tol=DEPTH_TOL * max(depth_max, 1e-30))
        if fref <= grid[i][1]:
            db, Zb = float(dref), cache[dref]
    resid = full(Zb, db)
    # share of the grains with a prediction
    dz = dz0 + db
    lx = _log_x_from_log_r0(log_streamline_constant(rho, dz, np.hypot(rho, dz), Zb), Zb, db)
    frac = float(np.mean(np.isfinite(lx)))
    return ZModelFit(Z=float(Zb), depth=float(db), residual=resid, n=n, surface_level=float(surface_level),
                     residual_paper=full(3.0, 0.0), fraction_predicted=frac, depth_max=float(depth_max),
                     x_max=None if x_max is None else float(x_max))
