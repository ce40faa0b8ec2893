"""The sequential packing on periodic sides (box.periodic): no overlap with any grain's nearest
image, every grain held up by its contacts across the seams too, grains resting on supports
across the seam, positions wrapped into the period."""
import math

import numpy as np
import pytest

from cratersim.packing import sequential_pack
from test_packing import _held


def _pack(n, L, per, seed=1, spread=0.05, r0=1e-3):
    rng = np.random.default_rng(seed)
    rad = r0 * (1.0 + spread * (2.0 * rng.random(n) - 1.0))
    ux, uy, ua = rng.random(n), rng.random(n), 2 * math.pi * rng.random(n)
    cs = 2.0 * rad.max()
    nz = int(2.0 * np.sum(4 / 3 * math.pi * rad ** 3) / (0.5 * L * L) / cs) + 4
    pos = np.zeros((n, 3))
    stats = np.zeros(3)
    sequential_pack(rad, L, L, ux, uy, ua, cs, nz, pos, stats, per)
    return pos, rad, stats


def _image_d(pos, L, per):
    d = pos[:, None, :] - pos[None, :, :]
    for ax in (0, 1):
        if per & (1 << ax):
            d[..., ax] -= L * np.round(d[..., ax] / L)
    return d


@pytest.mark.parametrize("per", [1, 2, 3])
def test_periodic_packing_has_no_overlaps_and_every_grain_rests(per):
    L = 0.014
    pos, rad, stats = _pack(1200, L, per, seed=3)
    assert stats[0] == 0, "no grain left unfinished"
    dv = _image_d(pos, L, per)
    d = np.linalg.norm(dv, axis=2)
    np.fill_diagonal(d, np.inf)
    s = rad[:, None] + rad[None, :]
    assert np.min((d - s) / rad[:, None]) > -1e-6, "an overlap (nearest images included)"
    raw = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    across = (d < s * (1 + 1e-7)) & (raw > 0.5 * L)
    assert np.sum(across) // 2 > 30, "grains rest on supports across the seam"
    for ax in (0, 1):
        if per & (1 << ax):
            assert np.all((pos[:, ax] >= 0) & (pos[:, ax] < L))
        else:
            assert np.all(pos[:, ax] - rad >= -1e-12) and np.all(L - pos[:, ax] - rad >= -1e-12)
    for i in range(len(rad)):
        nrm = [dv[i, j] / d[i, j] for j in np.nonzero(d[i] < s[i] * (1 + 1e-7))[0]]
        if pos[i, 2] - rad[i] < 1e-9 * rad[i]:
            nrm.append(np.array([0.0, 0.0, 1.0]))
        for ax in (0, 1):
            if per & (1 << ax):
                continue
            if pos[i, ax] - rad[i] < 1e-9 * rad[i]:
                nrm.append(np.eye(3)[ax])
            if L - pos[i, ax] - rad[i] < 1e-9 * rad[i]:
                nrm.append(-np.eye(3)[ax])
        assert _held(pos[i], rad[i], nrm), f"grain {i} at {pos[i]} is not held up"


def test_periodic_packing_fraction_is_the_bulk_one_at_the_seam():
    """Across a periodic seam the bed packs as in its bulk (no wall layering): the solid fraction
    of a slab around the seam x = 0 is that of the middle slab, within 0.03 (a slab holds some
    300 grains)."""
    L = 0.02
    pos, rad, _ = _pack(3000, L, 3, seed=2, spread=0.0)

    def fraction(x0):
        lo, hi = np.array([x0 - 0.003, 0.0, 0.002]), np.array([x0 + 0.003, L, 0.008])
        g = np.stack(np.meshgrid(*[np.linspace(lo[k], hi[k], 40) for k in range(3)], indexing="ij"), -1).reshape(-1, 3)
        g[:, 0] %= L
        inside = np.zeros(len(g), bool)
        for p, r in zip(pos, rad):
            dd = g - p
            dd[:, :2] -= L * np.round(dd[:, :2] / L)
            inside |= np.sum(dd ** 2, axis=1) < r * r
        return inside.mean()
    seam, mid = fraction(0.0), fraction(0.5 * L)
    assert 0.54 < mid < 0.62, mid
    assert abs(seam - mid) < 0.03, (seam, mid)
