"""Bitwise reproducibility across thread counts (cratersim/kernels: every float sum whose order could
depend on the thread count is serial, parallel loops write only slots they own)."""
import numba
import numpy as np
import pytest

from helpers.scenes import walled_cloud, walled_column


def _run(threads, nsteps=300, rolling=0.0, gamma=0.0):
    numba.set_num_threads(threads)
    assert numba.get_num_threads() == threads
    sim = walled_cloud(7, 21, rolling=rolling, surface_energy=gamma)
    sim.advance(nsteps // 2)
    sim.ip[8] = 1                                  # force a rebuild (re-sort) mid-run as well
    sim.advance(nsteps - nsteps // 2)
    e = sim.energies()
    return sim, e


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs at least 2 numba threads")
@pytest.mark.parametrize("rolling, gamma", [(0.0, 0.0), (0.3, 0.0), (0.0, 5.0), (0.3, 5.0)])
def test_bitwise_identical_one_and_two_threads(rolling, gamma):
    """(rolling: contact.rolling_friction, the rolling torques in the row and column sums;
    gamma: contact.surface_energy, JKR contacts held below zero overlap by their flag)"""
    s1, e1 = _run(1, rolling=rolling, gamma=gamma)
    s2, e2 = _run(2, rolling=rolling, gamma=gamma)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert s1.state.roll == (rolling > 0) and s1.state.coh == (gamma > 0)
    if rolling:
        assert np.any(s1.state.hist[:, 3:6] != 0.0) and int(s2.state.trs[s2.state.n]) > 0
    if gamma:
        assert np.count_nonzero(s1.state.hist[:, -1]) > 5 and int(s2.state.trs[s2.state.n]) > 0
    assert e1["contacts"] > 30 and e1["wall_contacts"] > 5, "the scene must be in contact"
    assert s1.ip[7] > 3, "several rebuilds"
    assert e1["dissipated_tangential"] > 0.0
    assert np.array_equal(s1.state.pid, s2.state.pid), "same sorted order"
    for name in ("pos", "vel", "omg", "frc", "trq"):
        assert np.array_equal(s1.by_id(name), s2.by_id(name)), name
    for k in ("total", "elastic_tangential", "dissipated_normal", "dissipated_wall"):
        assert e1[k] == e2[k], k


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs at least 2 numba threads")
@pytest.mark.parametrize("axis", [0, 2])
def test_bitwise_identical_one_and_two_threads_with_cells_slowest_along_x_or_z(axis):
    """The same with the cells numbered x or z slowest (a column along that axis: the row
    blocks are slabs across it)."""
    out = []
    for threads in (1, 2):
        numba.set_num_threads(threads)
        sim = walled_column(axis, 9)
        sim.advance(150)
        sim.ip[8] = 1
        sim.advance(150)
        assert int(sim.ip[10]) == axis
        out.append((sim, sim.energies()))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    (s1, e1), (s2, e2) = out
    assert e1["contacts"] > 30 and e1["wall_contacts"] > 5
    assert int(s2.state.trs[s2.state.n]) > 0, "pairs across the row blocks"
    assert np.array_equal(s1.state.pid, s2.state.pid)
    for name in ("pos", "vel", "omg", "frc", "trq"):
        assert np.array_equal(s1.by_id(name), s2.by_id(name)), name
    assert e1["total"] == e2["total"]


def test_threading_layer_is_not_tbb_by_default():
    """Numba picks TBB first when libtbb is installed; on these short loops it costs ~30x."""
    import os
    if "NUMBA_THREADING_LAYER" in os.environ or "NUMBA_THREADING_LAYER_PRIORITY" in os.environ:
        pytest.skip("the user chose a threading layer")
    _run(numba.config.NUMBA_NUM_THREADS, nsteps=4)
    assert numba.threading_layer() in ("omp", "workqueue")


def _starved(monkeypatch, alloc: str, attr: str, threads: int):
    """_run with the State allocator `alloc` giving one slot at first (attr: an array it makes,
    present once the first allocation is done), and a reference run with room to spare; asserts
    that both end bitwise in the same state."""
    from cratersim.state import State
    orig = getattr(State, alloc)
    monkeypatch.setattr(State, alloc, lambda self, cap: orig(self, cap if hasattr(self, attr) else 1))
    small, e_small = _run(threads)
    monkeypatch.undo()
    ref, e_ref = _run(threads)
    for name in ("pos", "vel", "omg"):
        assert np.array_equal(small.by_id(name), ref.by_id(name)), name
    assert e_small["total"] == e_ref["total"]
    return small, e_small


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs at least 2 numba threads")
def test_cross_pair_slots_grow_on_demand(monkeypatch):
    """The threaded pair pass keeps the pairs that cross a row block in slots that grow when a
    rebuild needs more (kernels.CROSS_FULL): a run that starts with one slot ends bitwise where
    a run with room to spare does."""
    small, _ = _starved(monkeypatch, "_alloc_cross", "xc", 2)
    assert small.state.cross_cap > 1 and int(small.state.trs[small.state.n]) > 1


def test_wall_slots_grow_on_demand_and_cover_every_wall_contact(monkeypatch):
    """Only grains with a wall slot (within r + skin of a wall at the last list build) are
    visited by the wall pass; the slots grow when a rebuild needs more (kernels.WALL_FULL).
    A run that starts with one slot ends bitwise where a run with room to spare does, and at
    the end every grain that touches a wall (brute force over all grains) has a slot."""
    small, e_small = _starved(monkeypatch, "_alloc_walls", "wgrain", 1)
    s = small.state
    assert s.wall_cap > 1 and int(s.wnum[0]) > 1
    L = np.asarray(small.deck.box.size, float)
    gap = np.minimum(s.pos, L - s.pos) - s.rad[:, None]
    touching = np.flatnonzero((gap < 0).any(axis=1))
    assert touching.shape[0] > 0 and e_small["wall_contacts"] >= touching.shape[0]
    assert (s.wslot[touching] >= 0).all()
    nw = int(s.wnum[0])
    assert np.array_equal(s.wslot[s.wgrain[:nw]], np.arange(nw))


def test_one_material_path_equals_the_general_one():
    """All grains of one material: the pair pass puts that material's constants in the batch
    lanes once (fp[11] = 1 + its index) instead of gathering them per pair.  The same scene with
    its grains split between two materials of the same constants takes the general path and
    must end bitwise in the same state."""
    from cratersim.scene import make_simulation
    from cratersim.physics.tables import build_tables
    from helpers.scenes import cloud, make_deck, GLASS
    out = []
    for split in (False, True):
        pos, rad, vel, omg = cloud(6, 1e-3, 0.2, 0.86, 0.5, 5, centre=(0.01, 0.01, 0.01))
        deck = make_deck(material=GLASS, radius=1e-3, count=len(rad), box=(0.02, 0.02, 0.02), restitution=0.4,
                         friction=0.5, radius_spread=0.2)
        tables = build_tables(deck, ["grain", "grain"])
        mat = (np.arange(len(rad)) % 2) if split else np.zeros(len(rad), np.int64)
        sim = make_simulation(deck, pos, rad, vel=vel, omg=omg, mat=mat, tables=tables)
        sim.set_dt(2e-8)
        sim.advance(200)
        assert sim.fp[11] == (0.0 if split else 1.0)
        assert sim.energies()["contacts"] > 50
        out.append(sim)
    for name in ("pos", "vel", "omg"):
        assert np.array_equal(out[0].by_id(name), out[1].by_id(name)), name


@pytest.mark.skipif(__import__("platform").machine() not in ("x86_64", "AMD64")
                    or numba.config.NUMBA_NUM_THREADS < 2,
                    reason="the cycle counter is rdtsc on x86-64 (other targets may read 0); 2 threads")
def test_pair_pass_stamps_each_block_with_the_cycle_counter():
    """bench/phases.py --blocks times the row blocks of the threaded pair pass from the cycle
    counter each block reads at its start and end (bsum columns 10 and 11)."""
    sim, _ = _run(2, nsteps=4)
    sim.state.bsum[:, 10:12] = 0.0
    sim.advance(1)
    start, end = sim.state.bsum[:, 10], sim.state.bsum[:, 11]
    assert start.shape[0] >= 2
    assert np.all(start > 0) and np.all(end > start)
    # one thread: one block, stamped alike
    numba.set_num_threads(1)
    try:
        sim.state.bsum[:, 10:12] = 0.0
        sim.advance(1)
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert sim.state.bsum[0, 11] > sim.state.bsum[0, 10] > 0 and sim.state.bsum[1, 10] == 0.0


def _cross_pairs_brute(s, n):
    """Column j's cross pairs (rows i of earlier row blocks), in row order, by brute force over
    the list and the blocks' cut (kernels._block_rows)."""
    from cratersim import kernels as K
    want = {}
    for b in range(s.bsum.shape[0]):
        lo, hi = K._block_rows(s.bsum, n, b)
        for i in range(lo, hi):
            for k in range(s.nstart[i], s.nstart[i + 1]):
                if s.nj[k] >= hi:
                    want.setdefault(int(s.nj[k]), []).append((k, i))
    return want


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs at least 2 numba threads")
def test_block_cut_follows_the_blocks_times_and_changes_no_bit():
    """The threaded pair pass moves its row blocks' boundaries toward equal block times
    (kernels._balance, from each block's cycle counts): with the last block three times as slow
    as the others, each block's rows go half way to their share at the speed it ran, and the
    cross slots follow the new cut (brute force).  A run that starts from that cut (and moves
    it on, from its own timings) ends bitwise where the one-thread run does."""
    from cratersim import kernels as K
    ref, e_ref = _run(1)
    numba.set_num_threads(2)
    sim = walled_cloud(7, 21)
    sim.prime()  # the lists and the cut of the initial state (as advance's first call makes them)
    s = sim.state
    n = s.n
    nb = s.bsum.shape[0]
    rows = np.array([np.subtract(*K._block_rows(s.bsum, n, b)[::-1]) for b in range(nb)], float)
    t = np.full(nb, 1.0e6)
    t[-1] = 3.0e6
    s.bsum[:, 12] = t * K.BALANCE_STEPS
    s.bsum[:, 13] = K.BALANCE_STEPS
    K._balance(s.nstart, s.nj, n, s.bsum, s.trs, s.xk, s.xr)
    assert s.bsum[0, 15] == n and np.all(s.bsum[:, 12:14] == 0.0)
    speed = rows / t
    new = np.clip(0.5 * (rows + n * speed / speed.sum()), 0.25 * n / nb, 4.0 * n / nb)
    starts = np.concatenate([[0.0], np.cumsum(new)[:-1]]) * n / new.sum()
    got = np.array([K._block_rows(s.bsum, n, b)[0] for b in range(nb)])
    assert np.all(np.abs(got - starts) <= 1.0), (got, starts)
    assert K._block_rows(s.bsum, n, nb - 1)[1] == n and got[-1] > n - rows[-1], "the slow block lost rows"
    want = _cross_pairs_brute(s, n)
    assert sum(len(v) for v in want.values()) == s.trs[n] > 0
    for j in range(n):
        slots = range(s.trs[j], s.trs[j + 1])
        assert [(int(s.xk[q]), int(s.xr[q])) for q in slots] == want.get(j, []), j
    sim.advance(300 // 2)  # as _run does
    sim.ip[8] = 1
    sim.advance(300 - 300 // 2)
    for name in ("pos", "vel", "omg", "frc", "trq"):
        assert np.array_equal(ref.by_id(name), sim.by_id(name)), name
    assert sim.energies()["total"] == e_ref["total"]
