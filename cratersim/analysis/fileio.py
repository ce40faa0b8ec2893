"""Checked, read-only access to cratersim HDF5 files for the analysis (layout: cratersim.io.schema).

Every failure to read a file as the analysis expects it (missing, not HDF5, a foreign or
newer format, a missing group, dataset or attribute) is raised as
:class:`cratersim.errors.FileFormatError` with the file name and the missing path in the
message, never as an h5py ``KeyError``/``OSError`` traceback.
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path

import numpy as np

from ..errors import FileFormatError
from ..io.schema import FORMAT, FORMAT_VERSION

KINDS = ("bed", "impact", "checkpoint")


def attr_str(value) -> str:
    """An HDF5 string attribute as ``str`` (h5py returns ``str`` or ``bytes`` by storage type)."""
    if isinstance(value, (bytes, np.bytes_)):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray) and value.shape == ():
        return attr_str(value[()])
    return str(value)


def check_root(f, path) -> str:
    """Validate the root attributes of an open file; return its ``kind``."""
    attrs = f.attrs
    if "format" not in attrs:
        raise FileFormatError(f"{path}: not a cratersim file (no root attribute 'format'; "
                              f"expected format = {FORMAT!r})")
    fmt = attr_str(attrs["format"])
    if fmt != FORMAT:
        raise FileFormatError(f"{path}: not a cratersim file (root attribute format = {fmt!r}, "
                              f"expected {FORMAT!r})")
    if "format_version" not in attrs:
        raise FileFormatError(f"{path}: no root attribute 'format_version'")
    try:
        ver = int(np.asarray(attrs["format_version"]).item())
    except (TypeError, ValueError):
        raise FileFormatError(f"{path}: root attribute format_version = "
                              f"{attrs['format_version']!r} is not an integer") from None
    if ver > FORMAT_VERSION:
        raise FileFormatError(f"{path}: format version {ver} is newer than this cratersim reads "
                              f"(version {FORMAT_VERSION}); upgrade cratersim")
    if ver != FORMAT_VERSION:
        raise FileFormatError(f"{path}: unknown format version {ver} (this cratersim reads "
                              f"version {FORMAT_VERSION})")
    kind = attr_str(attrs.get("kind", ""))
    if kind not in KINDS:
        raise FileFormatError(f"{path}: root attribute kind = {kind!r}, expected one of {KINDS}")
    return kind


@contextlib.contextmanager
def open_checked(path, kinds=None):
    """Open ``path`` read-only, check the root attributes, yield ``(h5py.File, kind)``.

    ``kinds``: the accepted kinds (default: any of bed, impact, checkpoint).
    KeyErrors raised inside the ``with`` block (a missing dataset or attribute) become
    FileFormatError naming the file.
    """
    import h5py

    p = Path(os.fspath(path))
    if not p.exists():
        raise FileFormatError(f"{p}: no such file")
    if p.is_dir():
        raise FileFormatError(f"{p}: is a directory, not a cratersim HDF5 file")
    try:
        ok = h5py.is_hdf5(str(p))
    except OSError as exc:
        raise FileFormatError(f"{p}: cannot be read ({exc})") from None
    if not ok:
        raise FileFormatError(f"{p}: not an HDF5 file (a cratersim file is HDF5 with root "
                              f"attribute format = {FORMAT!r})")
    try:
        f = h5py.File(str(p), "r")
    except OSError as exc:
        raise FileFormatError(f"{p}: cannot be opened as HDF5 (truncated or damaged?): {exc}") from None
    try:
        kind = check_root(f, p)
        if kinds is not None and kind not in kinds:
            raise FileFormatError(f"{p}: is a {kind!r} file; expected {' or '.join(map(repr, kinds))}")
        try:
            yield f, kind
        except KeyError as exc:
            raise FileFormatError(f"{p}: missing {exc.args[0] if exc.args else exc} "
                                  f"(see cratersim.io.schema for the layout)") from None
    finally:
        f.close()


def need(f, name, path=None):
    """``f[name]``, or FileFormatError naming the missing group/dataset."""
    if name not in f:
        raise FileFormatError(f"{path or f.filename}: missing /{name.lstrip('/')} "
                              f"(see cratersim.io.schema for the layout)")
    return f[name]


def need_attr(obj, name, path=None):
    """``obj.attrs[name]``, or FileFormatError naming the object and the attribute."""
    if name not in obj.attrs:
        raise FileFormatError(f"{path or obj.file.filename}: {obj.name} has no attribute {name!r} "
                              f"(see cratersim.io.schema for the layout)")
    return obj.attrs[name]


def attr_float(obj, name, path=None, default=None) -> float:
    """A scalar attribute as float (``default`` when absent and a default is given)."""
    if default is not None and name not in obj.attrs:
        return float(default)
    return float(np.asarray(need_attr(obj, name, path), dtype=float).reshape(-1)[0])


def attr_array(obj, name, path=None) -> np.ndarray:
    return np.asarray(need_attr(obj, name, path), dtype=float).reshape(-1)


def impact_params(f, path=None) -> dict:
    """The /impact attributes as plain Python values (SI units)."""
    g = need(f, "impact", path)
    out = {
        "velocity": attr_float(g, "velocity", path),
        "angle": attr_float(g, "angle", path, default=0.0),
        "radius": attr_float(g, "radius", path),
        "mass": attr_float(g, "mass", path),
        "density": attr_float(g, "density", path, default=float("nan")),
        "g": attr_float(g, "g", path),
        "surface_height": attr_float(g, "surface_height", path),
        "impact_point": [float(v) for v in attr_array(g, "impact_point", path)[:2]],
        "bulk_density": attr_float(g, "bulk_density", path),
        "grain_radius": attr_float(g, "grain_radius", path),
        "t_contact": attr_float(g, "t_contact", path, default=float("nan")),
    }
    out["material"] = attr_str(g.attrs["material"]) if "material" in g.attrs else ""
    out["bed_file"] = attr_str(g.attrs["bed_file"]) if "bed_file" in g.attrs else ""
    return out


def deck_box_size(f):
    """``box.size`` (Lx, Ly, Lz) from the root attribute ``deck`` (TOML), or None."""
    import tomllib

    if "deck" not in f.attrs:
        return None
    try:
        deck = tomllib.loads(attr_str(f.attrs["deck"]))
        size = [float(v) for v in deck["box"]["size"]]
    except (tomllib.TOMLDecodeError, KeyError, TypeError, ValueError):
        return None
    return size if len(size) == 3 and all(v > 0 for v in size) else None


def box_xy_of(f, pos0=None, radius=None) -> tuple[float, float, float, float]:
    """Footprint (x0, x1, y0, y1) of the bed: [0, Lx] x [0, Ly] from the deck's box.size (the
    box has its corner at the origin), else the extent of the grains of the first snapshot.
    (/bed attr region is the central volume where the bed was measured, not the footprint.)"""
    size = deck_box_size(f)
    if size is not None:
        return 0.0, size[0], 0.0, size[1]
    if pos0 is None:
        pos0 = np.asarray(f["snapshots/pos"][0])
        radius = np.asarray(f["grains/radius"])
    ok = np.all(np.isfinite(pos0), axis=1)
    r = np.zeros(len(pos0)) if radius is None else np.asarray(radius)
    x, y, rr = pos0[ok, 0], pos0[ok, 1], r[ok]
    return (float(np.min(x - rr)), float(np.max(x + rr)), float(np.min(y - rr)), float(np.max(y + rr)))
