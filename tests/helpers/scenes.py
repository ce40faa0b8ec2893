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
              skin=0.3, rolling=0.0, wall_rolling=None, surface_energy=0.0, wall_surface_energy=None,
              friction_cap="elastic", periodic=()):
    return validate({
        "box": dict({"size": list(box), "lid": lid}, **({"periodic": list(periodic)} if periodic else {})),
        "particles": {"radius": radius, "count": count, "material": "grain",
                      "radius_spread": radius_spread},
        "materials": {"grain": dict(material)},
        "contact": {"restitution": restitution, "friction": friction, "damping": damping,
                    "rolling_friction": rolling, "surface_energy": surface_energy,
                    "friction_cap": friction_cap},
        "walls": {"enabled": walls, "restitution": wall_restitution, "friction": wall_friction,
                  "rolling_friction": wall_rolling, "surface_energy": wall_surface_energy},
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


def cloud(n_side, radius, spread, spacing, speed, seed, centre=(0.5, 0.5, 0.5), spin=True):
    """A jittered cubic lattice of n_side^3 grains with random velocities (zero mean) and spins.

    Radii are uniform in radius * (1 +- spread); the lattice constant is spacing times the
    largest diameter, so spacing > 1.04 starts without overlaps (jitter is +-0.01 r per axis).
    Returns pos, radii, vel, omg.
    """
    rng = np.random.default_rng(seed)
    n = n_side ** 3
    radii = radius * (1.0 + spread * (2.0 * rng.random(n) - 1.0))
    a = spacing * 2.0 * radius * (1.0 + spread)
    g = np.arange(n_side) * a
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    pos = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    pos += 0.01 * radius * (2.0 * rng.random((n, 3)) - 1.0)
    pos += np.asarray(centre) - pos.mean(axis=0)
    vel = speed * rng.standard_normal((n, 3))
    vel -= vel.mean(axis=0)
    omg = (speed / radius * rng.standard_normal((n, 3))) if spin else np.zeros((n, 3))
    return pos, radii, vel, omg


def walled_cloud(n_side, seed, radius=1e-3, rolling=0.0, surface_energy=0.0):
    """A frictional glass cloud(n_side, ...) with slight overlaps in a box whose side walls and
    floor touch the outer grains (walls and grains e 0.2 / 0.4, mu 0.5, g), dt = t_c / 50 of a
    2 m/s Hertz collision: contacts and wall contacts from the first step (rolling,
    surface_energy: contact.rolling_friction, contact.surface_energy).  Returns the Simulation
    (not yet advanced)."""
    spacing = 0.97                                       # slight overlaps: contacts from the start
    a = spacing * 2.0 * radius * 1.2                     # the lattice constant of cloud(...)
    L = (n_side - 1) * a + 2.0 * radius * 0.97           # side walls and floor touch the outer grains
    pos, rad, vel, omg = cloud(n_side, radius, 0.2, spacing, 0.5, seed, centre=(L / 2, L / 2, L / 2))
    deck = make_deck(material=GLASS, radius=radius, count=len(rad), box=(L, L, 2 * L), restitution=0.4,
                     friction=0.5, walls=True, wall_restitution=0.2, wall_friction=0.5, g=9.8,
                     radius_spread=0.2, rolling=rolling, surface_energy=surface_energy)
    sim = make_simulation(deck, pos, rad, vel=vel, omg=omg)
    m = sphere_mass(radius, GLASS["density"])
    E, nu = GLASS["youngs_modulus"], GLASS["poisson_ratio"]
    sim.set_dt(hertz_theory(m / 2, radius / 2, e_star(E, nu, E, nu), 2.0)["t_c"] / 50)
    return sim


def walled_column(axis, seed, n_short=5, n_long=15, radius=1e-3, rolling=0.0):
    """A frictional glass lattice n_short x n_short wide and n_long long along `axis` (0 x, 1 y,
    2 z), jittered, slightly overlapping, with random velocities and spins, in a box whose
    walls touch the outer grains (as walled_cloud; the box twice as high as the grains).  The
    list build should number the cells with `axis` slowest (kernels.slowest_axis).  Returns
    the Simulation (not yet advanced)."""
    rng = np.random.default_rng(seed)
    shape = [n_short] * 3
    shape[axis] = n_long
    spacing = 0.97
    a = spacing * 2.0 * radius * 1.2
    idx = np.stack(np.meshgrid(*[np.arange(k) for k in shape], indexing="ij"), axis=-1).reshape(-1, 3)
    n = idx.shape[0]
    rad = radius * (1.0 + 0.2 * (2.0 * rng.random(n) - 1.0))
    edge = 0.5 * 2.0 * radius * 0.97
    pos = idx * a + edge + 0.01 * radius * (2.0 * rng.random((n, 3)) - 1.0)
    L = [(k - 1) * a + 2.0 * edge for k in shape]
    L[2] *= 2.0
    vel = 0.5 * rng.standard_normal((n, 3))
    vel -= vel.mean(axis=0)
    omg = 0.5 / radius * rng.standard_normal((n, 3))
    deck = make_deck(material=GLASS, radius=radius, count=n, box=tuple(L), restitution=0.4, friction=0.5,
                     walls=True, wall_restitution=0.2, wall_friction=0.5, g=9.8, radius_spread=0.2,
                     rolling=rolling)
    sim = make_simulation(deck, pos, rad, vel=vel, omg=omg)
    m = sphere_mass(radius, GLASS["density"])
    E, nu = GLASS["youngs_modulus"], GLASS["poisson_ratio"]
    sim.set_dt(hertz_theory(m / 2, radius / 2, e_star(E, nu, E, nu), 2.0)["t_c"] / 50)
    return sim


def min_gap(pos, radii):
    """Smallest surface gap of a set of spheres (negative: overlap), brute force."""
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    gap = d - radii[:, None] - radii[None, :]
    np.fill_diagonal(gap, np.inf)
    return float(gap.min())


# ---- two-body and wall impacts ----------------------------------------------------------

def head_on_pair(deck, r, v_close, gap, centre=0.05, mat=None, tables=None):
    """Two equal spheres on the x axis, surfaces gap apart, closing at v_close (each v_close/2);
    mat, tables: their material indices and the material tables (default: the deck's grain)."""
    pos = np.array([[centre - r - 0.5 * gap, centre, centre], [centre + r + 0.5 * gap, centre, centre]])
    vel = np.array([[0.5 * v_close, 0.0, 0.0], [-0.5 * v_close, 0.0, 0.0]])
    return make_simulation(deck, pos, np.full(2, r), vel=vel, mat=mat, tables=tables)


def pair_overlap(sim, r):
    p = sim.by_id("pos")
    return 2.0 * r - float(np.linalg.norm(p[1] - p[0]))


def record(sim, nsteps, *probes):
    """Advance one step at a time; returns times and one array per probe(sim)."""
    t = np.empty(nsteps + 1)
    out = [np.empty(nsteps + 1) for _ in probes]
    t[0] = sim.time
    for q, f in enumerate(probes):
        out[q][0] = f(sim)
    for k in range(1, nsteps + 1):
        sim.advance(1)
        t[k] = sim.time
        for q, f in enumerate(probes):
            out[q][k] = f(sim)
    return t, out


def momenta(sim, about):
    """Total linear momentum, total angular momentum about `about` (orbital + spin), and scales."""
    s = sim.state
    mv = s.mass[:, None] * s.vel
    I = 0.4 * s.mass * s.rad ** 2
    orb = np.cross(s.pos - about, mv)
    spin = I[:, None] * s.omg
    P = mv.sum(axis=0)
    L = orb.sum(axis=0) + spin.sum(axis=0)
    P_scale = float(np.abs(mv).sum())
    L_scale = float(np.linalg.norm(orb, axis=1).sum() + np.linalg.norm(spin, axis=1).sum())
    return P, L, P_scale, L_scale


__all__ = ["GLASS", "LIMESTONE", "make_deck", "make_simulation", "sphere_mass", "e_star",
           "hertz_theory", "crossing_time", "cloud", "min_gap",
           "head_on_pair", "pair_overlap", "record", "momenta"]
