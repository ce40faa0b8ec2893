"""ParaView sidecar: an XDMF 2 file next to the HDF5 output, one grid per snapshot.

Open OUTPUT.xdmf in ParaView (XDMF Reader or Xdmf3ReaderS): two temporal collections, the grains
(Polyvertex, point data radius, id, velocity; speed is not stored: use the Calculator) and the
projectile (one point, its radius and velocity).  For spheres apply the Glyph filter with scale
array 'radius' (scale factor 2, sphere glyph).

ParaView (5.11, either reader) loads only the first time of a collection whose grids take their
snapshot as a hyperslab of the shared (S, N, 3) arrays /snapshots/pos and /snapshots/vel, so
every grid points at a dataset of its own: /xdmf/<k>/pos and /xdmf/<k>/vel, HDF5 virtual datasets
(N, 3) that map snapshot k of those arrays (no data is copied; the source is the file itself,
".", so the pair can be moved or renamed together).  The projectile's position and velocity at
each snapshot time (interpolated in /projectile, exact at its rows) are written into the XDMF
text itself.  A repeated snapshot time (a run's last snapshot can be written twice) gets one grid.

``python -m cratersim.io.xdmf OUTPUT.h5`` rewrites the views and the sidecar of an impact file.
"""
from __future__ import annotations

import sys
from pathlib import Path

import h5py
import numpy as np

VIEWS = "xdmf"                 # the group of per-snapshot virtual datasets


def _num(a) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(a))


def snapshot_grids(f) -> list[int]:
    """Indices of the snapshots that get a grid: one per distinct time."""
    t = np.asarray(f["snapshots/time"], dtype=float)
    if t.size == 0:
        return []
    return np.flatnonzero(np.concatenate([[True], np.diff(t) > 0])).tolist()


def write_views(f) -> list[int]:
    """(Re)make /xdmf/<k>/pos and vel, virtual (N, 3) views of snapshot k, in the open file f;
    returns the snapshot indices that have one."""
    if VIEWS in f:
        del f[VIEWS]
    g = f.create_group(VIEWS)
    g.attrs["about"] = ("virtual datasets: /xdmf/<k>/pos and vel are snapshot k of /snapshots/pos and "
                        "/snapshots/vel (no copy), for the XDMF sidecar; analysis reads /snapshots")
    ks = snapshot_grids(f)
    for k in ks:
        gk = g.create_group(str(k))
        for name in ("pos", "vel"):
            src = f[f"snapshots/{name}"]
            lay = h5py.VirtualLayout(shape=src.shape[1:], dtype=src.dtype)
            lay[...] = h5py.VirtualSource(".", f"/snapshots/{name}", shape=src.shape, dtype=src.dtype)[k]
            gk.create_virtual_dataset(name, lay)
    return ks


def _projectile(f):
    """(time, pos, vel, radius) of the projectile track, or None."""
    if "projectile" not in f or "time" not in f["projectile"] or not f["projectile/time"].shape[0]:
        return None
    p = f["projectile"]
    a = float(f["impact"].attrs["radius"]) if "impact" in f and "radius" in f["impact"].attrs else float("nan")
    return np.asarray(p["time"], float), np.asarray(p["pos"], float), np.asarray(p["vel"], float), a


def _at(track, t):
    """Position and velocity of the projectile at time t (linear between rows, exact at a row)."""
    tt, pos, vel, _ = track
    i = int(np.searchsorted(tt, t))
    if i < tt.size and tt[i] == t:
        return pos[i], vel[i]
    return (np.array([np.interp(t, tt, pos[:, c]) for c in range(3)]),
            np.array([np.interp(t, tt, vel[:, c]) for c in range(3)]))


def _hdf(name, path, dims, number="Float"):
    return (f'<DataItem Dimensions="{dims}" Format="HDF" NumberType="{number}" Precision="8">'
            f'{name}:{path}</DataItem>')


def write_xdmf(h5path) -> Path:
    """Write the views into h5path and its sidecar h5path.xdmf (module docstring); returns the sidecar."""
    h5path = Path(h5path)
    with h5py.File(h5path, "a") as f:
        ks = write_views(f)
        times = np.asarray(f["snapshots/time"], dtype=float)
        n = int(f["grains/id"].shape[0])
        track = _projectile(f)
        proj = [_at(track, times[k]) for k in ks] if track is not None else None
    name = h5path.name
    grains, bodies = [], []
    for j, k in enumerate(ks):
        t = f'<Time Value="{float(times[k])!r}"/>'
        grains.append(f"""   <Grid Name="grains_{k}" GridType="Uniform">
    {t}
    <Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>
    <Geometry GeometryType="XYZ">{_hdf(name, f"/{VIEWS}/{k}/pos", f"{n} 3")}</Geometry>
    <Attribute Name="velocity" AttributeType="Vector" Center="Node">{_hdf(name, f"/{VIEWS}/{k}/vel", f"{n} 3")}</Attribute>
    <Attribute Name="radius" AttributeType="Scalar" Center="Node">{_hdf(name, "/grains/radius", n)}</Attribute>
    <Attribute Name="id" AttributeType="Scalar" Center="Node">{_hdf(name, "/grains/id", n, "Int")}</Attribute>
   </Grid>""")
        if proj is not None:
            p, v = proj[j]
            bodies.append(f"""   <Grid Name="projectile_{k}" GridType="Uniform">
    {t}
    <Topology TopologyType="Polyvertex" NumberOfElements="1"/>
    <Geometry GeometryType="XYZ"><DataItem Dimensions="1 3" Format="XML" NumberType="Float" Precision="8">{_num(p)}</DataItem></Geometry>
    <Attribute Name="velocity" AttributeType="Vector" Center="Node"><DataItem Dimensions="1 3" Format="XML" NumberType="Float" Precision="8">{_num(v)}</DataItem></Attribute>
    <Attribute Name="radius" AttributeType="Scalar" Center="Node"><DataItem Dimensions="1" Format="XML" NumberType="Float" Precision="8">{_num(track[3])}</DataItem></Attribute>
   </Grid>""")

    def collection(title, grids):
        return (f'  <Grid Name="{title}" GridType="Collection" CollectionType="Temporal">\n'
                + "\n".join(grids) + "\n  </Grid>\n")
    text = ('<?xml version="1.0" ?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n<Xdmf Version="2.0">\n <Domain>\n'
            + collection("grains", grains) + (collection("projectile", bodies) if bodies else "")
            + " </Domain>\n</Xdmf>\n")
    out = h5path.with_suffix(".xdmf")
    out.write_text(text)
    return out


def main(argv) -> int:
    """``python -m cratersim.io.xdmf OUTPUT.h5``: exit 2 with one line on a bad argument or file."""
    from ..errors import CratersimError
    from .files import open_cratersim
    if len(argv) != 1:
        print("usage: python -m cratersim.io.xdmf OUTPUT.h5 (an impact output file)", file=sys.stderr)
        return 2
    try:
        open_cratersim(argv[0], kinds=("impact",)).close()
    except CratersimError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(write_xdmf(argv[0]))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main(sys.argv[1:]))
