"""The binned pre-check of surface._stack_mask keeps exactly the grains of the full sort
(surface._stack_sorted), and the crater does not depend on the order the grains are stored in
(beyond which of equally high grains marks a column top)."""
import numpy as np
import pytest

from cratersim.analysis import crater, surface, synthetic


def _blocks(pos, r, cell=2e-3, block=3, side=0.064):
    n = int(np.ceil(side / cell))
    ix = np.clip((pos[:, 0] / cell).astype(np.int64), 0, n - 1)
    iy = np.clip((pos[:, 1] / cell).astype(np.int64), 0, n - 1)
    nby = (n + block - 1) // block
    return (ix // block) * nby + (iy // block), nby * nby


@pytest.mark.parametrize("seed", range(6))
def test_binned_check_keeps_exactly_the_sorted_stack(seed):
    rng = np.random.default_rng(seed)
    pos, L = synthetic.lattice_bed(32, 32, 12, 1e-3, 0.3, rng)
    pos = pos[rng.permutation(len(pos))]
    r = rng.uniform(0.8e-3, 1.2e-3, len(pos))
    fly = rng.random(len(pos)) < [0.0, 0.001, 0.01, 0.05, 0.2, 0.5][seed]
    pos[fly, 2] += rng.uniform(0.0, 0.03, int(fly.sum()))      # some just above, some far above
    hole = rng.random(len(pos)) < 0.02 * (seed % 2)
    pos[hole, 2] -= 0.004                                       # voids inside the stack
    blk, nblk = _blocks(pos, r)
    for gap in (1e-3, 4e-3, 1e-2):
        fast = surface._stack_mask(blk, pos[:, 2] - r, pos[:, 2] + r, gap, nblk)
        slow = surface._stack_sorted(blk, pos[:, 2] - r, pos[:, 2] + r, gap)
        assert np.array_equal(fast, slow), (seed, gap)
    if seed >= 2:
        assert not slow.all()                                   # the test has breaks to find


def test_crater_does_not_depend_on_the_grain_order(tmp_path):
    import h5py

    t = synthetic.write_synthetic_impact(tmp_path / "a.h5", n_side=20, nz=10, crater_radius=10.0)
    perm = np.random.default_rng(5).permutation(t["n_grains"])
    with h5py.File(t["path"], "r") as f:
        rad = f["grains/radius"][:]
        box = (0.0, 0.04, 0.0, 0.04)
        for s in range(f["snapshots/pos"].shape[0]):
            p = f["snapshots/pos"][s]
            a = crater.measure_crater(p, rad, box, t["impact_point"], t["surface_height"], 1e-3)
            b = crater.measure_crater(p[perm], rad[perm], box, t["impact_point"], t["surface_height"], 1e-3)
            # equal column tops (the lattice's layers) are placed at the grain of the largest
            # index, so the order moves them within their column: agreement to 0.1 grain radius
            assert a["radius"] == pytest.approx(b["radius"], abs=1e-4)
            assert a["depth"] == pytest.approx(b["depth"], abs=1e-4)
            assert np.array_equal(np.sort(a["points"].top), np.sort(b["points"].top))
