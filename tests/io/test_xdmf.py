"""The XDMF sidecar: every dataset it names exists with its stated shape and holds that snapshot."""
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from cratersim.analysis import report, synthetic
from cratersim.io.xdmf import write_xdmf


def _run(tmp_path, duplicate_last=True):
    p = tmp_path / "run.h5"
    synthetic.write_synthetic_impact(p, n_side=8, nz=4, crater_radius=4.0, n_snapshots=5)
    if duplicate_last:  # as a run's end writes its last snapshot again
        with h5py.File(p, "a") as f:
            s = f["snapshots"]
            for name in ("time", "step", "pos", "vel"):
                d = s[name][...]
                del s[name]
                s.create_dataset(name, data=np.concatenate([d, d[-1:]]))
    return p


def _items(xdmf):
    """(grid, collection name, time, DataItem element) of every DataItem."""
    root = ET.parse(xdmf).getroot()
    out = []
    for coll in root.iter("Grid"):
        if coll.get("GridType") != "Collection":
            continue
        assert coll.get("CollectionType") == "Temporal"
        for g in coll.findall("Grid"):
            t = float(g.find("Time").get("Value"))
            for it in g.iter("DataItem"):
                out.append((g, coll.get("Name"), t, it))
    return out


def test_every_dataset_exists_with_its_shape_and_snapshot(tmp_path):
    p = _run(tmp_path)
    x = write_xdmf(p)
    items = _items(x)
    assert items
    with h5py.File(p, "r") as f:
        times = f["snapshots/time"][...]
        n = f["grains/id"].shape[0]
        for g, coll, t, it in items:
            dims = tuple(int(v) for v in it.get("Dimensions").split())
            assert it.get("ItemType") in (None, "Uniform"), "no hyperslabs"
            if it.get("Format") == "HDF":
                fname, path = it.text.strip().split(":", 1)
                assert fname == p.name
                assert path in f, path
                assert f[path].shape == dims, (path, f[path].shape, dims)
                if path.startswith("/xdmf/"):
                    k = int(path.split("/")[2])
                    assert times[k] == t
                    name = path.split("/")[3]
                    assert np.array_equal(f[path][...], f[f"snapshots/{name}"][k], equal_nan=True)
            else:
                vals = it.text.split()
                assert len(vals) == int(np.prod(dims))
        grain_times = [t for g, c, t, it in items if c == "grains" and it.text.strip().endswith("/pos")]
        proj_times = sorted({t for g, c, t, it in items if c == "projectile"})
    # one grid per distinct snapshot time, in order, the repeated last one once
    assert grain_times == sorted(set(times.tolist())) and len(grain_times) == len(times) - 1
    assert proj_times == grain_times
    grids = {g.get("Name"): g for g, *_ in items}
    for name, g in grids.items():
        npts = int(g.find("Topology").get("NumberOfElements"))
        assert npts == (n if name.startswith("grains") else 1)
        attrs = {a.get("Name") for a in g.findall("Attribute")}
        assert attrs == ({"velocity", "radius", "id"} if name.startswith("grains") else {"velocity", "radius"})


def test_projectile_position_is_its_track_at_each_snapshot(tmp_path):
    p = _run(tmp_path, duplicate_last=False)
    x = write_xdmf(p)
    with h5py.File(p, "r") as f:
        tp, pp = f["projectile/time"][...], f["projectile/pos"][...]
        a = float(f["impact"].attrs["radius"])
    root = ET.parse(x).getroot()
    proj = [g for c in root.iter("Grid") if c.get("Name") == "projectile" for g in c.findall("Grid")]
    assert proj
    for g in proj:
        t = float(g.find("Time").get("Value"))
        xyz = [float(v) for v in g.find("Geometry/DataItem").text.split()]
        assert xyz == pytest.approx([np.interp(t, tp, pp[:, c]) for c in range(3)], rel=1e-12, abs=1e-15)
        r = [a_.find("DataItem").text for a_ in g.findall("Attribute") if a_.get("Name") == "radius"]
        assert float(r[0]) == a


def test_views_follow_the_file_and_leave_the_analysis_unchanged(tmp_path):
    p = _run(tmp_path)
    before = report.analyse_run(p)
    write_xdmf(p)
    write_xdmf(p)  # again: the views are remade, not duplicated
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    q = moved / "renamed.h5"
    shutil.move(p, q)
    with h5py.File(q, "r") as f:
        assert sorted(f["xdmf"], key=int) == [str(k) for k in range(f["snapshots/time"].shape[0] - 1)]
        for k in f["xdmf"]:
            assert f[f"xdmf/{k}/pos"].is_virtual
            assert np.array_equal(f[f"xdmf/{k}/pos"][...], f["snapshots/pos"][int(k)], equal_nan=True)
    after = report.analyse_run(q)
    assert after["transient_radius"] == before["transient_radius"]
    assert after["max_depth"] == before["max_depth"]


def test_command_line_refuses_a_foreign_file(tmp_path):
    bad = tmp_path / "x.h5"
    with h5py.File(bad, "w") as f:
        f["a"] = 1
    r = subprocess.run([sys.executable, "-m", "cratersim.io.xdmf", str(bad)], capture_output=True, text=True)
    assert r.returncode == 2 and "not a cratersim file" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not bad.with_suffix(".xdmf").exists()
