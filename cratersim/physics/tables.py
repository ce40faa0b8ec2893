"""Material mixing: per material pair and material-wall contact coefficients, as the kernels
take them (docs/model.md sec. 2), built once per deck (and per modulus of a deposit's ramp)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .contact import alpha_paper, damping_alpha, effective_modulus, shear_ratio


def material_names(deck) -> list[str]:
    """The materials of a deck's tables, in their index order: the grains', the projectile's, the walls'."""
    names = [deck.particles.material]
    if deck.projectile is not None and deck.projectile.material not in names:
        names.append(deck.projectile.material)
    if deck.walls.material is not None and deck.walls.material not in names:
        names.append(deck.walls.material)
    return names


@dataclass
class Tables:
    """Per material pair and per material-wall coefficients, as the kernels take them.  alph[a, b]
    and alphw[a] hold the damping multipliers (kernels.ALPHA_NORMAL, ALPHA_PAPER, ALPHA_TANGENT)
    and, in slot kernels.ALPHA_ROLLING, the rolling friction coefficient mu_r, in slot
    kernels.ALPHA_GAMMA the JKR work of adhesion gamma (contact.surface_energy)."""
    names: list[str]
    E: np.ndarray
    nu: np.ndarray
    rho: np.ndarray
    est: np.ndarray
    ktr: np.ndarray
    alph: np.ndarray
    mu: np.ndarray
    estw: np.ndarray
    ktrw: np.ndarray
    alphw: np.ndarray
    muw: np.ndarray
    e_pair: np.ndarray
    e_wall: float
    damping: str
    cap: str = "elastic"  # contact.friction_cap (the kernels' friction code: solver.friction_code)


def build_tables(deck, names: list[str], E_override: dict | None = None) -> Tables:
    E_override = E_override or {}
    nm = len(names)
    mats = [deck.materials[n] for n in names]
    E = np.array([E_override.get(n, m.youngs_modulus) for n, m in zip(names, mats)])
    nu = np.array([m.poisson_ratio for m in mats])
    rho = np.array([m.density for m in mats])
    est = np.zeros((nm, nm)); ktr = np.zeros((nm, nm)); alph = np.zeros((nm, nm, 5)); mu = np.zeros((nm, nm))
    e_pair = np.zeros((nm, nm))
    model = deck.contact.damping
    for a in range(nm):
        for b in range(nm):
            e, m_ = deck.pair_coefficients(names[a], names[b])
            est[a, b] = effective_modulus(E[a], nu[a], E[b], nu[b])
            ktr[a, b] = shear_ratio(nu[a], nu[b])
            alph[a, b, 0] = damping_alpha(e, model)
            alph[a, b, 1] = alpha_paper(e)
            alph[a, b, 2] = alph[a, b, 1] * math.sqrt(ktr[a, b])  # as the kernels take it
            alph[a, b, 3] = deck.pair_rolling(names[a], names[b])  # mu_r (kernels.ALPHA_ROLLING)
            alph[a, b, 4] = deck.pair_surface_energy(names[a], names[b])  # gamma (kernels.ALPHA_GAMMA)
            mu[a, b] = m_
            e_pair[a, b] = e
    w = deck.walls
    estw = np.zeros(nm); ktrw = np.zeros(nm); alphw = np.zeros((nm, 5)); muw = np.zeros(nm)
    for a in range(nm):
        if w.material is None:
            estw[a] = effective_modulus(E[a], nu[a], None, None)
            ktrw[a] = shear_ratio(nu[a])
        else:
            wm = deck.materials[w.material]
            Ew = E_override.get(w.material, wm.youngs_modulus)
            estw[a] = effective_modulus(E[a], nu[a], Ew, wm.poisson_ratio)
            ktrw[a] = shear_ratio(nu[a], wm.poisson_ratio)
        alphw[a, 0] = damping_alpha(w.restitution, model)
        alphw[a, 1] = alpha_paper(w.restitution)
        alphw[a, 2] = alphw[a, 1] * math.sqrt(ktrw[a])
        alphw[a, 3] = deck.wall_rolling
        alphw[a, 4] = deck.wall_surface_energy
        muw[a] = w.friction
    return Tables(names, E, nu, rho, est, ktr, alph, mu, estw, ktrw, alphw, muw, e_pair, w.restitution, model,
                  deck.contact.friction_cap)
