"""The half Verlet list (CSR nstart/nj) against brute force (cratersim/kernels conventions).

Row i (current sorted index) holds every j > i with |x_j - x_i| < r_i + r_j + skin, the
positions being those of the last rebuild (state.xref); each pair exactly once.
"""
import numpy as np
import pytest

from helpers.scenes import make_deck, make_simulation, walled_column

N = 500
R = 1e-3
SPREAD = 0.4
BOX = (8 * 2.1 * R * (1 + SPREAD),) * 3
# a soft material: these tests are about the lists, and a long contact time lets the grains
# move through many rebuilds in few steps
SOFT = dict(density=2500.0, youngs_modulus=1e7, poisson_ratio=0.25)
DT = 4e-6


def _random_grains(seed):
    """N polydisperse spheres, each at a random place inside its own cube of an 8^3 lattice
    (no overlaps, pair distances spread over the whole cut-off range)."""
    rng = np.random.default_rng(seed)
    radii = R * (1.0 + SPREAD * (2.0 * rng.random(N) - 1.0))
    cube = BOX[0] / 8
    idx = np.array([(i, j, k) for i in range(8) for j in range(8) for k in range(8)])[:N]
    room = 0.5 * cube - radii
    pos = (idx + 0.5) * cube + (2.0 * rng.random((N, 3)) - 1.0) * room[:, None]
    return pos, radii


def _pairs_in_list(sim):
    s = sim.state
    pairs = []
    for i in range(s.n):
        for k in range(s.nstart[i], s.nstart[i + 1]):
            j = int(s.nj[k])
            assert j > i, "half list: row i holds j > i only"
            a, b = int(s.pid[i]), int(s.pid[j])
            pairs.append((min(a, b), max(a, b)))
    return pairs


def _brute_force(pos_by_id, rad_by_id, skin):
    d = pos_by_id[None, :, :] - pos_by_id[:, None, :]
    d2 = np.einsum("ijk,ijk->ij", d, d)
    rc = rad_by_id[:, None] + rad_by_id[None, :] + skin
    iu, ju = np.triu_indices(len(rad_by_id), k=1)
    sel = d2[iu, ju] < rc[iu, ju] ** 2
    # pairs within 1e-9 relative of the cut-off are left out of the comparison (round-off)
    band = np.abs(np.sqrt(d2[iu, ju]) - rc[iu, ju]) < 1e-9 * rc[iu, ju]
    inside = set(zip(iu[sel & ~band].tolist(), ju[sel & ~band].tolist()))
    ambiguous = set(zip(iu[band].tolist(), ju[band].tolist()))
    return inside, ambiguous


def _check_list(sim, skin=None):
    """skin: the list's skin (default the deck's, sim.skin_abs; the adaptive skin: sim.fp[2])."""
    s = sim.state
    pairs = _pairs_in_list(sim)
    listed = set(pairs)
    assert len(pairs) == len(listed), "a pair appears more than once"
    xref = np.empty_like(s.xref)
    xref[s.pid] = s.xref
    rad = sim.by_id("rad")
    inside, ambiguous = _brute_force(xref, rad, sim.skin_abs if skin is None else skin)
    assert inside - listed == set(), "pairs within r_i + r_j + skin missing from the list"
    assert listed - inside - ambiguous == set(), "pairs beyond r_i + r_j + skin in the list"
    return len(listed)


@pytest.mark.parametrize("skin", [0.3, 1.0])
def test_verlet_list_equals_brute_force(skin):
    pos, rad = _random_grains(11)
    deck = make_deck(material=SOFT, radius=R, count=N, box=BOX, radius_spread=SPREAD,
                     walls=True, g=9.8, friction=0.5, restitution=0.5, skin=skin)
    rng = np.random.default_rng(12)
    sim = make_simulation(deck, pos, rad, vel=rng.standard_normal((N, 3)))
    assert sim.skin_abs == pytest.approx(skin * rad.max())
    sim.set_dt(DT)
    sim.advance(1)
    npairs = _check_list(sim)
    assert npairs > N // 4, "the test needs many pairs"
    # let the grains move through several automatic rebuilds (and re-sorts), check again
    rebuilds = int(sim.ip[7])
    for _ in range(10):
        sim.advance(20)
        npairs = max(npairs, _check_list(sim))
    assert sim.ip[7] - rebuilds >= 3, "the grains must have moved through rebuilds"


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_cells_run_slowest_along_the_long_axis_and_the_list_stays_exact(axis):
    """The list build numbers the cells with the axis slowest across which the grains' cut
    planes hold the fewest grains (kernels.slowest_axis: a column's long axis), and the
    search (whose 27-cell stencil is written in that index order) still finds exactly the
    brute-force pairs, through rebuilds."""
    from cratersim import kernels as K
    sim = walled_column(axis, 5)
    sim.advance(1)
    assert int(sim.ip[10]) == axis
    assert K.cell_axes(axis)[2] == axis and sorted(K.cell_axes(axis)) == [0, 1, 2]
    npairs = _check_list(sim)
    assert npairs > sim.state.n, "the test needs many pairs"
    # the sorted order runs in slabs across the long axis: the first quarter of the rows lies
    # in the first third of the column
    s = sim.state
    q = s.pos[: s.n // 4, axis]
    assert q.max() < s.pos[:, axis].min() + 0.34 * np.ptp(s.pos[:, axis])
    for _ in range(3):
        sim.ip[8] = 1
        sim.advance(20)
        assert int(sim.ip[10]) == axis
        _check_list(sim)


def test_slowest_axis_keeps_the_current_one_unless_another_cuts_fewer_grains():
    """A cube's cuts hold about as many grains across every axis: the current choice stays
    (CUT_SWITCH); a column's long axis wins from any start."""
    from cratersim import kernels as K
    sim = walled_column(2, 6, n_short=7, n_long=7)
    for cur in (0, 1, 2):
        sim.ip[10] = cur
        assert K.slowest_axis(sim.state.pos, sim.fp, sim.ip) == cur
    sim = walled_column(0, 6)
    for cur in (0, 1, 2):
        sim.ip[10] = cur
        assert K.slowest_axis(sim.state.pos, sim.fp, sim.ip) == 0


def test_list_holds_every_contact_between_rebuilds():
    """Between rebuilds the list must still hold every touching pair (skin/2 criterion)."""
    pos, rad = _random_grains(13)
    deck = make_deck(material=SOFT, radius=R, count=N, box=BOX, radius_spread=SPREAD,
                     walls=True, g=9.8, friction=0.5, restitution=0.5)
    rng = np.random.default_rng(14)
    sim = make_simulation(deck, pos, rad, vel=rng.standard_normal((N, 3)))
    sim.set_dt(DT)
    touching_seen = 0
    for _ in range(150):
        sim.advance(1)
        listed = set(_pairs_in_list(sim))
        touching, _ = _brute_force(sim.by_id("pos"), sim.by_id("rad"), 0.0)
        assert touching - listed == set(), "a touching pair is missing from the list"
        touching_seen += len(touching)
    assert touching_seen > 150
    assert sim.ip[7] >= 4, "the grains must have moved through rebuilds"


def test_list_when_a_search_chunk_overflows_its_share():
    """The search writes each chunk's rows into an even share of the list's capacity; a chunk
    with more pairs than its share (a dense region, a tight capacity) falls back to a second
    search into the list itself.  Both must give the brute-force list."""
    from cratersim import kernels as K
    n_dense, n_sparse = 512, 512
    side = 8  # an 8 x 8 x 8 lattice of touching-range grains at low y, a sparse one above
    h = 2.05 * R
    dense = np.array([(i, j, k) for j in range(side) for i in range(side) for k in range(side)]) * h + 2 * R
    sp = 4.0 * R
    sparse = np.array([(i, j, k) for j in range(8) for i in range(8) for k in range(8)]) * sp + 2 * R
    sparse[:, 1] += dense[:, 1].max() + 6 * R
    pos = np.vstack([dense, sparse])
    rad = np.full(n_dense + n_sparse, R)
    box = (sparse[:, 0].max() + 2 * R, sparse[:, 1].max() + 2 * R, sparse[:, 2].max() + 2 * R)
    deck = make_deck(material=SOFT, radius=R, count=pos.shape[0], box=box, walls=True, g=0.0, friction=0.5,
                     restitution=0.5, skin=0.3)
    sim = make_simulation(deck, pos, rad)
    sim.set_dt(DT)
    sim.advance(1)
    total = _check_list(sim)
    s = sim.state
    nc = int(K.search_chunks(s.n))
    assert nc >= 2
    # a capacity that holds the list, but not the first chunk's rows in its share
    s._alloc_pairs(total + 8)
    first = int(s.nstart[s.n // nc])
    assert first > s.pair_cap // nc, "the test needs a chunk over its share"
    sim.ip[8] = 1
    sim.advance(1)
    assert _check_list(sim) == total
    assert int(s.nstart[s.n]) == total


def _packed_polydisperse(ratio, n=900, seed=21):
    """n grains of radii log-uniform in [R / ratio, R] (both ends present), dropped and rolled to
    rest by the sequential packing in a walled box: a dense bed without overlaps, where large
    grains touch many small ones."""
    import math
    from cratersim.packing import sequential_pack
    rng = np.random.default_rng(seed)
    rad = R * ratio ** (-rng.random(n))
    rad[0], rad[1] = R, R / ratio
    L = 12 * R
    ux, uy, ua = rng.random(n), rng.random(n), 2 * math.pi * rng.random(n)
    cs = 2.0 * rad.max()
    nz = int(2.0 * np.sum(4 / 3 * math.pi * rad ** 3) / (0.5 * L * L) / cs) + 4
    pos = np.zeros((n, 3))
    stats = np.zeros(3)
    sequential_pack(rad, L, L, ux, uy, ua, cs, nz, pos, stats)
    box = (L, L, float(np.max(pos[:, 2] + rad)) + 4 * R)
    return pos, rad, box


@pytest.mark.parametrize("ratio", [5.0, 8.0])
def test_verlet_list_equals_brute_force_at_a_large_size_ratio(ratio):
    """The cells are sized by the largest grain (2 r_max + skin, the skin a fraction of r_max):
    at a size ratio of 5 and more, where a cell holds many small grains and a large grain's
    partners lie a whole cell away, the list is still exactly the brute-force one, through
    rebuilds and re-sorts."""
    pos, rad, box = _packed_polydisperse(ratio)
    assert rad.max() / rad.min() >= ratio * (1 - 1e-12)
    deck = make_deck(material=SOFT, radius=float(rad.min()), count=len(rad), box=box, radius_spread=0.0,
                     walls=True, g=9.8, friction=0.5, restitution=0.5, skin=0.3)
    rng = np.random.default_rng(22)
    sim = make_simulation(deck, pos, rad, vel=1.5 * rng.standard_normal((len(rad), 3)))
    assert sim.fp[3] >= 2.0 * rad.max() + sim.skin_abs
    sim.set_dt(DT / ratio)
    sim.advance(1)
    npairs = _check_list(sim)
    assert npairs > 2 * len(rad), "the test needs a dense bed"
    rebuilds = int(sim.ip[7])
    for _ in range(8):
        sim.advance(25)
        _check_list(sim, skin=float(sim.fp[2]))  # (the adaptive skin may have shrunk)
        touching, _ = _brute_force(sim.by_id("pos"), sim.by_id("rad"), 0.0)
        assert touching - set(_pairs_in_list(sim)) == set(), "a touching pair is missing from the list"
    assert sim.ip[7] - rebuilds >= 3, "the grains must have moved through rebuilds"
