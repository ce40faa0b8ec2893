"""The import's overlap search (cells of one largest diameter) finds the deepest overlap that
brute force finds, also for a size ratio of 5."""
import numpy as np
import pytest

from cratersim.stages.importbed import deepest_overlap, parse_types
from cratersim.errors import DeckError


def brute(pos, rad):
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    ov = (rad[:, None] + rad[None] - d) / np.minimum(rad[:, None], rad[None])
    np.fill_diagonal(ov, -np.inf)
    i, j = np.unravel_index(np.argmax(ov), ov.shape)
    return float(ov[i, j]), {int(i), int(j)}


@pytest.mark.parametrize("ratio,seed", [(1.0, 1), (5.0, 2), (5.0, 3)])
def test_deepest_overlap_is_brute_force(ratio, seed):
    rng = np.random.default_rng(seed)
    n = 600
    rad = 1e-3 * np.exp(rng.uniform(0, np.log(ratio), n)) if ratio > 1 else np.full(n, 1e-3)
    pos = rng.uniform(0, 0.03, (n, 3))
    want, pair = brute(pos, rad)
    for block in (4_000_000, 50):  # one block, and many
        got, i, j = deepest_overlap(pos, rad, block=block)
        assert got == pytest.approx(want, rel=1e-12) and {i, j} == pair


def test_no_overlap_and_one_grain():
    pos = np.array([[0.0, 0, 0], [0.002, 0, 0], [0, 0.0025, 0]])
    assert deepest_overlap(pos, np.full(3, 1e-3)) == (0.0, -1, -1)
    assert deepest_overlap(pos[:1], np.full(1, 1e-3)) == (0.0, -1, -1)


def test_types_map_to_materials():
    t = np.array([1, 2, 2])
    assert parse_types(None, t, "quartz") == {1: "quartz", 2: "quartz"}
    assert parse_types("1=glass,*=sand", t, "quartz") == {1: "glass", 2: "sand"}
    with pytest.raises(DeckError, match="no material for type 2"):
        parse_types("1=glass", t, "quartz")
    with pytest.raises(DeckError, match="TYPE=MATERIAL"):
        parse_types("glass", t, "quartz")
