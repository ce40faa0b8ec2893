"""HDF5 output files and checkpoints (layout: cratersim.io.schema)."""
from __future__ import annotations

import datetime as _dt
import json
import os
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from ..errors import FileFormatError, OutputExistsError
from .schema import ENERGY_COLUMNS, FORMAT, FORMAT_VERSION


def _root_attrs(f, kind: str, deck_text: str):
    f.attrs["format"] = FORMAT
    f.attrs["format_version"] = FORMAT_VERSION
    f.attrs["kind"] = kind
    f.attrs["code_version"] = __version__
    f.attrs["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    f.attrs["deck"] = deck_text


def check_new_output(path: Path, force: bool):
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path} exists: not overwriting it (pass --force to replace it, or -o another name)")
    if not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)


def open_cratersim(path, kinds=None, mode="r"):
    """Open a cratersim HDF5 file, refusing truncated, foreign or future files."""
    path = Path(path)
    if not path.exists():
        raise FileFormatError(f"{path}: no such file")
    try:
        f = h5py.File(path, mode)
    except OSError as exc:
        raise FileFormatError(f"{path}: not a readable HDF5 file (truncated or foreign?): {exc}") from None
    fmt = f.attrs.get("format")
    if isinstance(fmt, bytes):
        fmt = fmt.decode()
    if fmt != FORMAT:
        f.close()
        raise FileFormatError(f"{path}: not a cratersim file (root attribute format = {fmt!r})")
    ver = int(f.attrs.get("format_version", -1))
    if ver != FORMAT_VERSION:
        f.close()
        raise FileFormatError(f"{path}: format version {ver}; this cratersim reads version {FORMAT_VERSION}")
    kind = f.attrs.get("kind")
    if kinds is not None and kind not in kinds:
        f.close()
        raise FileFormatError(f"{path}: a {kind!r} file; expected {' or '.join(kinds)}")
    return f


class Output:
    """The run's output file: snapshots, energy, and stage-specific groups, appended as it runs."""

    def __init__(self, path, kind, deck_text, n, radius, material, material_names, force=False, resume=None):
        self.path = Path(path)
        from ..parallel.comm import is_writer
        writer = is_writer()
        if not writer:
            # MPI ranks other than 0 keep the same file in memory and discard it: the stage
            # code runs unchanged on every rank, only rank 0 touches the disk
            resume = None
            radius = np.zeros(n) if radius is None else radius
            material = np.zeros(n, np.int64) if material is None else material
            material_names = material_names or []
        if resume is None:
            if writer:
                check_new_output(self.path, force)
            tmp = self.path.with_name(self.path.name + ".part")
            f = h5py.File(tmp, "w") if writer else h5py.File(f"rank-memory-{id(self)}.h5", "w", driver="core",
                                                               backing_store=False)
            _root_attrs(f, kind, deck_text)
            g = f.create_group("grains")
            g["id"] = np.arange(n, dtype=np.int64)
            g["radius"] = radius
            g["material"] = material
            g.attrs["material_names"] = np.array(material_names, dtype="S")
            s = f.create_group("snapshots")
            s.create_dataset("time", (0,), maxshape=(None,), dtype="f8")
            s.create_dataset("step", (0,), maxshape=(None,), dtype="i8")
            chunk = (1, n, 3)
            s.create_dataset("pos", (0, n, 3), maxshape=(None, n, 3), dtype="f8", chunks=chunk)
            s.create_dataset("vel", (0, n, 3), maxshape=(None, n, 3), dtype="f8", chunks=chunk)
            e = f.create_group("energy")
            e.create_dataset("time", (0,), maxshape=(None,), dtype="f8")
            for c in ENERGY_COLUMNS:
                e.create_dataset(c, (0,), maxshape=(None,), dtype="f8")
            if writer:
                f.close()
                os.replace(tmp, self.path)
                self.f = h5py.File(self.path, "a")
            else:
                self.f = f
        else:
            self.f = open_cratersim(self.path, mode="a")
            # drop whatever was appended after the checkpoint
            self._truncate("snapshots", int(resume["n_snapshots"]))
            self._truncate("energy", int(resume["n_energy"]))
            for grp, cnt in resume.get("extra_counts", {}).items():
                if grp in self.f:
                    self._truncate(grp, int(cnt))

    def _truncate(self, group, count):
        g = self.f[group]
        for name, ds in g.items():
            if isinstance(ds, h5py.Dataset) and ds.maxshape and ds.maxshape[0] is None:
                ds.resize(count, axis=0)

    def counts(self) -> dict:
        return {"n_snapshots": int(self.f["snapshots/time"].shape[0]),
                "n_energy": int(self.f["energy/time"].shape[0])}

    def snapshot(self, t, step, pos, vel):
        s = self.f["snapshots"]
        k = s["time"].shape[0]
        for name in ("time", "step", "pos", "vel"):
            s[name].resize(k + 1, axis=0)
        s["time"][k] = t
        s["step"][k] = step
        s["pos"][k] = pos
        s["vel"][k] = vel
        self.f.flush()

    def energy(self, row: dict):
        e = self.f["energy"]
        k = e["time"].shape[0]
        e["time"].resize(k + 1, axis=0)
        e["time"][k] = row["t"]
        for c in ENERGY_COLUMNS:
            e[c].resize(k + 1, axis=0)
            e[c][k] = row[c]

    def append_rows(self, group, rows: dict):
        """Append to (creating if needed) resizable datasets group/name."""
        g = self.f.require_group(group)
        for name, val in rows.items():
            val = np.asarray(val)
            if name not in g:
                g.create_dataset(name, (0,) + val.shape, maxshape=(None,) + val.shape, dtype=val.dtype)
            ds = g[name]
            k = ds.shape[0]
            ds.resize(k + 1, axis=0)
            ds[k] = val

    def table(self, group, name, data):
        g = self.f.require_group(group)
        if name in g:
            del g[name]
        g[name] = data

    def attrs(self, group, **kw):
        g = self.f.require_group(group) if group else self.f
        for k, v in kw.items():
            g.attrs[k] = v

    def close(self):
        if self.f:
            self.f.close()
            self.f = None


# ---- checkpoints ------------------------------------------------------------------------

STATE_EXTRA = ("disp2",)


def save_state(g, sim):
    """The full state, in its current order, so that a restart is bitwise exact."""
    s = sim.state
    from ..state import BODY_ARRAYS, GRAIN_ARRAYS
    for k in GRAIN_ARRAYS + STATE_EXTRA + BODY_ARRAYS:
        g[k] = getattr(s, k)
    npair = int(s.nstart[s.n])
    g["nstart"] = s.nstart
    g["nj"] = s.nj[:npair]
    g["hist"] = s.hist[:npair] if s.tangent else s.hist
    # the wall slots: their grains (state indices) and histories
    nw = int(s.wnum[0])
    g["wall_grain"] = s.wgrain[:nw]
    g["wall_hist"] = s.whist[:nw] if s.tangent else s.whist
    g["bstart"] = s.bstart
    ncand = int(s.bstart[s.nb]) if s.nb else 0
    g["bcand"] = s.bcand[:ncand]
    g["bhist"] = s.bhist[:ncand] if s.tangent else s.bhist
    g["fp"] = sim.fp
    g["ip"] = sim.ip
    g.attrs["n"] = s.n
    g.attrs["nb"] = s.nb
    g.attrs["tangent"] = int(s.tangent)
    g.attrs["ncell"] = int(s.cell_start.shape[0] - 1)
    g.attrs["step"] = sim.step
    g.attrs["step0"] = sim.step0
    g.attrs["t0"] = sim.t0
    g.attrs["dt"] = sim.dt
    g.attrs["skin"] = sim.skin_abs
    g.attrs["work_modulus"] = sim.work_modulus
    g.attrs["et_ref"] = np.array(sim.et_ref if sim.et_ref is not None else (0.0, 0.0))
    g.attrs["E_override"] = json.dumps(getattr(sim, "E_override", {}))


@dataclass
class StateData:
    """A /state group as read (read_state): the State, the kernel parameters and the clock as
    saved, for Simulation.from_checkpoint to assemble."""
    state: object  # state.State
    fp: np.ndarray
    ip: np.ndarray
    tangent: bool
    step: int
    step0: int
    t0: float
    dt: float
    skin: float
    work_modulus: float
    et_ref: tuple
    E_override: dict


def read_state(g) -> StateData:
    """The state, kernel parameters and clock of a /state group (save_state's layout)."""
    try:
        return _read_state(g)
    except KeyError as exc:
        raise FileFormatError(f"{g.file.filename}: incomplete state ({exc}); written by another "
                              f"cratersim version or truncated") from None


def _read_state(g) -> StateData:
    from ..kernels import NFP, NIP
    from ..state import BODY_ARRAYS, GRAIN_ARRAYS, State, hist_kind
    E_override = json.loads(g.attrs.get("E_override", "{}"))
    n, nb = int(g.attrs["n"]), int(g.attrs["nb"])
    tangent = bool(g.attrs["tangent"])
    fp = g["fp"][...].copy()
    ip = g["ip"][...].copy()
    if ip.shape[0] < 11:
        # written before the cells' slowest axis was chosen (ip[10], kernels.cell_axes): y, the
        # order its grains and lists are sorted in
        ip = np.concatenate([ip, np.ones(11 - ip.shape[0], np.int64)])
    if ip.shape[0] < 12:
        # written before the adaptive skin (ip[11] steps since the last build, fp[12] the
        # deck's skin): its skin stays as it was
        ip = np.concatenate([ip, np.zeros(12 - ip.shape[0], np.int64)])
        fp = np.concatenate([fp, np.zeros(max(0, 13 - fp.shape[0]))])
    if ip.shape[0] < NIP or fp.shape[0] < NFP:
        # written before the adaptive time step (ip[12], fp[13:19]): zeros, dt stays as it was
        ip = np.concatenate([ip, np.zeros(max(0, NIP - ip.shape[0]), np.int64)])
        fp = np.concatenate([fp, np.zeros(max(0, NFP - fp.shape[0]))])
    npair = int(g["nj"].shape[0])
    ncand = int(g["bcand"].shape[0])
    # rolling resistance: 3 more history columns; JKR adhesion: 1 more (state.hist_width)
    roll, coh = hist_kind(g["hist"].shape[1]) if tangent else (False, False)
    st = State(n, nb, tangent, int(g.attrs["ncell"]), pair_cap=max(16, int(npair * 1.3) + 64),
               cand_cap=max(256, int(ncand * 1.5) + 64), roll=roll, coh=coh)
    for k in GRAIN_ARRAYS + STATE_EXTRA + BODY_ARRAYS:
        getattr(st, k)[...] = g[k][...]
    st.nstart[...] = g["nstart"][...]
    st.nj[:npair] = g["nj"][...]
    if tangent:
        st.hist[:npair] = g["hist"][...]
        st.bhist[:ncand] = g["bhist"][...]
    if "wall_grain" in g:
        wg = g["wall_grain"][...]
        if wg.shape[0] > st.wall_cap:
            st.grow_walls(wg.shape[0])
        st.wnum[0] = wg.shape[0]
        st.wgrain[: wg.shape[0]] = wg
        st.wslot[:] = -1
        st.wslot[wg] = np.arange(wg.shape[0], dtype=np.int32)
        if tangent:
            st.whist[: wg.shape[0]] = g["wall_hist"][...]
    else:
        # a state written before wall slots (dense n x 6 x 3 history): slots for the grains that
        # hold one, and a list build at the next step to complete them
        st.set_wall_history(g["whist"][...])
        ip[8] = 1
    st.bstart[...] = g["bstart"][...]
    st.bcand[:ncand] = g["bcand"][...]
    st.fill_cross_slots()  # the threaded pair pass's, from the saved list (as a rebuild makes them)
    return StateData(st, fp, ip, tangent, int(g.attrs["step"]), int(g.attrs["step0"]), float(g.attrs["t0"]),
                     float(g.attrs["dt"]), float(g.attrs["skin"]), float(g.attrs["work_modulus"]),
                     tuple(float(x) for x in g.attrs["et_ref"]), E_override)


def write_checkpoint(path, sim, progress: dict, deck_text: str, stage: str, extra: dict | None = None):
    """Atomically: write <path>.tmp, then rename over <path>.  extra: stage arrays (/extra)."""
    from ..parallel.comm import is_writer
    if not is_writer():
        return  # under MPI rank 0 writes; the state is the same (replicated) on every rank
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with h5py.File(tmp, "w") as f:
        _root_attrs(f, "checkpoint", deck_text)
        f.attrs["stage"] = stage
        save_state(f.create_group("state"), sim)
        if extra:
            g = f.create_group("extra")
            for k, v in extra.items():
                g[k] = v
        f.attrs["progress"] = json.dumps(progress)
    os.replace(tmp, path)


def read_checkpoint(path):
    f = open_cratersim(path, kinds=("checkpoint",))
    if "state" not in f or "progress" not in f.attrs:
        f.close()
        raise FileFormatError(f"{path}: checkpoint has no state (truncated?)")
    return f
