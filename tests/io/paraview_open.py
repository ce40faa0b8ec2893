"""pvbatch script: open an XDMF sidecar as ParaView does and print, as one JSON line, what each
XDMF reader shows at its first and last time, or at every time with --all (per block: points,
point arrays, the mean of the point coordinates).

    xvfb-run -a pvbatch tests/io/paraview_open.py run.xdmf [--all]

Run by tests/io/test_xdmf_paraview.py (slow); it needs ParaView's Python (paraview.simple).
"""
import json
import os
import sys

import paraview.simple as pvs
from paraview import vtk


def _one(ds):
    """(points, sorted point-array names, mean of the finite point coordinates) of a dataset."""
    pd = ds.GetPointData()
    n = ds.GetNumberOfPoints()
    pts = [ds.GetPoint(i) for i in range(n)]
    pts = [q for q in pts if all(v == v for v in q)]  # grains that left the box are nan
    mean = [sum(q[c] for q in pts) / len(pts) for c in range(3)] if pts else None
    return n, sorted(pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays())), mean


def _blocks(obj):
    """{block name: _one(block)} of a dataset or a composite dataset."""
    out = {}
    if not obj.IsA("vtkCompositeDataSet"):
        out["(dataset)"] = _one(obj)
        return out
    it = obj.NewIterator()
    it.InitTraversal()
    k = 0
    while not it.IsDoneWithTraversal():
        ds = it.GetCurrentDataObject()
        md = it.GetCurrentMetaData()
        name = md.Get(vtk.vtkCompositeDataSet.NAME()) if md is not None and md.Has(vtk.vtkCompositeDataSet.NAME()) \
            else f"block{k}"
        out[name] = _one(ds)
        k += 1
        it.GoToNextItem()
    return out


def _open(kind, path):
    make = getattr(pvs, kind)
    for prop in ("FileNames", "FileName"):
        try:
            return make(**{prop: [path]})
        except (AttributeError, TypeError, ValueError):
            continue
    return make(FileName=path)


def main(path, every=False):
    path = os.path.abspath(path)  # as ParaView's file dialog gives it (Xdmf3 mis-joins a bare name)
    report = {"version": pvs.GetParaViewVersion().GetVersion() if hasattr(pvs.GetParaViewVersion(), "GetVersion")
              else str(pvs.GetParaViewVersion())}
    for kind in ("XDMFReader", "Xdmf3ReaderS"):
        try:
            r = _open(kind, path)
        except Exception as exc:  # noqa: BLE001 - reported, the test decides
            report[kind] = {"error": f"{type(exc).__name__}: {exc}"}
            continue
        times = list(r.TimestepValues) if r.TimestepValues else []
        res = {"times": times, "at": {}}
        for t in (times if every else (times[0], times[-1])) if times else ():
            r.UpdatePipeline(t)
            res["at"][repr(t)] = _blocks(r.GetClientSideObject().GetOutputDataObject(0))
        report[kind] = res
        pvs.Delete(r)
    print("PARAVIEW_REPORT " + json.dumps(report))


if __name__ == "__main__":
    main(sys.argv[1], "--all" in sys.argv[2:])
