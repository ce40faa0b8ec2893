"""The adaptive skin (neighbour.adaptive, kernels.SKIN_*): lists that last shrink the skin, fast
grains grow it back, and the lists stay exact: a run with it follows a run with the fixed skin
(the same pairs touch; only the order of the force sums differs), bitwise the same on 1 and 2
threads and across a restart."""
import numba
import numpy as np
import pytest

from cratersim import kernels as K
from helpers.scenes import GLASS, cloud, e_star, hertz_theory, make_deck, make_simulation, sphere_mass

R = 1e-3
N_SIDE = 5


def _lattice(adaptive=True):
    """A still cubic lattice of glass grains 0.1 R apart (listed at the default skin 0.3 R, not
    at a sixth of it), frictional, no gravity, no walls."""
    pos, rad, _, _ = cloud(N_SIDE, R, 0.0, 1.05, 0.0, 5, centre=(0.02, 0.02, 0.02))
    deck = make_deck(material=GLASS, radius=R, count=len(rad), box=(0.04, 0.04, 0.04), restitution=0.4,
                     friction=0.5)
    sim = make_simulation(deck, pos, rad)
    sim.set_skin(sim.skin_abs, adaptive=adaptive)
    m = sphere_mass(R, GLASS["density"])
    E, nu = GLASS["youngs_modulus"], GLASS["poisson_ratio"]
    sim.set_dt(hertz_theory(m / 2, R / 2, e_star(E, nu, E, nu), 2.0)["t_c"] / 50)
    sim.prime()
    return sim


def _shake(sim, speed=0.5):
    """Random velocities and spins (speed m/s): collisions from the next steps."""
    _, _, vel, omg = cloud(N_SIDE, R, 0.0, 1.05, speed, 5)
    sim.state.vel[:] = vel[sim.state.pid]  # the state is in the list's order; pid: each row's grain
    sim.state.omg[:] = omg[sim.state.pid]


def test_still_lists_shrink_the_skin_and_moving_grains_grow_it_back():
    sim = _lattice()
    smax = sim.fp[12]
    assert smax == sim.fp[2] > 0
    pairs0 = sim.state.nstart[sim.state.n]
    builds0 = sim.ip[7]
    sim.advance(7 * K.SKIN_LONG)
    assert sim.fp[2] == pytest.approx(K.SKIN_MIN * smax, rel=1e-12)  # 0.7^5 > 1/6: the 6th build stops there
    assert sim.ip[7] - builds0 == 6
    assert sim.state.nstart[sim.state.n] < 0.2 * pairs0  # the 0.1 R gaps fall out of the list
    _shake(sim, 0.5)  # the fastest grains ~1.5 m/s: a build every ~130 steps at the small skin, kept
    sim.advance(300)
    assert sim.fp[2] == pytest.approx(K.SKIN_MIN * smax, rel=1e-12)
    _shake(sim, 40.0)  # a build every few steps: the skin grows back (to 29 steps a list at 0.3 R)
    sim.advance(200)
    assert sim.fp[2] == pytest.approx(smax, rel=1e-12)


def test_the_adaptive_list_follows_the_fixed_one():
    a, f = _lattice(True), _lattice(False)
    a.advance(7 * K.SKIN_LONG)
    f.advance(7 * K.SKIN_LONG)
    assert np.array_equal(a.by_id("pos"), f.by_id("pos"))  # nothing moved: no force in either
    assert a.fp[2] < f.fp[2]
    _shake(a, 2.0)
    _shake(f, 2.0)
    for _ in range(8):
        a.advance(100)
        f.advance(100)
        # the same contacts and forces up to the order of the sums (round-off, grown by the
        # collisions): a missed contact would move grains by a good part of an overlap
        assert np.allclose(a.by_id("pos"), f.by_id("pos"), rtol=0, atol=1e-9 * R)
    assert a.fp[2] < f.fp[2] and a.ip[7] > f.ip[7]  # a smaller skin, with more builds
    assert a.energies()["dissipated_normal"] > 0  # the grains did collide


def test_a_skin_shrunk_while_grains_move_follows_the_fixed_one():
    """Slow grains (lists lasting beyond SKIN_LONG steps): the skin shrinks while they close the
    0.1 R gaps and collide, in chunks of steps shorter and longer than a list lasts."""
    a, f = _lattice(True), _lattice(False)
    _shake(a, 1.5)  # the fastest grains ~5 m/s: a list lasts ~250 steps at the deck's skin
    _shake(f, 1.5)
    shrunk = False
    for k in [700] * 3 + [53] * 10:  # chunks that hold shrinks and builds, then short ones
        a.advance(k)
        f.advance(k)
        shrunk = shrunk or a.fp[2] < f.fp[2]
        _assert_list_valid(a)
    assert np.allclose(a.by_id("pos"), f.by_id("pos"), rtol=0, atol=1e-9 * R)
    assert shrunk and a.energies()["dissipated_normal"] > 0


def _assert_list_valid(sim):
    """What a Verlet list promises: no grain has moved half a skin since the build, and every
    pair closer than the skin less both grains' moves since then is listed (brute force)."""
    s = sim.state
    n = s.n
    move = np.sqrt(s.disp2[:n])
    assert move.max() <= 0.5 * sim.fp[2] * (1 + 1e-9)
    listed = {(min(i, int(j)), max(i, int(j))) for i in range(n) for j in s.nj[s.nstart[i]:s.nstart[i + 1]]}
    d = np.linalg.norm(s.pos[:n, None, :] - s.pos[None, :n, :], axis=2) - (s.rad[:n, None] + s.rad[None, :n])
    need = d < sim.fp[2] - move[:, None] - move[None, :]
    for i, j in zip(*np.nonzero(np.triu(need, 1))):
        assert (i, j) in listed, (i, j)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs at least 2 numba threads")
def test_adaptive_skin_is_bitwise_the_same_on_one_and_two_threads():
    out = {}
    for threads in (1, 2):
        numba.set_num_threads(threads)
        sim = _lattice()
        sim.advance(3 * K.SKIN_LONG)
        _shake(sim)
        sim.advance(200)
        out[threads] = (sim.by_id("pos").copy(), sim.by_id("vel").copy(), sim.fp[2], int(sim.ip[7]))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert np.array_equal(out[1][0], out[2][0]) and np.array_equal(out[1][1], out[2][1])
    assert out[1][2:] == out[2][2:]


def test_a_restart_keeps_the_skin_and_the_steps_since_the_last_build(tmp_path):
    import h5py
    from cratersim.io.files import read_state, save_state
    from cratersim.solver import Simulation
    sim = _lattice()
    sim.advance(K.SKIN_LONG + 150)  # one shrink behind it, 150 steps into the next list
    with h5py.File(tmp_path / "s.h5", "w") as fh:
        save_state(fh.create_group("state"), sim)
    with h5py.File(tmp_path / "s.h5", "r") as fh:
        back = Simulation.from_checkpoint(read_state(fh["state"]), sim.deck)
    assert back.fp[2] == sim.fp[2] and back.ip[11] == sim.ip[11] == 150
    for s in (sim, back):
        s.advance(100)  # the next shrink comes 50 steps in
        _shake(s)
        s.advance(100)
    assert back.fp[2] == sim.fp[2] < sim.fp[12]
    for name in ("pos", "vel", "omg"):
        assert np.array_equal(back.by_id(name), sim.by_id(name)), name
