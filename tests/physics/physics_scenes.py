"""Shared scene builders and closed forms for the physics tests (imported by the tests).

Everything a test compares with is computed here or in the test from first principles
(Hertz theory, rigid-body mechanics), never taken from numbers the simulator printed.
"""
from __future__ import annotations

import math

import numpy as np

from cratersim.deck import validate
from cratersim.scene import make_simulation

GLASS = dict(density=2800.0, youngs_modulus=4.8e10, poisson_ratio=0.2)
LIMESTONE = dict(density=2500.0, youngs_modulus=2.0e10, poisson_ratio=0.25)


def make_deck(*, material=GLASS, radius=0.01, count=2, box=(0.1, 0.1, 0.1), restitution=1.0,
              friction=0.0, damping="calibrated", walls=False, wall_restitution=0.0,
              wall_friction=0.5, g=0.0, lid=False, max_overlap=0.5, radius_spread=0.0,
              skin=0.3):
    return validate({
        "box": {"size": list(box), "lid": lid},
        "particles": {"radius": radius, "count": count, "material": "grain",
                      "radius_spread": radius_spread},
        "materials": {"grain": dict(material)},
        "contact": {"restitution": restitution, "friction": friction, "damping": damping},
        "walls": {"enabled": walls, "restitution": wall_restitution, "friction": wall_friction},
        "gravity": {"g": g},
        "guard": {"max_overlap": max_overlap},
        "neighbour": {"skin": skin},
    })


def sphere_mass(r, rho):
    return 4.0 / 3.0 * math.pi * r ** 3 * rho


def e_star(E1, nu1, E2=None, nu2=None):
    """Independent Hertz effective modulus: 1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2 (E2=None: rigid)."""
    s = (1.0 - nu1 ** 2) / E1
    if E2 is not None:
        s += (1.0 - nu2 ** 2) / E2
    return 1.0 / s


def hertz_theory(m_eff, R_eff, E_eff, v):
    """Elastic Hertz impact at closing speed v, derived from energy conservation.

    (1/2) m v^2 = (2/5) K d_max^(5/2), K = (4/3) E* sqrt(R*);
    t_c = 2 (d_max / v) * int_0^1 du / sqrt(1 - u^(5/2)) = 2 (d_max / v) * Gamma(2/5) sqrt(pi) / (5/2 Gamma(9/10)).
    """
    K = 4.0 / 3.0 * E_eff * math.sqrt(R_eff)
    d_max = (5.0 * m_eff * v * v / (4.0 * K)) ** 0.4
    f_max = K * d_max ** 1.5
    integral = math.gamma(0.4) * math.sqrt(math.pi) / (2.5 * math.gamma(0.9))
    t_c = 2.0 * d_max / v * integral
    return dict(t_c=t_c, d_max=d_max, f_max=f_max, K=K)


def crossing_time(t, y, rising):
    """Linear interpolation of the first time y changes sign (rising: - to +; else + to -)."""
    t = np.asarray(t)
    y = np.asarray(y)
    if rising:
        idx = np.flatnonzero((y[:-1] <= 0.0) & (y[1:] > 0.0))
    else:
        idx = np.flatnonzero((y[:-1] > 0.0) & (y[1:] <= 0.0))
    assert len(idx) > 0, "no sign change found"
    i = idx[0]
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def cloud(n_side, radius, spread, spacing, speed, seed, centre=(0.5, 0.5, 0.5)):
    """A jittered cubic lattice of n_side^3 grains with random velocities (zero mean) and spins.

    spacing is in units of the mean diameter; < 1 + spread gives immediate contacts.
    Returns pos, radii, vel, omg.
    """
    rng = np.random.default_rng(seed)
    n = n_side ** 3
    radii = radius * (1.0 + spread * (2.0 * rng.random(n) - 1.0))
    a = spacing * 2.0 * radius
    g = np.arange(n_side) * a
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    pos = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    pos += 0.05 * radius * (2.0 * rng.random((n, 3)) - 1.0)
    pos += np.asarray(centre) - pos.mean(axis=0)
    vel = speed * rng.standard_normal((n, 3))
    vel -= vel.mean(axis=0)
    omg = speed / radius * rng.standard_normal((n, 3))
    return pos, radii, vel, omg


__all__ = ["GLASS", "LIMESTONE", "make_deck", "make_simulation", "sphere_mass", "e_star",
           "hertz_theory", "crossing_time", "cloud"]
