"""Deck -> initial state: grain placement, material tables, cells, skin, large bodies.

Randomness is keyed by (seed, particle id, stream), never by rank or array index
(rng.uniform, a counter-based hash), so the same deck always builds the same bed.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import DeckError
from .physics.tables import build_tables, material_names
from .rng import uniform
from .solver import Simulation


def grain_radii(deck, n: int) -> np.ndarray:
    """The radii of grains 0..n-1 by particles.distribution, each the inverse CDF of its own
    uniform number (seed, id, stream 0): a grain's size does not depend on the count."""
    p = deck.particles
    ids = np.arange(n)
    if p.distribution == "lognormal":
        from statistics import NormalDist
        nd = NormalDist()
        c = p.truncation
        lo, hi = nd.cdf(-c), nd.cdf(c)
        q = lo + uniform(p.seed, ids, 0) * (hi - lo)
        z = np.fromiter((nd.inv_cdf(x) for x in q.tolist()), np.float64, count=n)
        return p.radius * np.exp(p.sigma * np.clip(z, -c, c))
    if p.distribution == "sieve":
        # the bin by its number fraction, then the diameter uniform across the bin
        lo, hi, w = (np.array(x) for x in p.sieve.bins())
        cum = np.cumsum(w)
        cum[-1] = 1.0
        u = uniform(p.seed, ids, 0)
        k = np.minimum(np.searchsorted(cum, u, side="right"), len(w) - 1)
        start = cum[k] - w[k]
        f = np.clip((u - start) / w[k], 0.0, 1.0)
        return 0.5 * (lo[k] + f * (hi[k] - lo[k]))
    if p.radius_spread == 0:
        return np.full(n, p.radius)
    return p.radius * (1.0 + p.radius_spread * (2.0 * uniform(p.seed, ids, 0) - 1.0))


def initial_positions(deck, n: int, radii: np.ndarray) -> tuple[np.ndarray, dict]:
    """Where the deposit starts its grains, by deposit.method, and what the placement reports."""
    if deck.deposit.method == "sequential":
        from .packing import sequential_positions
        return sequential_positions(deck, n, radii)
    return place_grains(deck, n, radii), {}


def place_grains(deck, n: int, radii: np.ndarray) -> np.ndarray:
    """The fall's placement: a non-overlapping jittered lattice from the floor up; each grain
    stays inside its own cube."""
    p = deck.particles
    L = deck.box.size
    rmax = float(radii.max())
    s = 2.0 * rmax * (1.0 + deck.deposit.fall_gap)
    nx = int((L[0] - 0.0) // s)
    ny = int((L[1] - 0.0) // s)
    if nx < 1 or ny < 1:
        raise DeckError(f"box.size {L}: too narrow for grains of radius {rmax:g} m with deposit.fall_gap "
                        f"= {deck.deposit.fall_gap}")
    ids = np.arange(n)
    layer = nx * ny
    iz, rem = np.divmod(ids, layer)
    iy, ix = np.divmod(rem, nx)
    ox = 0.5 * (L[0] - nx * s)
    oy = 0.5 * (L[1] - ny * s)
    centre = np.stack([ox + (ix + 0.5) * s, oy + (iy + 0.5) * s, (iz + 0.5) * s], axis=1)
    room = 0.5 * s - radii
    jit = np.stack([2.0 * uniform(p.seed, ids, k) - 1.0 for k in (1, 2, 3)], axis=1)
    pos = centre + jit * room[:, None]
    top = float(pos[:, 2].max() + rmax)
    if deck.box.lid and top > L[2]:
        raise DeckError(f"box.size {L}: the {n} grains, placed loosely for the fall (gap "
                        f"{deck.deposit.fall_gap} of a diameter), reach z = {top:.4g} m above the lid at "
                        f"{L[2]:g} m: enlarge box.size[2], lower particles.count or deposit.fall_gap")
    return pos


def make_simulation(deck, pos, radii, vel=None, omg=None, mat=None, ids=None, tables=None,
                    bodies=None, grid_top=None, tangent=None) -> Simulation:
    """A Simulation for given grains (and bodies: list of dict(pos, vel, radius, material index))."""
    names = material_names(deck)
    tables = tables or build_tables(deck, names)
    n = len(radii)
    rmax = float(np.max(radii)) if n else deck.particles.nominal_radius
    skin = deck.neighbour.skin * rmax
    if grid_top is None:
        grid_top = max(deck.box.size[2], float(np.max(pos[:, 2]) + rmax) if n else 0.0)
    nb = len(bodies or [])
    sim = Simulation(deck, tables, n, nb, 2.0 * rmax + skin, grid_top, tangent=tangent)
    sim.set_skin(skin)
    s = sim.state
    s.pos[:] = pos
    s.rad[:] = radii
    if vel is not None:
        s.vel[:] = vel
    if omg is not None:
        s.omg[:] = omg
    s.mat[:] = 0 if mat is None else mat
    if ids is not None:
        s.pid[:] = ids
    rho = tables.rho[s.mat]
    s.mass[:] = 4.0 / 3.0 * math.pi * radii ** 3 * rho
    s.invm[:] = 1.0 / s.mass
    s.invI[:] = 1.0 / (0.4 * s.mass * radii ** 2)
    for b, body in enumerate(bodies or []):
        s.bpos[b] = body["pos"]
        s.bvel[b] = body["vel"]
        s.brad[b] = body["radius"]
        s.bmat[b] = body["material"]
        m = 4.0 / 3.0 * math.pi * body["radius"] ** 3 * tables.rho[body["material"]]
        s.bmass[b] = m
        s.binvm[b] = 1.0 / m
        s.binvI[b] = 1.0 / (0.4 * m * body["radius"] ** 2)
        s.bid[b] = b
    return sim
