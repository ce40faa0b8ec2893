"""Rolling resistance widens every contact history from 3 to 6 columns (State(roll=True)); a
history of the other width (a bed deposited without it, an impact deck with it) fills the
columns both have."""
import numpy as np

from cratersim.state import State


def test_history_widths():
    off, on = State(10, 1, True, 1), State(10, 1, True, 1, roll=True)
    assert off.hw == 3 and off.hist.shape[1] == 3 and off.whist.shape[2] == 3 and off.xc.shape[1] == 14
    assert on.hw == 6 and on.hist.shape[1] == 6 and on.whist.shape[2] == 6 and on.bhist.shape[1] == 6
    assert on.bt.shape[1] == 6 and on.xc.shape[1] == 20
    assert not State(10, 0, False, 1, roll=True).roll, "no rotation, no rolling springs"


def test_a_narrower_wall_history_fills_the_tangential_columns():
    on = State(4, 0, True, 1, roll=True)
    a = np.zeros((4, 6, 3))
    a[2, 4] = [1.0, 2.0, 3.0]
    on.set_wall_history(a)
    back = on.wall_history()
    assert back.shape == (4, 6, 6)
    assert np.array_equal(back[2, 4], [1.0, 2.0, 3.0, 0.0, 0.0, 0.0])
    off = State(4, 0, True, 1)
    off.set_wall_history(back)
    assert np.array_equal(off.wall_history()[2, 4], [1.0, 2.0, 3.0])
