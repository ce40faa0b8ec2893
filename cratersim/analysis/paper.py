"""The paper's numbers (Wada, Senshu & Matsui 2006; docs/model.md) and how they carry to a run.

The paper's run: quartz grains of radius 1 mm, an aluminium sphere of radius 3 mm at 300 m/s,
g = 9.8 m/s^2 (pi_2 = 1.05e-6).  It reports the transient crater radius 4.95 cm, formed at
about 40 ms after contact, the maximum depth at about 25 ms, the excavation flow of the Z-model
with Z = 3 and the flow centre at the surface, porosity about 43 %, and pi_R = 0.89 pi_2^-0.165
over its nine runs.  For the ejecta it says only that V(>v) agrees with experiments; the
experimental law for sand (Housen & Holsapple 2011) has the slope -3 mu with mu = 0.41.

Times of another run.  In the gravity regime the crater grows on the time scale sqrt(R / g).
:func:`time_scale` is ``sqrt((R_law / R_law,paper) (9.8 / g))`` with ``R_law`` the paper's law
``0.89 pi_2^-0.165 (m_p / rho_t)^(1/3)`` for the run and for the paper's projectile (3 mm,
2700 kg/m^3, 300 m/s, 9.8 m/s^2) on the run's bed: 1 for the paper's run, 1/2 for the scaled
run at 4 g and equal pi_2 and a.  The paper's 5 / 25 / 40 ms become ``scale x`` those.
"""
from __future__ import annotations

import math

from . import scaling as _scaling

G0 = 9.8
U0 = 300.0
A0 = 3.0e-3
RHO_P0 = 2700.0
TRANSIENT_RADIUS = 0.0495        # m, U = 300 m/s, a = 3 mm
T_MAX_DEPTH = 0.025              # s after contact
T_TRANSIENT = 0.040              # s after contact
SECTION_TIMES = (0.005, 0.025, 0.040)     # the paper's Fig. 3
Z = 3.0
CENTRE_DEPTH = 0.0
POROSITY = 0.43
HH_MU = 0.41                     # Housen & Holsapple (2011), sand
HH_SLOPE = -3.0 * HH_MU
#: a run whose end (after contact) is short of this share of the expected transient time is partial
PARTIAL_TOLERANCE = 0.95
#: pi_2 within this relative distance of the paper's run counts as the paper's pi_2
PI2_MATCH = 0.02


def paper_pi_2() -> float:
    return float(_scaling.pi_2(G0, A0, U0))


def law_radius(imp) -> float:
    """The paper's law 0.89 pi_2^-0.165 as a radius (m) for a run's /impact parameters."""
    pi2 = float(_scaling.pi_2(imp["g"], imp["radius"], imp["velocity"]))
    piR = float(_scaling.law(pi2, _scaling.PAPER_LAW["K"], _scaling.PAPER_LAW["beta"]))
    return piR * (imp["mass"] / imp["bulk_density"]) ** (1.0 / 3.0)


def _paper_imp(imp) -> dict:
    m0 = 4.0 / 3.0 * math.pi * A0 ** 3 * RHO_P0
    return {"g": G0, "radius": A0, "velocity": U0, "mass": m0, "bulk_density": imp["bulk_density"]}


def time_scale(imp) -> float:
    """Factor from the paper's times to this run's (module docstring)."""
    try:
        return math.sqrt(law_radius(imp) / law_radius(_paper_imp(imp)) * G0 / imp["g"])
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return float("nan")


def matches_paper_run(imp, tol=PI2_MATCH) -> bool:
    """Same pi_2 (within ``tol``) and the same projectile radius as the paper's 300 m/s, 3 mm run:
    the paper's measured radius 4.95 cm applies (in the gravity regime)."""
    pi2 = float(_scaling.pi_2(imp["g"], imp["radius"], imp["velocity"]))
    p0 = paper_pi_2()
    return abs(pi2 / p0 - 1.0) <= tol and abs(imp["radius"] / A0 - 1.0) <= tol


def paper_radius(imp) -> tuple[float, str]:
    """(the paper's transient radius for this run, where it comes from)."""
    if matches_paper_run(imp):
        return TRANSIENT_RADIUS, "the paper's run: pi_2 = 1.05e-6, a = 3 mm"
    return law_radius(imp), "the paper's law 0.89 pi_2^-0.165 at this pi_2"
