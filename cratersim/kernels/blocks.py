"""The threaded pair pass's row blocks: their count, their balanced cuts, the cross pairs' slots."""
from __future__ import annotations

import numpy as np
from numba import njit

from .jit import JIT, _without_nrt


@njit(**JIT)
def nblocks(n, threads):
    """Row blocks of the threaded pair pass for n grains and a pool of `threads` threads (the
    State fixes it when it is made: one set of batch buffers per block; the pass and the list
    build take the count from them).  Results do not depend on it: every sum adds the same
    terms in the same order with any number of blocks (pair_forces).  More blocks let more
    threads work but make more pairs cross a block boundary, and a cross pair is evaluated
    twice and stored: one block per 25,000 grains, 2 to 16, and at most two per thread (the
    cross-pair shares and the block counts measured: docs/performance.md)."""
    return min(16, max(2, n // 25_000), max(2, 2 * threads))


# bsum columns of the row blocks' balance (the others: pair_forces): 12, 13 the block's cycles and
# steps since the last balance, 14 the block's first row, 15 (block 0) the grain count those
# first rows are for (any other: the even split b n / nb)
BALANCE_STEPS = 64  # steps between two looks at the blocks' times
BALANCE_TOL = 1.03  # the slowest block this much slower than the fastest: move the boundaries


@njit(inline="always", **JIT)
def _block_rows(bsum, n, b):
    """Rows lo..hi-1 of row block b of n grains: the balanced cut (bsum column 14, _balance)
    where it is set for n grains, else the even split."""
    nb = bsum.shape[0]
    if bsum[0, 15] != n:
        return b * n // nb, (b + 1) * n // nb
    lo = np.int64(bsum[b, 14])
    hi = n if b == nb - 1 else np.int64(bsum[b + 1, 14])
    return lo, hi


@njit(**_without_nrt(), **JIT)
def _cross_slots(nstart, nj, n, bsum, trs, xk, xr):
    """The cross pairs' slots of the row blocks (_block_rows; bsum has a row per block): those of
    column j are trs[j]..trs[j + 1], ordered by row; xk/xr[slot] = the pair and its row.
    Returns the number of cross pairs (the slots are assigned only when they fit in xk)."""
    nb = bsum.shape[0]
    for i in range(n + 1):
        trs[i] = 0
    # each block's pairs in one flat loop (a loop per row costs a mispredicted exit per row);
    # the row of a cross pair, when it has a slot, by
    # bisection of nstart (np.searchsorted)
    for b in range(nb):
        lo, hi = _block_rows(bsum, n, b)
        for k in range(nstart[lo], nstart[hi]):
            if nj[k] >= hi:
                trs[nj[k] + 1] += 1
    for i in range(n):
        trs[i + 1] += trs[i]
    total = trs[n]
    if total > xk.shape[0]:
        return total
    # trs[j] serves as column j's fill pointer (no scratch array: this kernel allocates nothing,
    # so that _balance and pair_forces compile without reference counting); each ends at the
    # next column's start, and a shift by one row puts the starts back
    for b in range(nb):
        lo, hi = _block_rows(bsum, n, b)
        for k in range(nstart[lo], nstart[hi]):
            j = nj[k]
            if j >= hi:
                q = trs[j]
                xk[q] = k
                # the row: the last a with nstart[a] <= k
                xr[q] = lo + np.searchsorted(nstart[lo:hi + 1], k, side="right") - 1
                trs[j] += 1
    for i in range(n, 0, -1):
        trs[i] = trs[i - 1]
    trs[0] = 0
    return total


@njit(**_without_nrt(), **JIT)
def _balance(nstart, nj, n, bsum, trs, xk, xr):
    """Move the row blocks' boundaries so that the blocks take the same time: each block's
    rows go half way to their share at the speed (rows per cycle) it ran at since the last
    look (bsum columns 12, 13: pair_forces), if the slowest block was BALANCE_TOL slower than
    the fastest; then the cross slots anew (the old cut is kept if they would not fit).
    The threads share the cores with whatever else runs on the machine and the blocks' work
    differs (on the 25k bed block 1 has a few per cent more; docs/performance.md), and every
    block waits for the slowest at the end of the pass.
    Results do not depend on where the boundaries are (pair_forces): a cut chosen from
    timings changes no bit."""
    nb = bsum.shape[0]
    tmin = np.inf
    tmax = 0.0
    speed = 0.0
    for b in range(nb):
        lo, hi = _block_rows(bsum, n, b)
        t = bsum[b, 12] / bsum[b, 13] if bsum[b, 13] > 0.0 else 0.0
        bsum[b, 13] = t  # (cycles a pass, for the next loop)
        tmin = min(tmin, t)
        tmax = max(tmax, t)
        speed += (hi - lo) / t if t > 0.0 and hi > lo else 0.0
    move = tmin > 0.0 and tmax > BALANCE_TOL * tmin and speed > 0.0 and n >= 4 * nb
    old_n = bsum[0, 15]
    # column 12 keeps the old first rows while the new ones are tried, 13 the new row counts
    for b in range(nb):
        lo, hi = _block_rows(bsum, n, b)
        bsum[b, 12] = lo
        bsum[b, 13] = 0.5 * ((hi - lo) + n * ((hi - lo) / bsum[b, 13]) / speed) if move else 0.0
    if move:
        # at least a quarter, at most four times the even share (then scaled to n rows in all)
        tot = 0.0
        for b in range(nb):
            bsum[b, 13] = min(max(bsum[b, 13], 0.25 * n / nb), 4.0 * n / nb)
            tot += bsum[b, 13]
        cum = 0.0
        for b in range(nb):
            bsum[b, 14] = float(min(max(np.int64(round(cum * n / tot)), b), n - (nb - b)))
            cum += bsum[b, 13]
        bsum[0, 14] = 0.0
        bsum[0, 15] = n
        if _cross_slots(nstart, nj, n, bsum, trs, xk, xr) > xk.shape[0]:
            for b in range(nb):
                bsum[b, 14] = bsum[b, 12]
            bsum[0, 15] = old_n
            _cross_slots(nstart, nj, n, bsum, trs, xk, xr)
    for b in range(nb):
        bsum[b, 12] = 0.0
        bsum[b, 13] = 0.0
