"""Domain geometry, without MPI: grids, ownership, halo selection against brute force."""
import numpy as np
import pytest

from cratersim.parallel.decomp import Decomposition, choose_grid


@pytest.mark.parametrize("P,L,grid", [(1, (1, 1), (1, 1)), (2, (2, 1), (2, 1)), (2, (1, 2), (1, 2)),
                                      (4, (1, 1), (2, 2)), (4, (4, 1), (4, 1)), (6, (3, 2), (3, 2)),
                                      (3, (1, 1), (3, 1))])
def test_grid_minimises_cut_area(P, L, grid):
    px, py = choose_grid(P, *L)
    assert px * py == P
    assert (px, py) == grid
    # no other factorisation has a smaller internal cut
    cost = (px - 1) * L[1] + (py - 1) * L[0]
    for a in range(1, P + 1):
        if P % a == 0:
            assert cost <= (a - 1) * L[1] + (P // a - 1) * L[0] + 1e-12


def _points(n=4000, seed=0):
    rng = np.random.default_rng(seed)
    # inside the box and some beyond it (ejecta of a wall-less box)
    return rng.uniform([-0.1, -0.1, 0.0], [1.3, 0.9, 1.0], (n, 3))


@pytest.mark.parametrize("P", [1, 2, 3, 4, 6, 8])
def test_every_point_has_exactly_one_owner(P):
    d = Decomposition((1.2, 0.8, 1.0), P)
    pos = _points()
    own = d.owner(pos)
    assert own.min() >= 0 and own.max() < P
    inside = (pos[:, 0] >= 0) & (pos[:, 0] < 1.2) & (pos[:, 1] >= 0) & (pos[:, 1] < 0.8)
    for r in range(P):
        x0, x1, y0, y1 = d.bounds(r)
        m = inside & (own == r)
        assert np.all((pos[m, 0] >= x0) & (pos[m, 0] < x1) & (pos[m, 1] >= y0) & (pos[m, 1] < y1))
    # the bricks tile the box
    area = sum((b[1] - b[0]) * (b[3] - b[2]) for b in (d.bounds(r) for r in range(P)))
    assert area == pytest.approx(1.2 * 0.8)


@pytest.mark.parametrize("P", [2, 4, 6])
def test_halo_selection_matches_brute_force(P):
    d = Decomposition((1.2, 0.8, 1.0), P)
    pos = _points(3000, 1)
    w = 0.07
    own = d.owner(pos)
    for r in range(P):
        near = d.near(pos, r, w)
        # brute force: within w of some point owned by r (a dense sample of r's region)
        mine = pos[own == r]
        assert np.all(near[own == r])  # a brick's own grains are "near" it
        far = ~near
        if np.any(far) and mine.shape[0]:
            # every grain flagged far is farther than w (horizontally) from every grain of r
            dx = pos[far, None, 0] - mine[None, :, 0]
            dy = pos[far, None, 1] - mine[None, :, 1]
            assert np.min(dx * dx + dy * dy) >= w * w * 0.999
        # and the neighbours list holds every rank that owns a near grain
        others = set(own[near & (own != r)].tolist())
        assert others <= set(d.neighbours(r, w))


def test_neighbours_are_symmetric():
    d = Decomposition((1.0, 1.0, 1.0), 9)
    for r in range(9):
        for q in d.neighbours(r, 0.05):
            assert r in d.neighbours(q, 0.05)
    assert sorted(d.neighbours(4, 0.05)) == [0, 1, 2, 3, 5, 6, 7, 8]  # centre of 3 x 3: 8 (corners too)
