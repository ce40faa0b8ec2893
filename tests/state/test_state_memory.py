"""Memory budget of the state (issue 6: at most 600 bytes per grain plus a fixed overhead, so
that 20 million grains fit in 24 GB)."""
from cratersim.checkdeck import bytes_per_grain
from cratersim.state import State, batch_bytes as fixed_bytes


def test_state_is_under_600_bytes_per_grain_plus_fixed_batch_buffers():
    for n in (2_000, 100_000):
        st = State(n, 0, True, 1)
        batch = sum(getattr(st, k).nbytes for k in ("batg", "bato", "bent", "bsum"))
        assert st.fixed_bytes() == batch == fixed_bytes(n)
        assert (st.bytes() - batch) / n <= 600
    # the fixed part does not grow with the grains past 16 row blocks
    assert fixed_bytes(20_000_000) == fixed_bytes(400_000) < 2e6
    assert bytes_per_grain(True) <= 600
