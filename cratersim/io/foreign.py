"""Particles of other codes: LAMMPS / LIGGGHTS data and dump files and delimited text, read
into one form (Grains) and written from a cratersim bed or run (lammps-data, text).

Every refusal is a FileFormatError "FILE:LINE: reason" (exit status 2).  Lengths are SI (m),
or multiplied by `scale` on reading; speeds are scaled alike, spins are not.

lammps-data: the header's "N atoms", "xlo xhi", "ylo yhi", "zlo zhi"; "Atoms" in atom_style
sphere (LAMMPS) or granular (LIGGGHTS): id type diameter density x y z [ix iy iz]; an optional
"Velocities" section: id vx vy vz wx wy wz.  Other sections are skipped.
lammps-dump / liggghts-dump (read alike): the last frame of a `dump custom` file, ITEM: TIMESTEP,
NUMBER OF ATOMS, BOX BOUNDS, ATOMS with named columns.
text: one grain a line, fields split at spaces, tabs, commas or semicolons, "#" lines skipped;
the columns named by a header line or by `columns`.
Column names (case-insensitive): id, type, x y z (or xs ys zs, scaled by the box; xu yu zu),
radius (r) or diameter (d), vx vy vz, omegax omegay omegaz (wx wy wz), density; others are ignored.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FileFormatError

FORMATS = ("lammps-data", "lammps-dump", "liggghts-dump", "text")
EXPORT_FORMATS = ("lammps-data", "text")

_ALIASES = {"r": "radius", "rad": "radius", "d": "diameter", "diam": "diameter", "xu": "x", "yu": "y",
            "zu": "z", "wx": "omegax", "wy": "omegay", "wz": "omegaz", "rho": "density"}
_KNOWN = {"id", "type", "x", "y", "z", "xs", "ys", "zs", "radius", "diameter", "vx", "vy", "vz",
          "omegax", "omegay", "omegaz", "density"}
_DATA_SECTIONS = ("Atoms", "Velocities", "Masses", "Ellipsoids", "Lines", "Triangles", "Bodies", "Bonds",
                  "Angles", "Dihedrals", "Impropers", "Pair Coeffs", "PairIJ Coeffs", "Bond Coeffs",
                  "Angle Coeffs", "Dihedral Coeffs", "Improper Coeffs")


@dataclass
class Grains:
    """Grains as a file gives them, sorted by id; line: the file line (1-based) of each."""
    path: str
    fmt: str
    ids: np.ndarray
    types: np.ndarray
    radius: np.ndarray
    pos: np.ndarray
    vel: np.ndarray | None
    omg: np.ndarray | None
    density: np.ndarray | None
    line: np.ndarray
    box: np.ndarray | None  # (3, 2): lo, hi per axis

    def at(self, i: int) -> str:
        return f"{self.path}:{int(self.line[i])}"


def _fail(path, line, reason):
    return FileFormatError(f"{path}:{line}: {reason}")


def _lines(path: Path) -> list[str]:
    if not path.is_file():
        raise FileFormatError(f"{path}: no such file")
    raw = path.read_bytes()
    if b"\0" in raw[:65536]:
        raise FileFormatError(f"{path}:1: a binary file (a LAMMPS/LIGGGHTS restart file?): write it as a data "
                              f"file (write_data) or a dump (write_dump ... custom) and import that")
    return raw.decode("utf-8", errors="replace").splitlines()


def guess_format(lines) -> str:
    """dump: the first line is an ITEM; data: a header line "N atoms" before the first section;
    anything else is read as text."""
    head = [ln.split("#", 1)[0].strip() for ln in lines[:64]]
    if head and head[0].startswith("ITEM:"):
        return "lammps-dump"
    for ln in head[1:]:
        if re.fullmatch(r"\d+\s+atoms", ln):
            return "lammps-data"
        if ln in _DATA_SECTIONS:
            break
    return "text"


def read(path, fmt: str | None = None, columns: str | None = None, skip: int = 0, scale: float = 1.0) -> Grains:
    """The grains of a foreign file (fmt None: guessed), lengths and speeds multiplied by scale."""
    path = Path(path)
    if fmt is not None and fmt not in FORMATS:
        raise FileFormatError(f"--format {fmt!r}: allowed are {', '.join(FORMATS)}")
    if not (scale > 0 and math.isfinite(scale)):
        raise FileFormatError(f"--scale {scale:g}: must be a finite number > 0 (e.g. 1e-3 for mm)")
    if skip < 0:
        raise FileFormatError(f"--skip {skip}: must be >= 0")
    lines = _lines(path)
    fmt = fmt or guess_format(lines)
    for opt, given in (("--columns", columns is not None), ("--skip", skip != 0)):
        if given and fmt != "text":
            raise FileFormatError(f"{opt} applies to --format text only ({path} is read as {fmt})")
    if fmt == "lammps-data":
        cols, rows, box, head = _read_data(path, lines)
    elif fmt in ("lammps-dump", "liggghts-dump"):
        cols, rows, box, head = _read_dump(path, lines)
    else:
        cols, rows, box, head = _read_text(path, lines, columns, skip)
    return _grains(path, fmt, cols, rows, box, head, scale)


def _split_ws(ln):
    return ln.split("#", 1)[0].split()


def _numbers(path, lines, idx, names, split=_split_ws, counts=None, use=None):
    """Rows idx (0-based) of lines as floats: the columns use (indices into names; default all),
    each row holding one of counts fields (default len(names))."""
    use = list(range(len(names))) if use is None else use
    counts = counts or (len(names),)
    out = np.empty((len(idx), len(use)))
    for k, i in enumerate(idx):
        f = split(lines[i])
        if len(f) not in counts:
            want = " or ".join(str(c) for c in counts)
            raise _fail(path, i + 1, f"{len(f)} fields, expected {want} ({' '.join(names)})")
        try:
            out[k] = [float(f[c]) for c in use]
        except ValueError:
            for c in use:
                try:
                    float(f[c])
                except ValueError:
                    raise _fail(path, i + 1, f"{names[c]} = {f[c]!r} is not a number") from None
    return out


def _named(path, lines, idx, names, split=_split_ws):
    """{name: column} of the known columns of rows idx (the others are not read)."""
    use = [k for k, c in enumerate(names) if c in _KNOWN]
    a = _numbers(path, lines, idx, names, split=split, use=use)
    return {names[k]: a[:, j] for j, k in enumerate(use)}


def _read_data(path, lines):
    n = None
    box = np.full((3, 2), np.nan)
    sections = []  # (name, style, header line index)
    for i, raw in enumerate(lines[1:], 1):
        ln = raw.split("#", 1)[0].strip()
        if not ln:
            continue
        if ln in _DATA_SECTIONS or ln.endswith(" Coeffs"):
            style = raw.split("#", 1)[1].strip() if "#" in raw else ""
            sections.append((ln, style, i))
            continue
        if sections:
            continue
        f = ln.split()
        try:
            if f[1:] == ["atoms"]:
                n = int(f[0])
            elif len(f) == 4 and f[2][1:] == "lo" and f[3][1:] == "hi" and f[2][0] in "xyz":
                box["xyz".index(f[2][0])] = float(f[0]), float(f[1])
            elif f[3:] == ["xy", "xz", "yz"]:
                raise _fail(path, i + 1, "a triclinic box (xy xz yz): cratersim's box is orthogonal")
        except ValueError:
            raise _fail(path, i + 1, f"unreadable header line {ln!r}") from None
    if n is None:
        raise _fail(path, 2, 'no "N atoms" line in the header (not a LAMMPS data file?)')
    body = {}
    for k in range(len(sections)):
        name, style, i0 = sections[k]
        i1 = sections[k + 1][2] if k + 1 < len(sections) else len(lines)
        idx = [i for i in range(i0 + 1, i1) if lines[i].split("#", 1)[0].strip()]
        body[name] = (style, i0, idx)
    if "Atoms" not in body:
        raise _fail(path, len(lines), "no Atoms section")
    style, i0, idx = body["Atoms"]
    if style and style.split()[0] not in ("sphere", "granular"):
        raise _fail(path, i0 + 1, f"Atoms # {style}: only atom_style sphere or granular is read "
                                  f"(id type diameter density x y z)")
    if len(idx) != n:
        raise _fail(path, i0 + 1, f"the Atoms section holds {len(idx)} lines, the header says {n} atoms")
    names = ["id", "type", "diameter", "density", "x", "y", "z"]
    a = _numbers(path, lines, idx, names, counts=(7, 10))
    cols = {c: a[:, k] for k, c in enumerate(names)}
    rows = np.array(idx) + 1
    if "Velocities" in body:
        _, j0, vidx = body["Velocities"]
        vn = ["id", "vx", "vy", "vz", "omegax", "omegay", "omegaz"]
        v = _numbers(path, lines, vidx, vn)
        _check_ids(path, "id", v[:, 0], np.array(vidx) + 1)
        order = {int(x): k for k, x in enumerate(v[:, 0])}
        where = np.empty(n, np.int64)
        for k, x in enumerate(cols["id"]):
            j = order.get(int(x)) if float(x).is_integer() else None
            if j is None:
                raise _fail(path, rows[k], f"atom id {x:g} has no line in the Velocities section (line {j0 + 1})")
            where[k] = j
        if len(vidx) != n:
            extra = sorted(set(range(len(vidx))) - set(where.tolist()))[0]
            raise _fail(path, vidx[extra] + 1, f"velocity of atom id {v[extra, 0]:g}, which the Atoms section "
                                               f"does not have")
        for k, c in enumerate(vn[1:], 1):
            cols[c] = v[where, k]
    return cols, rows, (None if np.isnan(box).any() else box), i0 + 1


def _read_dump(path, lines):
    starts = [i for i, ln in enumerate(lines) if ln.startswith("ITEM: TIMESTEP")]
    if not starts:
        raise _fail(path, 1, "no ITEM: TIMESTEP line (not a LAMMPS/LIGGGHTS dump?)")
    i = starts[-1]  # the last frame
    n = box = None
    while i < len(lines):
        ln = lines[i]
        if ln.startswith("ITEM: NUMBER OF ATOMS"):
            try:
                n = int(lines[i + 1].split()[0])
            except (IndexError, ValueError):
                raise _fail(path, i + 2, "expected the number of atoms") from None
            i += 2
        elif ln.startswith("ITEM: BOX BOUNDS"):
            if {"xy", "xz", "yz"} & set(ln.split()):
                raise _fail(path, i + 1, "a triclinic box (xy xz yz): cratersim's box is orthogonal")
            b = _numbers(path, lines, [i + 1, i + 2, i + 3], ["lo", "hi"], counts=(2, 3)) \
                if i + 3 < len(lines) else None
            if b is None:
                raise _fail(path, len(lines), "the box bounds end early")
            box = b
            i += 4
        elif ln.startswith("ITEM: ATOMS"):
            if n is None:
                raise _fail(path, i + 1, "ITEM: ATOMS before ITEM: NUMBER OF ATOMS")
            names = [_ALIASES.get(c.lower(), c.lower()) for c in ln.split()[2:]]
            idx = list(range(i + 1, min(i + 1 + n, len(lines))))
            if len(idx) < n or any(lines[j].startswith("ITEM:") for j in idx):
                got = next((k for k, j in enumerate(idx) if lines[j].startswith("ITEM:")), len(idx))
                raise _fail(path, i + 1 + got, f"the last frame ends after {got} of its {n} atoms")
            return _named(path, lines, idx, names), np.array(idx) + 1, box, i + 1
        else:
            i += 1
    raise _fail(path, len(lines), "the last frame has no ITEM: ATOMS section")


def _split_text(ln):
    return [x for x in re.split(r"[,;\s]+", ln.strip()) if x]


def _read_text(path, lines, columns, skip):
    idx = [i for i in range(skip, len(lines)) if lines[i].strip() and not lines[i].lstrip().startswith("#")]
    if columns is not None:
        names = [_ALIASES.get(c.strip().lower(), c.strip().lower()) for c in columns.split(",")]
        head_line = max(1, skip)
    else:
        if not idx:
            raise _fail(path, max(1, len(lines)), "no header line and no grains")
        head = _split_text(lines[idx[0]])
        try:
            [float(x) for x in head]
            numeric = True
        except ValueError:
            numeric = False
        if numeric:
            raise _fail(path, idx[0] + 1, "no header line naming the columns: pass --columns, e.g. "
                                          "--columns radius,x,y,z")
        names = [_ALIASES.get(c.lower(), c.lower()) for c in head]
        head_line = idx.pop(0) + 1
        if not _KNOWN & set(names):
            raise _fail(path, head_line, f"the header {' '.join(head)!r} names no known column (id, type, "
                                         f"radius or diameter, x, y, z, vx ...): pass --columns, or --skip it")
    if not idx:
        raise _fail(path, max(1, len(lines)), "no grains")
    box = None
    for i in range(skip, idx[0]):  # a "# box: xlo xhi ylo yhi zlo zhi" comment (export writes one)
        m = re.match(r"\s*#\s*box:((?:\s+\S+){6})", lines[i])
        if m:
            try:
                box = np.array([float(x) for x in m.group(1).split()]).reshape(3, 2)
            except ValueError:
                raise _fail(path, i + 1, "a box comment needs six numbers: xlo xhi ylo yhi zlo zhi") from None
    return _named(path, lines, idx, names, split=_split_text), np.array(idx) + 1, box, head_line


def _check_ids(path, name, x, rows):
    bad = np.flatnonzero(x != np.round(x))
    if bad.size:
        raise _fail(path, rows[bad[0]], f"{name} = {x[bad[0]]:g} is not an integer")
    order = np.argsort(x, kind="stable")
    dup = np.flatnonzero(x[order][1:] == x[order][:-1])
    if dup.size:
        a, b = sorted((rows[order[dup[0]]], rows[order[dup[0] + 1]]))
        raise _fail(path, b, f"duplicate {name} {x[order[dup[0]]]:g} (also on line {a})")
    return order


def _grains(path, fmt, cols, rows, box, head, scale) -> Grains:
    """head: the line naming the columns (for a missing one)."""
    n = len(rows)

    def need(*names):
        for c in names:
            if c not in cols:
                raise _fail(path, head, f"no column {c} (the columns read: {' '.join(cols) or 'none'})")

    for c, v in cols.items():  # NaN or inf anywhere: name the first
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size and c in _KNOWN:
            raise _fail(path, rows[bad[0]], f"{c} = {v[bad[0]]}: not a finite number")
    if "radius" not in cols and "diameter" not in cols:
        need("radius")
    rad = cols["radius"] if "radius" in cols else 0.5 * cols["diameter"]
    bad = np.flatnonzero(rad <= 0)
    if bad.size:
        raise _fail(path, rows[bad[0]], f"radius {rad[bad[0]]:g}: must be > 0")
    if all(c in cols for c in ("xs", "ys", "zs")) and not all(c in cols for c in "xyz"):
        if box is None:
            raise _fail(path, rows[0], "scaled coordinates xs ys zs without a box")
        for a, c in enumerate("xyz"):
            cols[c] = box[a, 0] + cols[c + "s"] * (box[a, 1] - box[a, 0])
    need("x", "y", "z")
    pos = np.stack([cols[c] for c in "xyz"], axis=1)
    ids = cols.get("id", np.arange(1, n + 1, dtype=np.float64))
    order = _check_ids(path, "id", ids, rows)
    types = cols.get("type", np.ones(n))
    bad = np.flatnonzero(types != np.round(types))
    if bad.size:
        raise _fail(path, rows[bad[0]], f"type = {types[bad[0]]:g} is not an integer")
    vecs = {}
    for key, names in (("vel", ("vx", "vy", "vz")), ("omg", ("omegax", "omegay", "omegaz"))):
        have = [c in cols for c in names]
        if any(have) and not all(have):
            need(*names)
        vecs[key] = np.stack([cols[c] for c in names], axis=1)[order] if all(have) else None
    if vecs["vel"] is not None:
        vecs["vel"] = vecs["vel"] * scale
    return Grains(path=str(path), fmt=fmt, ids=ids[order].astype(np.int64), types=types[order].astype(np.int64),
                  radius=rad[order] * scale, pos=pos[order] * scale, vel=vecs["vel"], omg=vecs["omg"],
                  density=cols["density"][order] if "density" in cols else None, line=rows[order],
                  box=None if box is None else box * scale)


# ---- writing -------------------------------------------------------------------------------

def write_lammps_data(path, title, ids, types, radius, density, pos, vel, omg, box, type_names):
    """A LAMMPS / LIGGGHTS data file, atom_style sphere (granular): read_data reads it; floats
    written with 17 significant digits, so that reading it back gives the same doubles."""
    ntype = len(type_names)
    out = [f"{title}", "", f"{len(ids)} atoms", f"{ntype} atom types", ""]
    out += [f"{lo!r} {hi!r} {c}lo {c}hi" for (lo, hi), c in zip(box.tolist(), "xyz")]
    out += ["", "# types: " + ", ".join(f"{k + 1} = {nm}" for k, nm in enumerate(type_names)), "",
            "Atoms # sphere", ""]
    out += [f"{i} {t} {2.0 * r!r} {d!r} {x!r} {y!r} {z!r}"
            for i, t, r, d, (x, y, z) in zip(ids.tolist(), types.tolist(), radius.tolist(), density.tolist(),
                                             pos.tolist())]
    out += ["", "Velocities", ""]
    out += [f"{i} {a!r} {b!r} {c!r} {p!r} {q!r} {s!r}"
            for i, (a, b, c), (p, q, s) in zip(ids.tolist(), vel.tolist(), omg.tolist())]
    _write(path, out)


def write_text(path, title, ids, types, radius, density, pos, vel, omg, box, type_names):
    """One grain a line with a header: what `cratersim import --format text` reads."""
    out = [f"# {title}",
           "# box: " + " ".join(repr(x) for x in box.ravel().tolist()) + " (m; lo hi per axis)",
           "# types: " + ", ".join(f"{k + 1} = {nm}" for k, nm in enumerate(type_names)),
           "id type radius density x y z vx vy vz omegax omegay omegaz"]
    out += [" ".join(repr(v) for v in (i, t, r, d, *p, *v_, *w))
            for i, t, r, d, p, v_, w in zip(ids.tolist(), types.tolist(), radius.tolist(), density.tolist(),
                                            pos.tolist(), vel.tolist(), omg.tolist())]
    _write(path, out)


def _write(path, lines):
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, path)


def export(src, dst, fmt: str, time: float | None = None, force: bool = False) -> dict:
    """Write the grains of a bed or run file (its final state, or the snapshot nearest time)
    as a LAMMPS data file or text.  Types are material index + 1, ids cratersim id + 1."""
    import tomllib
    from .files import check_new_output, open_cratersim
    if fmt not in EXPORT_FORMATS:
        raise FileFormatError(f"--format {fmt!r}: export writes {' or '.join(EXPORT_FORMATS)}")
    check_new_output(dst, force)
    with open_cratersim(src, kinds=("bed", "impact")) as f:
        deck = tomllib.loads(f.attrs["deck"])
        names = [x.decode() if isinstance(x, bytes) else str(x) for x in f["grains"].attrs["material_names"]]
        rad = f["grains/radius"][...]
        mat = f["grains/material"][...]
        n = rad.shape[0]
        if time is None and "state" in f and f.attrs.get("complete", False):
            st = f["state"]
            pid = st["pid"][...]
            pos, vel, omg = (np.empty((n, 3)) for _ in range(3))
            pos[pid], vel[pid], omg[pid] = st["pos"][...], st["vel"][...], st["omg"][...]
            t = float(f.attrs.get("final_time", np.nan))
            what = "final state"
        else:
            times = f["snapshots/time"][...]
            if times.size == 0:
                raise FileFormatError(f"{src}: no snapshots and no final state to export")
            if time is None:
                k = times.size - 1
            else:
                half = 0.5 * float(np.min(np.diff(times))) if times.size > 1 else 0.0
                if not (times[0] - half - 1e-12 <= time <= times[-1] + half + 1e-12):
                    raise FileFormatError(f"--time {time:g}: {src} holds snapshots from {times[0]:g} to "
                                          f"{times[-1]:g} s")
                k = int(np.argmin(np.abs(times - time)))
            pos = f["snapshots/pos"][k]
            vel = f["snapshots/vel"][k]
            omg = np.zeros((n, 3))  # snapshots hold no spins
            t = float(times[k])
            what = f"snapshot {k}"
    rho = np.array([deck["materials"][nm]["density"] for nm in names])[mat]
    L = np.array(deck["box"]["size"], dtype=np.float64)
    # the deck's box, widened where centres left it (ejecta): read_data needs every centre inside
    lo, hi = np.zeros(3), L.copy()
    if n:
        rmax = float(rad.max())
        lo = np.where(pos.min(axis=0) < 0.0, pos.min(axis=0) - rmax, lo)
        hi = np.where(pos.max(axis=0) >= L, pos.max(axis=0) + rmax, hi)
    box = np.stack([lo, hi], axis=1)
    title = f"cratersim {what} of {Path(src).name} at t = {t:.9g} s (SI units)"
    w = write_lammps_data if fmt == "lammps-data" else write_text
    w(dst, title, np.arange(1, n + 1), mat.astype(np.int64) + 1, rad, rho, pos, vel, omg, box, names)
    return dict(n=n, time=t, what=what, box=box)
