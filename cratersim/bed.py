"""Measuring a bed: surface height, porosity and contacts per grain in a central volume.

Central volume: horizontally the middle of the box, at least 3 grain diameters (and 15 % of
the edge) from every side wall; vertically from 3 diameters above the floor to 3 diameters
below the surface.  Surface height: the median over the central columns (square columns of
one diameter) of the highest grain top (z + r) in each column; roughness: the rms of those tops
about their mean.  Porosity: 1 - the fraction of
a regular voxel grid (about 0.1 diameter spacing, at most 2e6 voxels) inside a grain.
"""
from __future__ import annotations

import numpy as np


def surface_height(pos, rad, x0, x1, y0, y1, cell, rms=False):
    sel = (pos[:, 0] >= x0) & (pos[:, 0] < x1) & (pos[:, 1] >= y0) & (pos[:, 1] < y1)
    if not np.any(sel):
        return (float("nan"), float("nan")) if rms else float("nan")
    nx = max(1, int((x1 - x0) / cell))
    ny = max(1, int((y1 - y0) / cell))
    ix = np.clip(((pos[sel, 0] - x0) / (x1 - x0) * nx).astype(int), 0, nx - 1)
    iy = np.clip(((pos[sel, 1] - y0) / (y1 - y0) * ny).astype(int), 0, ny - 1)
    top = np.full(nx * ny, -np.inf)
    np.maximum.at(top, ix + nx * iy, pos[sel, 2] + rad[sel])
    top = top[np.isfinite(top)]
    if rms:
        return float(np.median(top)), float(np.std(top))
    return float(np.median(top))


def measure_bed(pos, rad, box, contacts_per_grain=None, density=None):
    from .kernels import voxel_fill
    L = box
    d = 2.0 * float(np.max(rad))
    mx = max(3 * d, 0.15 * L[0])
    my = max(3 * d, 0.15 * L[1])
    x0, x1, y0, y1 = mx, L[0] - mx, my, L[1] - my
    if x1 <= x0 or y1 <= y0:
        x0, x1, y0, y1 = 0.25 * L[0], 0.75 * L[0], 0.25 * L[1], 0.75 * L[1]
    h, rough = surface_height(pos, rad, x0, x1, y0, y1, d, rms=True)
    z0, z1 = 3 * d, h - 3 * d
    if z1 - z0 < 2 * d:
        z0, z1 = 0.25 * h, 0.75 * h
    lo = np.array([x0, y0, z0])
    hi = np.array([x1, y1, z1])
    spacing = 0.1 * d
    nv = np.maximum(1, ((hi - lo) / spacing).astype(np.int64))
    while np.prod(nv) > 2_000_000:
        nv = np.maximum(1, (nv * 0.8).astype(np.int64))
    mask = np.zeros(tuple(int(v) for v in nv), np.uint8)
    voxel_fill(np.ascontiguousarray(pos), np.ascontiguousarray(rad), lo, hi, nv, mask)
    phi = float(mask.mean())
    out = dict(surface_height=h, roughness=rough, porosity=1.0 - phi, solid_fraction=phi,
               region=np.array([x0, x1, y0, y1, z0, z1]))
    if density is not None:
        out["bulk_density"] = phi * density
    if contacts_per_grain is not None:
        inside = ((pos[:, 0] >= x0) & (pos[:, 0] < x1) & (pos[:, 1] >= y0) & (pos[:, 1] < y1)
                  & (pos[:, 2] >= z0) & (pos[:, 2] < z1))
        out["contacts_per_grain"] = float(np.mean(contacts_per_grain[inside])) if np.any(inside) else float("nan")
    return out
