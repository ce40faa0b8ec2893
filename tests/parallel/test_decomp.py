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


@pytest.mark.parametrize("P", [2, 4, 6])
@pytest.mark.parametrize("periodic", [("x",), ("y",), ("x", "y")])
def test_periodic_halo_matches_brute_force_with_images(P, periodic):
    """box.periodic: a grain is near a brick when it or one of its images across the periodic
    sides is within the width (brute force over the images), and the neighbours list holds its
    owner; the end bricks of a periodic axis are neighbours."""
    L = np.array([1.2, 0.8])
    d = Decomposition((1.2, 0.8, 1.0), P, periodic)
    pos = _points(3000, 2)
    w = 0.07
    own = d.owner(pos)
    shifts = [(sx, sy) for sx in ((-1, 0, 1) if "x" in periodic else (0,)) for sy in ((-1, 0, 1) if "y" in periodic else (0,))]
    for r in range(P):
        x0, x1, y0, y1 = d.bounds(r)
        gap = np.full(pos.shape[0], np.inf)
        for sx, sy in shifts:
            px, py = pos[:, 0] + sx * L[0], pos[:, 1] + sy * L[1]
            gx = np.maximum(np.maximum(x0 - px, px - x1), 0.0)
            gy = np.maximum(np.maximum(y0 - py, py - y1), 0.0)
            if "x" not in periodic:  # the open outer sides (grains beyond the box belong to the end bricks)
                gx = np.where((d.index(r)[0] == 0) & (px < x0) | (d.index(r)[0] == d.px - 1) & (px > x1), 0.0, gx)
            if "y" not in periodic:
                gy = np.where((d.index(r)[1] == 0) & (py < y0) | (d.index(r)[1] == d.py - 1) & (py > y1), 0.0, gy)
            gap = np.minimum(gap, np.sqrt(gx * gx + gy * gy))
        near = d.near(pos, r, w)
        assert np.array_equal(near, gap < w)
        assert set(own[near & (own != r)].tolist()) <= set(d.neighbours(r, w))
        for q in d.neighbours(r, w):
            assert r in d.neighbours(q, w)
    if "x" in periodic and d.px > 2:
        assert d.px - 1 in d.neighbours(0, w), "the two ends of a periodic axis meet"
