"""Counter-based random numbers: U[0,1) keyed by (seed, particle id, stream), never by rank,
array index or call order (splitmix64), so the same deck always builds the same bed."""
from __future__ import annotations

import numpy as np


def uniform(seed: int, ids: np.ndarray, stream: int) -> np.ndarray:
    """U[0,1) per id: splitmix64 of (seed, id, stream)."""
    with np.errstate(over="ignore"):
        z = (np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15)
             + np.asarray(ids, dtype=np.uint64) * np.uint64(0xBF58476D1CE4E5B9)
             + np.uint64(stream) * np.uint64(0x94D049BB133111EB))
        z = z + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)
