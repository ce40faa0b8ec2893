"""The sequential (drop and roll) packing against geometry: no overlaps, every grain held up by its
contacts against gravity, the packing fraction of the literature, determinism by seed."""
import itertools
import math

import numpy as np
import pytest

from cratersim.packing import sequential_pack


def _pack(n, L, seed=1, spread=0.0, r0=1e-3):
    rng = np.random.default_rng(seed)
    rad = r0 * (1.0 + spread * (2.0 * rng.random(n) - 1.0))
    ux, uy, ua = rng.random(n), rng.random(n), 2 * math.pi * rng.random(n)
    cs = 2.0 * rad.max()
    nz = int(2.0 * np.sum(4 / 3 * math.pi * rad ** 3) / (0.5 * L * L) / cs) + 4
    pos = np.zeros((n, 3))
    stats = np.zeros(3)
    sequential_pack(rad, L, L, ux, uy, ua, cs, nz, pos, stats)
    return pos, rad, stats


def _pairs(pos, rad, slack):
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    s = rad[:, None] + rad[None, :]
    np.fill_diagonal(d, np.inf)
    return d, s


@pytest.mark.parametrize("spread", [0.0, 0.1])
def test_no_overlaps_and_inside_the_box(spread):
    L = 0.02
    pos, rad, stats = _pack(700, L, spread=spread)
    d, s = _pairs(pos, rad, 0)
    assert np.min((d - s) / rad[:, None]) > -1e-6  # brute force over all pairs
    assert np.all(pos[:, 2] - rad >= -1e-12)
    assert np.all(pos[:, 0] - rad >= -1e-12) and np.all(L - pos[:, 0] - rad >= -1e-12)
    assert np.all(pos[:, 1] - rad >= -1e-12) and np.all(L - pos[:, 1] - rad >= -1e-12)
    assert stats[0] == 0  # no grain left unfinished


def _held(p, r, normals):
    """Can non-negative contact forces along these normals balance gravity (one, two or three)?"""
    ez = np.array([0.0, 0.0, 1.0])
    for k in (1, 2, 3):
        for sub in itertools.combinations(normals, k):
            N = np.array(sub).T
            w, *_ = np.linalg.lstsq(N, ez, rcond=None)
            if np.all(w >= -1e-9) and np.linalg.norm(N @ w - ez) < 1e-6:
                return True
    return False


@pytest.mark.parametrize("spread", [0.0, 0.05])
def test_every_grain_rests_on_its_supports(spread):
    L = 0.03
    pos, rad, stats = _pack(3000, L, seed=4, spread=spread)
    d, s = _pairs(pos, rad, 0)
    for i in range(len(rad)):
        nrm = [(pos[i] - pos[j]) / d[i, j] for j in np.nonzero(d[i] < s[i] * (1 + 1e-7))[0]]
        if pos[i, 2] - rad[i] < 1e-9 * rad[i]:
            nrm.append(np.array([0.0, 0.0, 1.0]))
        for ax in (0, 1):
            if pos[i, ax] - rad[i] < 1e-9 * rad[i]:
                nrm.append(np.eye(3)[ax])
            if L - pos[i, ax] - rad[i] < 1e-9 * rad[i]:
                nrm.append(-np.eye(3)[ax])
        assert _held(pos[i], rad[i], nrm), f"grain {i} at {pos[i]} is not held up"


def test_packing_fraction_of_sequential_deposition():
    """Equal spheres dropped and rolled to three-point rest pack to a solid fraction of about
    0.58 in the bulk (Visscher & Bolsterli 1972, Nature 239, 504: 0.582 +- 0.002)."""
    L = 0.03
    pos, rad, _ = _pack(6000, L, seed=2)
    # a bulk region away from the walls (4 diameters), the floor and the surface
    lo, hi = np.array([0.008, 0.008, 0.006]), np.array([0.022, 0.022, 0.012])
    g = np.stack(np.meshgrid(*[np.linspace(lo[k], hi[k], 60) for k in range(3)], indexing="ij"), -1).reshape(-1, 3)
    near = np.all((pos > lo - 2 * rad[:, None]) & (pos < hi + 2 * rad[:, None]), axis=1)
    inside = np.zeros(len(g), bool)
    for p, r in zip(pos[near], rad[near]):
        inside |= np.sum((g - p) ** 2, axis=1) < r * r
    phi = inside.mean()
    assert 0.565 < phi < 0.60, phi


def test_same_seed_same_bed_and_order_matters_only_by_id():
    a, _, _ = _pack(400, 0.015, seed=5)
    b, _, _ = _pack(400, 0.015, seed=5)
    c, _, _ = _pack(400, 0.015, seed=6)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_a_size_ratio_of_five_packs_without_overlaps_and_every_grain_rests():
    """Radii log-uniform over a factor 5 (both ends present): the cell grid is sized by the largest
    diameter, a small grain rolls into the gaps between large ones, and still no pair overlaps
    (brute force), every grain is held up by its supports, and none is left unfinished."""
    n, L, r0 = 1500, 0.02, 1e-3
    rng = np.random.default_rng(9)
    rad = r0 * 5.0 ** (-rng.random(n))
    rad[0], rad[1] = r0, r0 / 5.0
    ux, uy, ua = rng.random(n), rng.random(n), 2 * math.pi * rng.random(n)
    cs = 2.0 * rad.max()
    nz = int(2.0 * np.sum(4 / 3 * math.pi * rad ** 3) / (0.5 * L * L) / cs) + 4
    pos = np.zeros((n, 3))
    stats = np.zeros(3)
    sequential_pack(rad, L, L, ux, uy, ua, cs, nz, pos, stats)
    d, s = _pairs(pos, rad, 0)
    assert np.min((d - s) / np.minimum(rad[:, None], rad[None, :])) > -1e-6
    assert np.all(pos[:, 2] - rad >= -1e-12)
    assert np.all(pos[:, :2] - rad[:, None] >= -1e-12) and np.all(L - pos[:, :2] - rad[:, None] >= -1e-12)
    assert stats[0] == 0
    for i in range(n):
        nrm = [(pos[i] - pos[j]) / d[i, j] for j in np.nonzero(d[i] < s[i] * (1 + 1e-7))[0]]
        if pos[i, 2] - rad[i] < 1e-9 * rad[i]:
            nrm.append(np.array([0.0, 0.0, 1.0]))
        for ax in (0, 1):
            if pos[i, ax] - rad[i] < 1e-9 * rad[i]:
                nrm.append(np.eye(3)[ax])
            if L - pos[i, ax] - rad[i] < 1e-9 * rad[i]:
                nrm.append(-np.eye(3)[ax])
        assert _held(pos[i], rad[i], nrm), f"grain {i} (radius {rad[i]:.3g}) at {pos[i]} is not held up"


def test_sequential_deposit_of_a_lognormal_deck_uses_its_radii():
    """The deck's lognormal radii (size ratio 5) go through the deposit's placement: positions
    inside the box, no overlaps."""
    from cratersim.deck import validate
    from cratersim.scene import grain_radii, initial_positions
    deck = validate({"box": {"size": [0.015, 0.015, 0.03]}, "materials": {"g": {"density": 2500.0,
                     "youngs_modulus": 1e8, "poisson_ratio": 0.25}},
                     "particles": {"radius": 5e-4, "distribution": "lognormal", "sigma": 0.27, "count": 800,
                                   "material": "g"}})
    rad = grain_radii(deck, 800)
    assert deck.particles.r_max / deck.particles.r_min > 5
    pos, info = initial_positions(deck, 800, rad)
    d, s = _pairs(pos, rad, 0)
    assert np.min((d - s) / np.minimum(rad[:, None], rad[None, :])) > -1e-6
    assert np.all(pos[:, 2] >= rad - 1e-12) and info["unrested"] == 0
