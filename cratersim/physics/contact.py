"""Hertz spring-dashpot contact with a Coulomb slider: closed forms and damping calibration.

Implements docs/model.md section 2 (Wada, Senshu & Matsui, eqs. 1-8) and the time-step
limits of section 6. Everything here is plain Python/numpy, evaluated once per deck;
the per-pair work happens in cratersim.kernels.

Normal force (secant Hertz stiffness at the current overlap d):
    k_n   = (4/3) E* sqrt(R* d)              f_el = k_n d = (4/3) E* sqrt(R*) d^(3/2)
    eta_n = alpha sqrt(m* k_n)               f_n  = max(0, f_el + eta_n v_closing)
Tangential: k_s = k_n / (2 (1 + nu)), eta_s = alpha_t sqrt(m* k_s) with alpha_t = alpha_paper(e)
in both damping models: the tangential spring is not Hertzian in its own displacement, so the
linear-oscillator formula (eq. 8) is the paper's and the natural one; it also keeps the
tangential dashpot stable (alpha_t <= 2), where the calibrated normal alpha for e -> 0 (about
10.7) acting on the 2/7 m effective mass of a rolling sphere would not be at dt ~ t_c / 25.

alpha is the damping multiplier:
  * "paper":      alpha = 2 / sqrt(1 + (pi / ln e)^2)    (eq. 8, exact for a *linear* spring)
  * "calibrated": alpha chosen so that a Hertz contact with this d^(1/4) dashpot realises
                  exactly the restitution e asked for.  With this dashpot form the rebound
                  speed ratio is independent of impact speed (Antypov & Elliott 2011), so
                  alpha(e) is a universal function, found here by integrating the
                  dimensionless contact ODE  s'' = -s^(3/2) - alpha s^(1/4) s'  (with the same
                  no-attraction clamp as the kernels) and inverting it.  The closed form
                  alpha ~ sqrt(5) / sqrt(1 + (pi / ln e)^2) is its first approximation.
e = 0 means critical damping of the linear oscillator (alpha = 2) in the paper variant and
the smallest alpha that gives no rebound in the calibrated variant; never log(0).
"""
from __future__ import annotations

import math
from functools import lru_cache

from numba import njit

DAMPING_MODELS = ("calibrated", "paper")


def effective_modulus(E1: float, nu1: float, E2: float | None, nu2: float | None) -> float:
    """E* = 1 / (pi (delta_1 + delta_2)), delta = (1 - nu^2) / (pi E).  E2=None: rigid partner."""
    s = (1.0 - nu1 * nu1) / E1
    if E2 is not None:
        s += (1.0 - nu2 * nu2) / E2
    return 1.0 / s


def shear_ratio(nu1: float, nu2: float | None = None) -> float:
    """k_s / k_n = 1 / (2 (1 + nu)); for unlike materials nu is the mean of the two."""
    nu = nu1 if nu2 is None else 0.5 * (nu1 + nu2)
    return 1.0 / (2.0 * (1.0 + nu))


def alpha_paper(e: float) -> float:
    """Eq. (8): eta = 2 sqrt(m k / (1 + (pi/ln e)^2)); e=0 -> 2 (critical), e=1 -> 0."""
    if e >= 1.0:
        return 0.0
    if e <= 0.0:
        return 2.0
    le = math.log(e)
    return 2.0 / math.sqrt(1.0 + (math.pi / le) ** 2)


@njit(cache=True)
def _force(s: float, v: float, a: float) -> float:
    """-max(0, s^1.5 + a s^0.25 v) for s clipped at 0 (the powers by square roots: cheaper than
    pow; docs/performance.md)."""
    q = math.sqrt(max(s, 0.0))
    return -max(0.0, q * q * q + a * math.sqrt(q) * v)


@njit(cache=True)
def _rebound_scalar(a: float, h: float) -> float:
    """Restitution of s'' = -max(0, s^1.5 + a s^0.25 s'), s(0)=0, s'(0)=1 (RK4, step h)."""
    s = 0.0
    v = 1.0
    for _ in range(int(200.0 / h)):
        k1s = v; k1v = _force(s, v, a)
        s2 = s + 0.5 * h * k1s; v2 = v + 0.5 * h * k1v
        k2s = v2; k2v = _force(s2, v2, a)
        s3 = s + 0.5 * h * k2s; v3 = v + 0.5 * h * k2v
        k3s = v3; k3v = _force(s3, v3, a)
        s4 = s + h * k3s; v4 = v + h * k3v
        k4s = v4; k4v = _force(s4, v4, a)
        sn = s + h / 6.0 * (k1s + 2.0 * k2s + 2.0 * k3s + k4s)
        vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        if sn <= 0.0 and vn < 0.0:
            w = s / (s - sn)
            return -(v + w * (vn - v))
        s = sn
        v = vn
    return 0.0


def restitution_of_alpha(alpha: float, h: float = 2e-4) -> float:
    """Realised Hertz restitution for damping multiplier alpha (universal, speed-free)."""
    return float(_rebound_scalar(float(alpha), h))


#: below this restitution the calibrated dashpot would have to be so strong that it sets the
#: time step; e = 0 asks for the dashpot that realises E_MIN_CALIBRATED (documented).
E_MIN_CALIBRATED = 0.01


@lru_cache(maxsize=256)
def alpha_calibrated(e: float) -> float:
    """alpha such that the damped Hertz contact rebounds with exactly restitution e (to 1e-13 in
    e, or to the last bits of the bracket): the restitution falls with alpha; a bracket by
    doubling, then regula falsi with the Illinois rule (6-13 rebounds instead of bisection's
    51, a share of the warm start: docs/performance.md)."""
    if e >= 1.0:
        return 0.0
    e = max(e, E_MIN_CALIBRATED)
    lo, hi = 0.0, 1.0
    flo = 1.0 - e  # restitution_of_alpha(0) = 1: no damping
    fhi = restitution_of_alpha(hi) - e
    while fhi > 0.0:
        lo, flo = hi, fhi
        hi *= 2.0
        fhi = restitution_of_alpha(hi) - e
    if fhi == 0.0:
        return float(hi)
    side = 0  # (from here on fhi < 0: a new hi has f < -1e-13)
    for _ in range(200):
        if hi - lo <= 1e-15 * hi:
            break
        mid = (lo * fhi - hi * flo) / (fhi - flo)
        if not lo < mid < hi:
            mid = 0.5 * (lo + hi)
        f = restitution_of_alpha(mid) - e
        if abs(f) <= 1e-13:
            return float(mid)
        if f > 0.0:
            lo, flo = mid, f
            if side > 0:
                fhi *= 0.5
            side = 1
        else:
            hi, fhi = mid, f
            if side < 0:
                flo *= 0.5
            side = -1
    return float(0.5 * (lo + hi))


def damping_alpha(e: float, model: str) -> float:
    if model == "paper":
        return alpha_paper(e)
    if model == "calibrated":
        return alpha_calibrated(e)
    raise ValueError(f"damping model {model!r}: allowed {DAMPING_MODELS}")


# ---- time scales (docs/model.md section 6) -------------------------------------------------

def rayleigh_time(r: float, rho: float, E: float, nu: float) -> float:
    G = E / (2.0 * (1.0 + nu))
    return math.pi * r * math.sqrt(rho / G) / (0.1631 * nu + 0.8766)


def hertz_contact_time(m_eff: float, R_eff: float, E_eff: float, v: float) -> float:
    """Elastic Hertz contact duration t_c = 2.87 (m*^2 / (R* E*^2 v))^(1/5)."""
    v = max(v, 1e-12)
    return 2.868265699 * (m_eff * m_eff / (R_eff * E_eff * E_eff * v)) ** 0.2


def hertz_peak_overlap(m_eff: float, R_eff: float, E_eff: float, v: float) -> float:
    """delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)."""
    return (15.0 * m_eff * v * v / (16.0 * E_eff * math.sqrt(R_eff))) ** 0.4


def hertz_peak_force(m_eff: float, R_eff: float, E_eff: float, v: float) -> float:
    d = hertz_peak_overlap(m_eff, R_eff, E_eff, v)
    return 4.0 / 3.0 * E_eff * math.sqrt(R_eff) * d ** 1.5
