"""Periodic sides (box.periodic): the nearest image of a distance, a coordinate wrapped into the box."""
from __future__ import annotations

import math

from numba import njit

from .jit import JIT


@njit(inline="always", **JIT)
def _image(d, L):
    """A coordinate difference d to its nearest image across the period L, for |d| < 3 L / 2
    (grains are wrapped at every drift: two grains' difference is within the box, a list's
    reference positions within it plus half a skin)."""
    if d > 0.5 * L:
        return d - L
    if d < -0.5 * L:
        return d + L
    return d


@njit(inline="always", **JIT)
def _image_any(d, L):
    """d to its nearest image across the period L, for any d (a large body, which is not wrapped)."""
    return d - L * math.floor(d / L + 0.5)


@njit(inline="always", **JIT)
def _wrap(x, L):
    """A coordinate that left [0, L) by less than L, back into [0, L] (x - L is exact there)."""
    if x >= L:
        return x - L
    if x < 0.0:
        return x + L
    return x
