"""Domain geometry: the box cut into a px x py grid of vertical bricks (pure numpy, no MPI).

The bed is wide and shallow and the ejecta curtain rises above it, so the vertical is never
cut: each brick is a full-height column.  For P ranks, (px, py) with px * py = P is chosen to
minimise the area of the internal cuts, (px - 1) Ly + (py - 1) Lx (times the height): P = 2
cuts the longer side into two slabs, P = 4 on a square box gives 2 x 2 bricks.  A grain
belongs to the brick that holds its centre; grains outside the box (ejecta of a wall-less
box) belong to the nearest brick.  rank = ix + px * iy.  Across a periodic side (box.periodic)
the bricks at the two ends are neighbours, and distances to a brick are taken the short way
round (the grains are wrapped into the box there).
"""
from __future__ import annotations

import numpy as np


def choose_grid(P: int, Lx: float, Ly: float) -> tuple[int, int]:
    best = None
    for px in range(1, P + 1):
        if P % px:
            continue
        py = P // px
        cost = (px - 1) * Ly + (py - 1) * Lx
        # ties: prefer the longer side cut more often, then fewer x cuts
        key = (round(cost, 12), -(px if Lx >= Ly else py))
        if best is None or key < best[0]:
            best = (key, (px, py))
    return best[1]


class Decomposition:
    def __init__(self, L, P: int, periodic=()):
        self.L = np.asarray(L, dtype=np.float64)
        self.P = int(P)
        self.periodic = ("x" in periodic, "y" in periodic)
        self.px, self.py = choose_grid(self.P, float(self.L[0]), float(self.L[1]))
        self.wx = self.L[0] / self.px
        self.wy = self.L[1] / self.py

    def describe(self) -> str:
        if self.P == 1:
            return "1 rank (no decomposition)"
        kind = "slabs" if 1 in (self.px, self.py) else "bricks"
        return f"{self.P} ranks: {self.px} x {self.py} {kind} of {self.wx:.4g} x {self.wy:.4g} m, full height"

    def index(self, rank: int) -> tuple[int, int]:
        return rank % self.px, rank // self.px

    def bounds(self, rank: int) -> tuple[float, float, float, float]:
        ix, iy = self.index(rank)
        return ix * self.wx, (ix + 1) * self.wx, iy * self.wy, (iy + 1) * self.wy

    def owner(self, pos: np.ndarray) -> np.ndarray:
        ix = np.clip(np.floor(pos[:, 0] / self.wx), 0, self.px - 1).astype(np.int64)
        iy = np.clip(np.floor(pos[:, 1] / self.wy), 0, self.py - 1).astype(np.int64)
        return ix + self.px * iy

    def _extended(self, rank):
        """The brick, with the outermost sides open (grains beyond the box belong to it)."""
        x0, x1, y0, y1 = self.bounds(rank)
        ix, iy = self.index(rank)
        px, py = self.periodic
        if ix == 0 and not px:
            x0 = -np.inf
        if ix == self.px - 1 and not px:
            x1 = np.inf
        if iy == 0 and not py:
            y0 = -np.inf
        if iy == self.py - 1 and not py:
            y1 = np.inf
        return x0, x1, y0, y1

    def _gap(self, a, lo, hi, axis):
        """Distance of coordinates a from [lo, hi] along an axis (0 inside): the short way round on a
        periodic one."""
        d = np.maximum(np.maximum(lo - a, a - hi), 0.0)
        if self.periodic[axis]:
            L = self.L[axis]
            for s in (-L, L):
                d = np.minimum(d, np.maximum(np.maximum(lo - (a + s), (a + s) - hi), 0.0))
        return d

    def near(self, pos: np.ndarray, rank: int, width: float) -> np.ndarray:
        """Grains within `width` (horizontal distance) of rank's brick, or inside it."""
        x0, x1, y0, y1 = self._extended(rank)
        dx = self._gap(pos[:, 0], x0, x1, 0)
        dy = self._gap(pos[:, 1], y0, y1, 1)
        return dx * dx + dy * dy < width * width

    def neighbours(self, rank: int, width: float) -> list[int]:
        """Ranks whose bricks come within `width` of this one (candidates for halo traffic)."""
        x0, x1, y0, y1 = self.bounds(rank)
        out = []
        for r in range(self.P):
            if r == rank:
                continue
            a0, a1, b0, b1 = self.bounds(r)
            gx = max(a0 - x1, x0 - a1, 0.0)
            gy = max(b0 - y1, y0 - b1, 0.0)
            if self.periodic[0]:
                gx = min(gx, max(a0 + self.L[0] - x1, x0 - (a1 + self.L[0]), 0.0),
                         max(a0 - self.L[0] - x1, x0 - (a1 - self.L[0]), 0.0))
            if self.periodic[1]:
                gy = min(gy, max(b0 + self.L[1] - y1, y0 - (b1 + self.L[1]), 0.0),
                         max(b0 - self.L[1] - y1, y0 - (b1 - self.L[1]), 0.0))
            if gx * gx + gy * gy < width * width:
                out.append(r)
        return out
