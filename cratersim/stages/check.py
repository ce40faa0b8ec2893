"""Decks that validate but cannot run: the physical refusals.

Each refusal names the key, says why the run would fail or come out wrong, and what to change
(man/cratersim.1, STABILITY).  Bed decks are checked by :func:`load_runnable` (what `check`,
`deposit` and the demo load), so that they refuse alike; impact decks by
stages.impact.refuse_impact, which needs the bed.  deck.py only validates.
"""
from __future__ import annotations

import math
from pathlib import Path

from ..deck import Deck, load_deck_any
from ..errors import DeckError


def load_runnable(path: str | Path, overrides: list[str] | None = None) -> tuple[Deck, str]:
    """:func:`cratersim.deck.load_deck_any`, then a bed deck's physical refusals."""
    deck, text = load_deck_any(path, overrides)
    refuse_periodic(deck)
    if deck.impact is None:
        refuse_unrunnable_bed(deck)  # an impact deck is checked against its bed by the impact stage
    return deck, text



#: alpha x time.safety above which a normal dashpot is too stiff for the automatic time step:
#: the solver books the dashpot's work with a predicted full-step velocity, so the energy budget
#: of a head-on grain pair is off by 2 % at 0.6, 11 % at 1.5 and 25 % at 2.15 (restitution 0)
DASHPOT_SAFETY_LIMIT = 0.6
#: largest predicted (eta_n / m*) dt of a contact pressed by the bed's own weight: the explicit
#: dashpot is unstable near 2 (a 200-grain bed at 100 g blew up at a measured 1.8)
STATIC_DASHPOT_LIMIT = 1.5
#: ... and what the time.safety a refusal recommends brings it down to
STATIC_DASHPOT_TARGET = 1.0


def _ceil2(x: float) -> float:
    """x rounded up to two significant digits (a bound the user can type)."""
    if x <= 0 or not math.isfinite(x):
        return x
    p = 10.0 ** (math.floor(math.log10(x)) - 1)
    return math.ceil(x / p - 1e-9) * p


def _floor2(x: float) -> float:
    if x <= 0 or not math.isfinite(x):
        return x
    p = 10.0 ** (math.floor(math.log10(x)) - 1)
    return math.floor(x / p + 1e-9) * p


def _restitution_key(deck: "Deck", m1: str, m2: str) -> str:
    for i, p in enumerate(deck.contact.pairs):
        if set(p.materials) == {m1, m2} and p.restitution is not None:
            return f"contact.pairs[{i}].restitution"
    return "contact.restitution"


def _restitution_for_alpha(alpha: float, model: str) -> float:
    """The restitution whose dashpot multiplier is alpha (the inverse of damping_alpha)."""
    from ..physics.contact import restitution_of_alpha
    if model == "paper":
        if alpha >= 2.0:
            return 0.0
        return math.exp(-math.pi / math.sqrt((2.0 / alpha) ** 2 - 1.0))
    return restitution_of_alpha(alpha)


def refuse_stiff_dashpots(deck: "Deck", partners: list[str]) -> None:
    """Grain-grain (and grain-projectile) normal dashpots too stiff for the automatic time step."""
    if deck.time.dt != "auto":
        return  # a hand-set dt is the user's: the guards watch it
    from ..physics.contact import damping_alpha
    s = deck.time.safety
    g = deck.particles.material
    for other in partners:
        e, _ = deck.pair_coefficients(g, other)
        a = damping_alpha(e, deck.contact.damping)
        if a * s <= DASHPOT_SAFETY_LIMIT:
            continue
        key = _restitution_key(deck, g, other)
        e_min = _ceil2(_restitution_for_alpha(DASHPOT_SAFETY_LIMIT / s, deck.contact.damping))
        which = "grain-grain" if other == g else f"grain-{other}"
        alt = ', or contact.damping = "paper"' if deck.contact.damping == "calibrated" and 2.0 * s <= DASHPOT_SAFETY_LIMIT else ""
        raise DeckError(
            f"{key} = {e:g} ({which} contacts, {deck.contact.damping} damping): its normal dashpot "
            f"(alpha = {a:.3g}) is too stiff for the automatic time step at time.safety = {s:g} "
            f"(alpha x safety = {a * s:.2f} > {DASHPOT_SAFETY_LIMIT}): the solver books the dashpot's "
            f"work with a predicted velocity, so the energy budget of every collision would be off by "
            f"up to {'25' if a * s > 1.5 else '11' if a * s > 0.9 else '4'} % and the energy guard would "
            f"see energy appear from nowhere. Set time.safety <= {_floor2(DASHPOT_SAFETY_LIMIT / a):.2g}, "
            f"or {key} >= {e_min:.2g}{alt}.")


def static_dashpot_numbers(deck: "Deck", tables, n: int, r: float, dt: float, g: float) -> list:
    """Predicted (eta_n / m*) dt of the contacts that carry the bed's weight.

    n grains of radius r on the floor of the box: mean floor force f = n m g / n_floor
    (n_floor = the grains of one layer at areal fraction 0.55), twice that on the most loaded
    floor contact (force chains), f on a grain-grain contact of the bottom layer; each pressed
    to its Hertz overlap, where the secant stiffness is k_n = K^(2/3) f^(1/3).
    Returns [(number, contacts, restitution key, restitution)].
    """
    if g <= 0 or not deck.walls.enabled:
        return []
    L = deck.box.size
    m = 4.0 / 3.0 * math.pi * r ** 3 * float(tables.rho[0])
    n_floor = max(1.0, min(float(n), 0.55 * L[0] * L[1] / (math.pi * r * r)))
    f = n * m * g / n_floor
    out = []
    K = 4.0 / 3.0 * float(tables.estw[0]) * math.sqrt(r)
    kn = K ** (2.0 / 3.0) * (2.0 * f) ** (1.0 / 3.0)
    out.append((float(tables.alphw[0, 0]) * math.sqrt(kn / m) * dt, "floor", "walls.restitution",
                deck.walls.restitution))
    K = 4.0 / 3.0 * float(tables.est[0, 0]) * math.sqrt(0.5 * r)
    kn = K ** (2.0 / 3.0) * f ** (1.0 / 3.0)
    e, _ = deck.pair_coefficients(deck.particles.material, deck.particles.material)
    out.append((float(tables.alph[0, 0, 0]) * math.sqrt(kn / (0.5 * m)) * dt, "grain-grain",
                _restitution_key(deck, deck.particles.material, deck.particles.material), e))
    return out


def refuse_static_load(deck: "Deck", stages: list) -> None:
    """stages: [(tables, n, r, dt, label)].  Refuse when the bed's weight makes a dashpot unstable."""
    if deck.time.dt != "auto":
        return
    worst = None
    for tables, n, r, dt, label in stages:
        for num, where, key, e in static_dashpot_numbers(deck, tables, n, r, dt, deck.gravity.g):
            if worst is None or num > worst[0]:
                worst = (num, where, key, e, dt, label, float(tables.E[0]))
    if worst is None or worst[0] <= STATIC_DASHPOT_LIMIT:
        return
    num, where, key, e, dt, label, E = worst
    s = deck.time.safety
    raise DeckError(
        f"gravity.g = {deck.gravity.g:g} m/s^2: the bed's own weight presses the {where} contacts so hard "
        f"that the automatic time step of {label} (dt = {dt:.3g} s at E = {E:.3g} Pa) does not resolve their "
        f"dashpot ({key} = {e:g}): (eta_n / m*) dt = {num:.2f} predicted, and the explicit dashpot is "
        f"unstable near 2, so the run would blow up once the bed is pressed (exit 3). The automatic dt "
        f"only looks at collisions, not at the static load. Set time.safety <= "
        f"{_floor2(s * STATIC_DASHPOT_TARGET / num):.2g} (now {s:g}), or a lower gravity.g.")


def refuse_far_adhesion(deck: "Deck", tables, rmin: float, rmax: float) -> None:
    """JKR adhesion (contact.surface_energy) whose break separation the kernels would not reach:
    a contact that holds is evaluated out to a gap of kernels.JKR_REACH (r_i + r_j) (walls: r_i),
    and must stay in the Verlet list (its skin shrinks to kernels.SKIN_MIN of the deck's).  The
    break separation 3 (pi gamma / (8 E*))^(2/3) R*^(1/3) is bounded at R* = the largest radius."""
    from ..kernels import ALPHA_GAMMA, JKR_REACH, SKIN_MIN
    reach = 0.5 * min(JKR_REACH * rmin, SKIN_MIN * deck.neighbour.skin * rmax)
    cases = [(float(tables.alph[a, b, ALPHA_GAMMA]), float(tables.est[a, b]))
             for a in range(len(tables.names)) for b in range(len(tables.names))]
    if deck.walls.enabled:
        cases += [(float(tables.alphw[a, ALPHA_GAMMA]), float(tables.estw[a])) for a in range(len(tables.names))]
    for gam, est in cases:
        if gam <= 0:
            continue
        brk = 3.0 * (math.pi * gam / (8.0 * est)) ** (2.0 / 3.0) * rmax ** (1.0 / 3.0)
        if brk > reach:
            fit = _floor2(8.0 * est / math.pi * (reach / (3.0 * rmax ** (1.0 / 3.0))) ** 1.5)
            raise DeckError(
                f"contact.surface_energy: a JKR work of adhesion of {gam:g} J/m^2 on a modulus E* = {est:.3g} Pa "
                f"breaks contacts only at a gap of {brk:.3g} m, more than the {reach:.3g} m out to which "
                f"cratersim follows a contact that holds (kernels.JKR_REACH of the smallest grain, half the "
                f"smallest Verlet skin). Lower contact.surface_energy (and walls.surface_energy, the pairs') "
                f"to at most {fit:.2g} J/m^2 or raise the Young's modulus.")


def refuse_periodic(deck: "Deck") -> None:
    """A periodic side (box.periodic) on an edge too short for the nearest image: the neighbour list
    holds its cells of at least 2 r_max + skin, and a pair must meet one image of the other grain,
    so the edge must hold two such cells."""
    if not deck.box.periodic:
        return
    rmax = deck.particles.r_max
    reach = 2.0 * rmax + deck.neighbour.skin * rmax
    L = deck.box.size
    for a in deck.box.periodic:
        k = "xy".index(a)
        if L[k] < 2.0 * reach:
            raise DeckError(
                f"box.periodic = {list(deck.box.periodic)}: box.size[{k}] = {L[k]:g} m is too short for a periodic "
                f"{a} side: it must hold two grain diameters plus the skin twice, 2 (2 r_max + neighbour.skin r_max) "
                f"= {2.0 * reach:.4g} m (r_max = {rmax:g} m), so that a grain meets one image of another across "
                f"the seam. Enlarge box.size[{k}] or drop {a!r} from box.periodic.")


def refuse_unrunnable_bed(deck: "Deck") -> None:
    """A bed deck that validates but whose deposit cannot run, or would write a wrong bed."""
    from ..physics.tables import build_tables, material_names
    from ..physics.timestep import time_step
    from ..physics.contact import hertz_peak_overlap
    from .deposit import plan
    d, p, g = deck.deposit, deck.particles, deck.gravity.g
    r = p.nominal_radius
    # 1. the grains must fall before the first settling check, or the placement is the "bed"
    ci = d.check_interval
    if g * ci < d.settle_speed and 0.5 * g * ci * ci < d.settle_ke * r:
        t_need = min(d.settle_speed / g, math.sqrt(2.0 * d.settle_ke * r / g)) if g > 0 else math.inf
        fix = (f"raise deposit.check_interval to at least {_ceil2(2.0 * t_need):.2g} s, or deposit at a larger g "
               f"and give the impact deck its own [gravity] g = {g:g}" if g > 0 else
               "deposit at g > 0 and give the impact deck its own [gravity] g = 0")
        raise DeckError(
            f"gravity.g = {g:g} m/s^2 is too weak for a deposit checked every deposit.check_interval = {ci:g} s: "
            f"grains released from rest are still in free fall at the first settling check (speed "
            f"{g * ci:.3g} m/s < deposit.settle_speed = {d.settle_speed:g} m/s, kinetic energy < "
            f"deposit.settle_ke m g r), so the deposit would stop there and write the loose placement "
            f"lattice as a settled bed; {fix}.")
    if not deck.walls.enabled:
        raise DeckError(
            "walls.enabled = false: a deposit without walls has no floor to pour the bed onto; the grains "
            "would fall for ever and the free-falling placement would be written as the bed. Keep "
            "walls.enabled = true for the deposit.")
    # 2. equal grains placed exactly touching: a simple cubic lattice that never falls
    if d.method == "fall" and d.fall_gap == 0 and p.distribution == "uniform" and p.radius_spread == 0:
        raise DeckError(
            "deposit.fall_gap = 0 with particles.radius_spread = 0 places equal grains exactly touching, "
            "in a simple cubic lattice with no room to jitter: nothing breaks its symmetry, it stands as "
            "placed (porosity 0.48) and passes the settling check without falling. Set deposit.fall_gap > 0 "
            "(default 0.2; 0.01 is enough) or particles.radius_spread > 0.")
    names = material_names(deck)
    # 3. grain-grain dashpots too stiff for the automatic dt
    refuse_stiff_dashpots(deck, [p.material])
    pl = plan(deck)
    rmin = float(pl["radii"].min())
    # 3b. JKR adhesion breaking beyond what the kernels follow
    if deck.cohesive:  # (at the real modulus and at the fall's softer one, which breaks farther)
        for t in (build_tables(deck, names), pl["tables_fall"]):
            refuse_far_adhesion(deck, t, rmin, float(pl["radii"].max()))
    # 4. the fall: landing at the largest expected speed must stay within the overlap guard
    tf = pl["tables_fall"]
    m = 4.0 / 3.0 * math.pi * rmin ** 3 * float(tf.rho[0])
    v = pl["v_max"]
    ratios = [(hertz_peak_overlap(0.5 * m, 0.5 * rmin, float(tf.est[0, 0]), v) / rmin, "on a grain")]
    if deck.walls.enabled:
        ratios.append((hertz_peak_overlap(m, rmin, float(tf.estw[0]), v) / rmin, "on the floor"))
    ratio, where = max(ratios)
    lim = deck.guard.max_overlap
    if ratio > lim:
        E_fall = float(tf.E[0])
        key = "deposit.youngs_modulus" if pl["E_fall"] else f"materials.{p.material}.youngs_modulus"
        raise DeckError(
            f"{key} = {E_fall:.3g} Pa is too soft for this fall: a grain landing {where} at the largest "
            f"expected speed, {v:.3g} m/s (free fall from {pl['fall_top']:.3g} m at gravity.g = {g:g}), "
            f"would overlap {ratio:.2f} of its radius, above guard.max_overlap = {lim:g}, and the guard "
            f"would stop the fall. Set {key} >= {_ceil2(1.2 * E_fall * (ratio / lim) ** 2.5):.2g} Pa, or "
            f"lower gravity.g, particles.count or deposit.fall_gap.")
    # 5. the settled bed's weight and the dashpots, at every modulus the deposit steps with
    n = pl["n"]
    rmean = float(pl["radii"].mean())
    stages = [(tf, n, rmean, pl["limits_fall"].dt, "the fall")]
    E_real = deck.materials[p.material].youngs_modulus
    if pl["E_fall"] and pl["E_fall"] != E_real:
        ns = d.ramp_stages
        for k in range(1, ns + 1):
            Ek = pl["E_fall"] * (E_real / pl["E_fall"]) ** (k / ns)
            tk = build_tables(deck, names, {p.material: Ek} if k < ns else {})
            dtk = time_step(deck, tk, 0, rmin, max(d.settle_speed, 0.1)).dt
            stages.append((tk, n, rmean, dtk, f"ramp stage {k}/{ns}"))
    refuse_static_load(deck, stages)
