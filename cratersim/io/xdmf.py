"""ParaView sidecar: an XDMF 2 file next to the HDF5 output, pointing into its snapshots.

Open OUTPUT.xdmf in ParaView (Xdmf3ReaderS or XDMF Reader): a temporal collection of point
clouds (Polyvertex) with point data radius, id, velocity and speed... (speed is not stored:
use the Calculator).  For spheres, apply the Glyph filter with scale array 'radius'
(scale factor 2, sphere glyph).
"""
from __future__ import annotations

from pathlib import Path

import h5py


def _slab(h5name, path, k, n, comps):
    if comps == 1:
        return (f'<DataItem ItemType="HyperSlab" Dimensions="{n}" Type="HyperSlab">'
                f'<DataItem Dimensions="3 2" Format="XML">{k} 0 1 1 1 {n}</DataItem>'
                f'<DataItem Dimensions="1 {n}" Format="HDF" NumberType="Float" Precision="8">{h5name}:{path}</DataItem>'
                f'</DataItem>')
    return (f'<DataItem ItemType="HyperSlab" Dimensions="{n} {comps}" Type="HyperSlab">'
            f'<DataItem Dimensions="3 3" Format="XML">{k} 0 0 1 1 1 1 {n} {comps}</DataItem>'
            f'<DataItem Dimensions="{{S}} {n} {comps}" Format="HDF" NumberType="Float" Precision="8">{h5name}:{path}</DataItem>'
            f'</DataItem>')


def write_xdmf(h5path) -> Path:
    h5path = Path(h5path)
    with h5py.File(h5path, "r") as f:
        times = f["snapshots/time"][...]
        n = f["grains/id"].shape[0]
    name = h5path.name
    S = len(times)
    grids = []
    for k, t in enumerate(times):
        geo = _slab(name, "/snapshots/pos", k, n, 3).replace("{S}", str(S))
        vel = _slab(name, "/snapshots/vel", k, n, 3).replace("{S}", str(S))
        grids.append(f"""   <Grid Name="t{k}" GridType="Uniform">
    <Time Value="{t:.9g}"/>
    <Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>
    <Geometry GeometryType="XYZ">{geo}</Geometry>
    <Attribute Name="velocity" AttributeType="Vector" Center="Node">{vel}</Attribute>
    <Attribute Name="radius" AttributeType="Scalar" Center="Node"><DataItem Dimensions="{n}" Format="HDF" NumberType="Float" Precision="8">{name}:/grains/radius</DataItem></Attribute>
    <Attribute Name="id" AttributeType="Scalar" Center="Node"><DataItem Dimensions="{n}" Format="HDF" NumberType="Int" Precision="8">{name}:/grains/id</DataItem></Attribute>
   </Grid>""")
    text = ('<?xml version="1.0" ?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n<Xdmf Version="2.0">\n <Domain>\n'
            '  <Grid Name="snapshots" GridType="Collection" CollectionType="Temporal">\n'
            + "\n".join(grids) + "\n  </Grid>\n </Domain>\n</Xdmf>\n")
    out = h5path.with_suffix(".xdmf")
    out.write_text(text)
    return out
