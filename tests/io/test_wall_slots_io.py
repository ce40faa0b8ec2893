"""Wall contacts live in slots (State.wslot / wgrain / whist): checkpoints keep them exactly, and
a state written before slots existed (a dense n x 6 x 3 wall history) still loads."""
import h5py
import numpy as np
import pytest

from helpers.scenes import walled_cloud


def _scene(rolling=0.0, gamma=0.0):
    sim = walled_cloud(6, 7, rolling=rolling, surface_energy=gamma)
    sim.advance(200)
    return sim


@pytest.mark.parametrize("rolling, gamma", [(0.0, 0.0), (0.3, 0.0), (0.0, 5.0), (0.3, 5.0)])
def test_checkpoint_keeps_wall_slots_and_restarts_bitwise(tmp_path, rolling, gamma):
    """(rolling: contact.rolling_friction, whose springs are 3 more history columns; gamma:
    contact.surface_energy, whose flag is one more, and the adhesive energy's reference)"""
    from cratersim.io.files import read_state, save_state
    from cratersim.solver import Simulation
    sim = _scene(rolling, gamma)
    dense = sim.state.wall_history()
    assert np.count_nonzero(dense) > 0                 # walls carry tangential springs
    with h5py.File(tmp_path / "s.h5", "w") as f:
        save_state(f.create_group("state"), sim)
    with h5py.File(tmp_path / "s.h5", "r") as f:
        back = Simulation.from_checkpoint(read_state(f["state"]), sim.deck)
    nw = int(sim.state.wnum[0])
    assert int(back.state.wnum[0]) == nw
    assert np.array_equal(back.state.wgrain[:nw], sim.state.wgrain[:nw])
    assert np.array_equal(back.state.wslot, sim.state.wslot)
    assert np.array_equal(back.state.wall_history(), dense)
    assert back.state.roll == (rolling > 0) and back.state.coh == (gamma > 0) and back.ip[3] == sim.ip[3]
    npair = int(sim.state.nstart[sim.state.n])
    if rolling:
        assert np.any(dense[:, :, 3:6] != 0.0), "the walls' rolling springs are loaded"
        assert np.array_equal(back.state.hist[:npair], sim.state.hist[:npair])
    if gamma:
        assert np.count_nonzero(dense[:, :, -1]) > 5 and np.count_nonzero(sim.state.hist[:npair, -1]) > 5
        assert np.array_equal(back.state.hist[:npair], sim.state.hist[:npair])
    sim.advance(150)
    back.advance(150)
    for name in ("pos", "vel", "omg"):
        assert np.array_equal(back.by_id(name), sim.by_id(name)), name
    e1, e2 = sim.energies(), back.energies()
    assert e1["total"] == e2["total"] and e1["dissipated_normal"] == e2["dissipated_normal"]


def test_a_dense_wall_history_from_before_slots_still_loads(tmp_path):
    from cratersim.io.files import read_state, save_state
    from cratersim.solver import Simulation
    sim = _scene()
    dense = sim.state.wall_history()
    with h5py.File(tmp_path / "s.h5", "w") as f:
        g = f.create_group("state")
        save_state(g, sim)
        del g["wall_grain"], g["wall_hist"]
        g["whist"] = dense                             # the layout written before wall slots
    with h5py.File(tmp_path / "s.h5", "r") as f:
        back = Simulation.from_checkpoint(read_state(f["state"]), sim.deck)
    assert np.array_equal(back.state.wall_history(), dense)
    assert back.ip[8] == 1                             # the next step builds the lists (and slots)
    sim.advance(150)
    back.advance(150)
    # the rebuild sums in another order: the same motion to rounding, not bitwise
    assert np.allclose(back.by_id("pos"), sim.by_id("pos"), rtol=0, atol=1e-12)
    e0, e1 = sim.energies(), back.energies()
    assert abs(e1["total"] - e0["total"]) <= 1e-9 * abs(e0["total"])


def test_a_state_from_before_the_slowest_axis_loads_as_y_slowest_and_restarts_bitwise(tmp_path):
    """States written before the list build chose the cells' slowest axis (an ip of 10 entries)
    were sorted with y slowest: they load with ip[10] = 1 and go on exactly as the run that
    wrote them; a column along z switches to z at its next list build."""
    from cratersim.io.files import read_state, save_state
    from cratersim.solver import Simulation
    from helpers.scenes import walled_column
    sim = _scene()
    sim.fp[12] = 0.0                                   # as then: a fixed skin
    assert int(sim.ip[10]) == 1                        # a cube: y stays
    with h5py.File(tmp_path / "s.h5", "w") as f:
        g = f.create_group("state")
        save_state(g, sim)
        ip, fp = g["ip"][...], g["fp"][...]
        del g["ip"], g["fp"]
        g["ip"] = ip[:10]                              # the layout written before ip[10]
        g["fp"] = fp[:12]
    with h5py.File(tmp_path / "s.h5", "r") as f:
        back = Simulation.from_checkpoint(read_state(f["state"]), sim.deck)
    assert back.ip.shape[0] == 13 and int(back.ip[10]) == 1  # (ip[11], ip[12]: the adaptive skin and step)
    sim.advance(150)
    back.advance(150)
    for name in ("pos", "vel", "omg"):
        assert np.array_equal(back.by_id(name), sim.by_id(name)), name
    col = walled_column(2, 3)
    col.ip[10] = 1
    with h5py.File(tmp_path / "c.h5", "w") as f:
        g = f.create_group("state")
        save_state(g, col)
        ip = g["ip"][...]
        del g["ip"]
        g["ip"] = ip[:10]
    with h5py.File(tmp_path / "c.h5", "r") as f:
        back = Simulation.from_checkpoint(read_state(f["state"]), col.deck)
    assert int(back.ip[10]) == 1
    back.advance(1)                                    # the first step builds the lists
    assert int(back.ip[10]) == 2
