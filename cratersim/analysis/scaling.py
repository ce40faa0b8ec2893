"""Gravity-regime pi-scaling of the crater radius (Wada, Senshu & Matsui, section 4.1; Schmidt 1980).

    pi_R = R (rho_t / m_p)^(1/3)        R crater radius, rho_t bulk target density, m_p projectile mass
    pi_2 = 3.22 g a / U^2               g gravity, a projectile radius, U impact speed
    pi_R = K pi_2^(-beta)               the power law (beta > 0: larger pi_2, smaller crater)

The fit is ordinary least squares of ``ln pi_R = ln K - beta ln pi_2`` (every run weighted
equally).  1-sigma uncertainties come from the residual scatter:
s^2 = sum(res^2) / (n - 2), var(beta) = s^2 / Sxx, var(ln K) = s^2 (1/n + mean(ln pi_2)^2 / Sxx)
with Sxx = sum((ln pi_2 - mean)^2); K_err = K * sigma(ln K).  With two runs the line is exact
and the uncertainties are nan.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: the paper's DEM result (U = 100, 300, 600 m/s; a = 2, 3, 4 mm; epsilon 0.4, mu 0.5)
PAPER_LAW = {"name": "Wada et al. DEM", "K": 0.89, "beta": 0.165,
             "reference": "Wada, Senshu & Matsui (2006), Fig. 4"}

#: experimental laws quoted by the paper (Fig. 4)
EXPERIMENTAL_LAWS = (
    {"name": "quartz sand", "K": 0.71, "beta": 0.175, "reference": "Schmidt (1980)"},
    {"name": "dry sand", "K": 0.84, "beta": 0.17, "reference": "Schmidt & Housen (1987)"},
    {"name": "wet sand", "K": 0.8, "beta": 0.22, "reference": "Schmidt & Housen (1987)"},
)

ALL_LAWS = (PAPER_LAW,) + EXPERIMENTAL_LAWS


def pi_R(R, rho_t, m_p):
    """Normalised crater radius ``R (rho_t / m_p)^(1/3)``."""
    return np.asarray(R, dtype=float) * np.cbrt(np.asarray(rho_t, dtype=float) / np.asarray(m_p, dtype=float))


def pi_2(g, a, U):
    """Gravity-scaled size ``3.22 g a / U^2``."""
    return 3.22 * np.asarray(g, dtype=float) * np.asarray(a, dtype=float) / np.asarray(U, dtype=float) ** 2


def law(pi2, K, beta):
    """``K pi_2^(-beta)``."""
    return K * np.asarray(pi2, dtype=float) ** (-beta)


@dataclass(frozen=True)
class ScalingFit:
    """pi_R = K pi_2^(-beta): estimates, 1-sigma uncertainties, number of runs, rms of ln residuals."""
    K: float
    beta: float
    K_err: float
    beta_err: float
    lnK_err: float
    n: int
    rms_log_residual: float

    def to_dict(self) -> dict:
        return asdict(self)


def fit_pi_scaling(pi2, piR) -> ScalingFit:
    """Least-squares fit of ``ln pi_R = ln K - beta ln pi_2``; beta is returned positive for a
    falling law (the paper's 0.165).  Needs >= 2 finite, positive points with distinct pi_2."""
    x = np.asarray(pi2, dtype=float).ravel()
    y = np.asarray(piR, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError("pi2 and piR must have the same length")
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    lx, ly = np.log(x[ok]), np.log(y[ok])
    n = lx.size
    if n < 2:
        raise ValueError(f"the pi-scaling fit needs at least 2 runs with finite pi_2, pi_R > 0 (got {n})")
    xm = lx.mean()
    sxx = float(np.sum((lx - xm) ** 2))
    if not sxx > 0:
        raise ValueError("the pi-scaling fit needs runs with different pi_2")
    slope = float(np.sum((lx - xm) * (ly - ly.mean())) / sxx)
    icpt = float(ly.mean() - slope * xm)
    res = ly - (icpt + slope * lx)
    if n > 2:
        s2 = float(np.sum(res ** 2) / (n - 2))
        slope_err = np.sqrt(s2 / sxx)
        icpt_err = np.sqrt(s2 * (1.0 / n + xm ** 2 / sxx))
    else:
        slope_err = icpt_err = float("nan")
    K = float(np.exp(icpt))
    return ScalingFit(K=K, beta=-slope, K_err=float(K * icpt_err), beta_err=float(slope_err),
                      lnK_err=float(icpt_err), n=int(n), rms_log_residual=float(np.sqrt(np.mean(res ** 2))))


def compare_laws(pi2, piR, fit: ScalingFit | None = None) -> list[dict]:
    """One row per law (this fit first if given, then the paper's, then the experiments):
    name, K, beta, their uncertainties where known, and ``rms_log_dev`` = the rms over the runs
    of ln(measured pi_R / law pi_R) (``mean_ratio`` = mean of measured / law)."""
    x = np.asarray(pi2, dtype=float).ravel()
    y = np.asarray(piR, dtype=float).ravel()
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    rows = []
    laws = []
    if fit is not None:
        laws.append({"name": "this fit", "K": fit.K, "beta": fit.beta, "K_err": fit.K_err,
                     "beta_err": fit.beta_err, "reference": f"{fit.n} runs"})
    laws.extend(dict(l) for l in ALL_LAWS)
    for l in laws:
        row = {"name": l["name"], "K": l["K"], "beta": l["beta"], "K_err": l.get("K_err"),
               "beta_err": l.get("beta_err"), "reference": l["reference"]}
        if ok.any():
            pred = law(x[ok], l["K"], l["beta"])
            dev = np.log(y[ok] / pred)
            row["rms_log_dev"] = float(np.sqrt(np.mean(dev ** 2)))
            row["mean_ratio"] = float(np.mean(y[ok] / pred))
        else:
            row["rms_log_dev"] = None
            row["mean_ratio"] = None
        rows.append(row)
    return rows
