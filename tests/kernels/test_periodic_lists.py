"""Periodic sides (box.periodic) in the kernels: the neighbour list against brute force with images,
grains wrapped into the box, a collision across the seam as in the middle of the box, the
thread count.  (The physics across the seam: tests/physics/test_periodic_seam.py.)"""
import numba
import numpy as np
import pytest

from cratersim import kernels as K
from helpers.scenes import make_deck, make_simulation

R = 1e-3
SPREAD = 0.3
SOFT = dict(density=2500.0, youngs_modulus=1e7, poisson_ratio=0.25)
BOX = (0.0123, 0.0101, 0.0117)  # 5 x 4 x 4 cells: the stencil wraps, and an edge of 2 cells below
DT = 4e-6


def _grains(seed, n, box, near_seams=True, axes=(0, 1)):
    """n polydisperse grains without overlaps (nearest images included), half of them within 3
    radii of a seam of the periodic axes `axes` (or of a corner), the others inside the walls."""
    rng = np.random.default_rng(seed)
    rad = R * (1.0 + SPREAD * (2.0 * rng.random(n) - 1.0))
    L = np.array(box)
    pos = np.zeros((n, 3))
    k = 0
    for _ in range(100000):
        if k == n:
            break
        p = rad[k] + rng.random(3) * (L - 2 * rad[k])
        if near_seams and k % 2 == 0:  # one in two within 3 radii of a seam (x, y or both: a corner)
            for a in rng.permutation(np.array(axes))[: 1 + (k // 2) % len(axes)]:
                p[a] = rng.random() * 3 * R if rng.random() < 0.5 else L[a] - rng.random() * 3 * R
        p[2] = R * (1 + SPREAD) + rng.random() * (L[2] - 2 * R * (1 + SPREAD))
        d = pos[:k] - p
        d[:, :2] -= L[:2] * np.round(d[:, :2] / L[:2])
        if k and np.min(np.sqrt((d ** 2).sum(1)) - rad[:k] - rad[k]) < 0.0:
            continue
        pos[k] = p
        k += 1
    assert k == n, "placed them all"
    return pos, rad


def _image_d(a, b, L, periodic):
    d = b - a
    for ax in periodic:
        k = "xy".index(ax)
        d[..., k] -= L[k] * np.round(d[..., k] / L[k])
    return d


def _brute_force(pos, rad, skin, L, periodic):
    d = _image_d(pos[:, None, :], pos[None, :, :], L, periodic)
    dist = np.sqrt(np.einsum("ijk,ijk->ij", d, d))
    rc = rad[:, None] + rad[None, :] + skin
    iu, ju = np.triu_indices(len(rad), k=1)
    band = np.abs(dist[iu, ju] - rc[iu, ju]) < 1e-9 * rc[iu, ju]
    sel = dist[iu, ju] < rc[iu, ju]
    return set(zip(iu[sel & ~band].tolist(), ju[sel & ~band].tolist())), set(zip(iu[band].tolist(), ju[band].tolist()))


def _listed(sim):
    s = sim.state
    out = []
    for i in range(s.n):
        row = s.nj[s.nstart[i]:s.nstart[i + 1]]
        assert np.all(row > i), "half list: row i holds j > i only"
        assert np.all(np.diff(row) > 0), "a row is ascending (the canonical order of the sums)"
        for j in row:
            a, b = int(s.pid[i]), int(s.pid[j])
            out.append((min(a, b), max(a, b)))
    assert len(out) == len(set(out)), "a pair listed twice"
    return set(out)


def _check(sim, periodic, box):
    s = sim.state
    xref = np.empty_like(s.xref)
    xref[s.pid] = s.xref
    inside, band = _brute_force(xref, sim.by_id("rad"), float(sim.fp[K.FP_SKIN]), np.array(box), periodic)
    listed = _listed(sim)
    assert inside - listed == set(), "pairs within r_i + r_j + skin (nearest image) missing from the list"
    assert listed - inside - band == set(), "pairs beyond r_i + r_j + skin in the list"
    return listed, inside


def _sim(pos, rad, periodic, box=BOX, vel=None, walls=False, axis=None, skin=0.3, **kw):
    deck = make_deck(material=SOFT, radius=R, count=len(rad), box=box, radius_spread=SPREAD, walls=walls,
                     restitution=0.5, friction=0.5, skin=skin, periodic=periodic, **kw)
    sim = make_simulation(deck, pos, rad, vel=vel)
    if axis is not None:  # the cells' slowest axis held (the MPI engine's flag keeps it)
        sim.ip[K.IP_FLAGS] = 1
        sim.ip[K.IP_SLOW_AXIS] = axis
    return sim


@pytest.mark.parametrize("periodic", [("x",), ("y",), ("x", "y")])
@pytest.mark.parametrize("axis", [None, 0, 1, 2])
def test_list_equals_brute_force_with_images(periodic, axis):
    pos, rad = _grains(3, 60, BOX, axes=["xy".index(a) for a in periodic])
    sim = _sim(pos, rad, periodic, axis=axis)
    sim.prime()
    listed, _ = _check(sim, periodic, BOX)
    # pairs across a seam are there, and a plain search would miss them
    plain, _ = _brute_force(pos, rad, float(sim.fp[K.FP_SKIN]), np.array(BOX), ())
    assert len(listed - plain) >= 3
    if axis is not None:
        assert int(sim.ip[K.IP_SLOW_AXIS]) == axis


@pytest.mark.parametrize("periodic", [("x",), ("x", "y")])
def test_list_follows_grains_across_the_seams(periodic):
    """Moving grains, many rebuilds: every list equals brute force at its build's positions, every
    grain stays in the box on its periodic axes."""
    pos, rad = _grains(5, 60, BOX, axes=["xy".index(a) for a in periodic])
    rng = np.random.default_rng(6)
    vel = 0.5 * rng.standard_normal((len(rad), 3))
    vel[:, 0] += 0.7  # a drift across the x seam
    sim = _sim(pos, rad, periodic, vel=vel, walls=True)
    sim.set_dt(DT)
    builds = []
    for _ in range(12):
        sim.advance(40)
        _check(sim, periodic, BOX)
        builds.append(int(sim.ip[K.IP_REBUILDS]))
        for ax in periodic:
            k = "xy".index(ax)
            assert np.all((sim.state.pos[:, k] >= 0.0) & (sim.state.pos[:, k] <= BOX[k]))
    assert builds[-1] > 10
    x = sim.by_id("pos")
    assert not np.array_equal(x, pos)


def test_two_cell_period():
    """An edge of exactly two cells (the shortest box.periodic takes): each pair listed once."""
    box = (2 * (2 * R * (1 + SPREAD) + 0.3 * R * (1 + SPREAD)) * 1.001, 0.0101, 0.0117)
    pos, rad = _grains(8, 25, box)
    sim = _sim(pos, rad, ("x", "y"), box=box)
    sim.prime()
    assert int(sim.ip[K.IP_NX]) == 2
    _check(sim, ("x", "y"), box)


def test_no_periodic_axis_sets_no_bit():
    pos, rad = _grains(3, 30, BOX, near_seams=False)
    sim = _sim(pos, rad, (), walls=True)
    assert int(sim.ip[K.IP_WALLS]) == 0b11111
    sim = _sim(pos, rad, ("x",), walls=True)
    assert int(sim.ip[K.IP_WALLS]) == 0b11100 | K.PERIODIC_X
    sim = _sim(pos, rad, ("x", "y"), walls=True, lid=True)
    assert int(sim.ip[K.IP_WALLS]) == 0b110000 | K.PERIODIC_X | K.PERIODIC_Y


def _threaded(threads, periodic):
    numba.set_num_threads(threads)
    assert numba.get_num_threads() == threads
    pos, rad = _grains(9, 60, BOX, axes=["xy".index(a) for a in periodic])
    rng = np.random.default_rng(10)
    vel = rng.standard_normal((len(rad), 3))
    vel[:, 0] += 0.4
    sim = _sim(pos, rad, periodic, vel=vel, walls=True, g=9.8, rolling=0.2)
    sim.set_dt(DT)
    sim.advance(600)
    sim.ip[K.IP_REBUILD] = 1  # a rebuild (re-sort) mid-run as well
    sim.advance(600)
    return sim, sim.energies()


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs at least 2 numba threads")
@pytest.mark.parametrize("periodic", [("x",), ("x", "y")])
def test_bitwise_identical_on_one_and_two_threads(periodic):
    s1, e1 = _threaded(1, periodic)
    s2, e2 = _threaded(2, periodic)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert e1["contacts"] > 3 and e1["dissipated_normal"] > 0 and int(s2.state.trs[s2.state.n]) > 0, "in contact, pairs across the row blocks"
    assert int(s1.ip[K.IP_REBUILDS]) > 3
    assert np.array_equal(s1.state.pid, s2.state.pid)
    for name in ("pos", "vel", "omg", "frc", "trq"):
        assert np.array_equal(s1.by_id(name), s2.by_id(name)), name
    for k in ("total", "elastic_tangential", "dissipated_normal", "dissipated_wall"):
        assert e1[k] == e2[k], k


def test_a_periodic_edge_of_one_cell_is_refused():
    """Below two cells a grain could meet two images of another: the Simulation refuses (exit 2),
    naming box.periodic (stages.check refuses the deck before, from its largest radius)."""
    from cratersim.errors import DeckError
    deck = make_deck(material=SOFT, radius=R, count=2, box=(0.0045, 0.01, 0.01), periodic=("x",))
    with pytest.raises(DeckError, match=r"box.periodic.*box.size\[0\]"):
        make_simulation(deck, np.array([[1e-3, 3e-3, 3e-3], [3e-3, 6e-3, 3e-3]]), np.full(2, R))
