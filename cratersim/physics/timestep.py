"""The time step: its limits from the contact time scales (docs/model.md sec. 6), fixed or
following the flow (the adaptive step's limits, kernels.DT_*)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from .contact import hertz_contact_time, rayleigh_time
from .tables import Tables


@dataclass
class StepLimits:
    rayleigh: float
    hertz: float
    v_max: float
    dt: float
    limit: str  # which limit set dt
    safety: float


def time_step(deck, tables: Tables, grain_mat: int, rmin: float, v_max: float,
              body: tuple[float, float, int] | None = None) -> StepLimits:
    """dt = safety * min(t_Rayleigh, t_Hertz(v_max) / 5)  (docs/model.md sec. 6).

    t_Hertz is the elastic Hertz contact duration at the largest expected closing speed,
    for grain-grain and (with a body of radius rb, mass mb, material mb_mat) grain-body.
    Dividing it by 5 makes safety=0.2 resolve the fastest contact with at least 25 steps.
    """
    g = grain_mat
    tR = rayleigh_time(rmin, tables.rho[g], tables.E[g], tables.nu[g])
    m = 4.0 / 3.0 * math.pi * rmin ** 3 * tables.rho[g]
    tc = hertz_contact_time(m / 2, rmin / 2, tables.est[g, g], v_max)
    if body is not None:
        rb, mb, bm = body
        tcb = hertz_contact_time(m * mb / (m + mb), rmin * rb / (rmin + rb), tables.est[g, bm], v_max)
        tc = min(tc, tcb)
    s = deck.time.safety
    if deck.time.dt != "auto":
        return StepLimits(tR, tc, v_max, float(deck.time.dt), "deck (time.dt)", s)
    if tR <= tc / 5:
        return StepLimits(tR, tc, v_max, s * tR, "Rayleigh time", s)
    return StepLimits(tR, tc, v_max, s * tc / 5, f"Hertz contact time at {v_max:.3g} m/s", s)


def follows_flow(deck) -> bool:
    """Whether the deck's time step follows the flow (time.adaptive, with time.dt = "auto")."""
    return deck.time.dt == "auto" and bool(deck.time.adaptive)


def adaptive_limits(deck, tables: Tables, grain_mat: int, rmin: float,
                    body: tuple[float, float, int] | None = None) -> tuple[float, float, float, float]:
    """fp[13:17] of the adaptive time step (kernels.DT_*): the largest dt, safety x t_Rayleigh, and
    the prefactors P of dt = P v^(-1/5) = safety x t_Hertz(v) / 5 for grain-grain, grain-wall
    and (with a body (rb, mb, material)) grain-body contacts at closing speed v: time_step's
    rule, at the closing speed the kernel measures.  The walls' P: the grain against a wall of
    the walls' material (rigid without one), which time_step does not take (its speed is U)."""
    g = grain_mat
    s = deck.time.safety
    tR = rayleigh_time(rmin, tables.rho[g], tables.E[g], tables.nu[g])
    m = 4.0 / 3.0 * math.pi * rmin ** 3 * tables.rho[g]
    p_gg = s * hertz_contact_time(m / 2, rmin / 2, tables.est[g, g], 1.0) / 5.0
    p_gw = s * hertz_contact_time(m, rmin, tables.estw[g], 1.0) / 5.0
    p_gb = 0.0
    if body is not None:
        rb, mb, bm = body
        p_gb = s * hertz_contact_time(m * mb / (m + mb), rmin * rb / (rmin + rb), tables.est[g, bm], 1.0) / 5.0
    return s * tR, p_gg, p_gw, p_gb
