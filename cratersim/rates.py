"""Particle-step rates that runs on this machine recorded, for `cratersim check`'s predictions.

Every deposit or impact that finishes appends one entry to a small JSON file (Runner.__exit__,
stages/common.py):

    $CRATERSIM_RATES, else $XDG_CACHE_HOME/cratersim/rates.json, else ~/.cache/cratersim/rates.json

    {"version": 1, "runs": [{"rate": 1.1e7, "kernel_rate": 1.2e7, "grains": 25000, "steps": 9000,
      "wall_s": 20.4, "threads": 2, "ranks": 1, "friction": true, "stage": "impact",
      "host": "box", "date": "2026-12-22T03:10:00+00:00", "version": "0.1.0"}, ...]}

rate: particle-steps per second of wall time over the run's loop (kernels, outputs, energy
budget, checkpoints), from the end of its first advance (which holds the priming and any
compilation) to its end; kernel_rate: the same steps over the kernels' time alone.  Only runs
with at least MIN_WALL_S of such time are recorded; a new entry replaces those of the same
host, stage, friction, threads and ranks within a factor NEAR in grains; the newest KEEP are
kept.  Nothing here may stop a run: a file that cannot be read or written costs a warning,
never the run's result.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import os
import socket
from pathlib import Path

ENV = "CRATERSIM_RATES"
KEEP = 64
MIN_WALL_S = 2.0
#: grain counts within this factor of each other are as near to a deck's (pick)
NEAR = 1.25
VERSION = 1


def rates_path() -> Path:
    p = os.environ.get(ENV)
    if p:
        return Path(p)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cratersim" / "rates.json"


def host() -> str:
    return socket.gethostname()


def load(path: Path | None = None) -> tuple[list[dict], str | None]:
    """(entries, problem): the file's well-formed entries, and why the file was not usable (None
    when it was, or does not exist)."""
    path = path or rates_path()
    try:
        text = path.read_text()
    except FileNotFoundError:
        return [], None
    except (OSError, UnicodeDecodeError) as exc:
        return [], f"{path}: unreadable ({exc})"
    try:
        data = json.loads(text)
    except ValueError as exc:
        return [], f"{path}: not valid JSON ({exc})"
    runs = data.get("runs") if isinstance(data, dict) else None
    if not isinstance(runs, list):
        return [], f"{path}: no \"runs\" list (not a cratersim rates file)"
    good = [r for r in runs if _valid(r)]
    problem = None
    if len(good) < len(runs):
        problem = f"{path}: {len(runs) - len(good)} malformed entr{'y' if len(runs) - len(good) == 1 else 'ies'} ignored"
    return good, problem


def _valid(r) -> bool:
    if not isinstance(r, dict):
        return False
    try:
        ok = (float(r["rate"]) > 0 and math.isfinite(float(r["rate"])) and int(r["grains"]) > 0
              and int(r["threads"]) > 0 and isinstance(r["friction"], bool)
              and r["stage"] in ("deposit", "impact") and isinstance(r["host"], str)
              and isinstance(r["date"], str))
    except (KeyError, TypeError, ValueError):
        return False
    return ok


def _supersedes(new: dict, old: dict) -> bool:
    """new stands for old: the same host, stage, friction, threads and ranks, and grain counts
    within a factor NEAR (so that many small runs, e.g. `cratersim verify`'s, do not push a
    large one out of the file)."""
    if any(new.get(k) != old.get(k) for k in ("host", "stage", "friction", "threads")):
        return False
    if int(new.get("ranks", 1)) != int(old.get("ranks", 1)):
        return False
    return abs(math.log(int(new["grains"]) / int(old["grains"]))) < math.log(NEAR)


def record(entry: dict, path: Path | None = None) -> Path:
    """Append entry, dropping the runs it supersedes and keeping the newest KEEP; a damaged
    file is replaced.  Raises OSError."""
    path = path or rates_path()
    runs, _ = load(path)
    runs = ([r for r in runs if not _supersedes(entry, r)] + [entry])[-KEEP:]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps({"version": VERSION, "runs": runs}, indent=1) + "\n")
    os.replace(tmp, path)  # whole or not at all: a reader never sees half a file
    return path


def pick(entries: list[dict], stage: str, friction: bool, threads: int, grains: int,
         min_grains: int, this_host: str | None = None) -> dict | None:
    """The recorded run that stands for a run of `grains` grains: same host, stage, friction
    on/off, thread count, one process (ranks 1), at least min_grains grains; of those the one
    nearest in grain count (by ratio, in steps of a factor NEAR), the newest of equals."""
    this_host = this_host or host()
    ok = [r for r in entries if r["host"] == this_host and r["stage"] == stage and r["friction"] == friction
          and int(r["threads"]) == threads and int(r.get("ranks", 1)) == 1 and int(r["grains"]) >= min_grains]
    if not ok:
        return None
    return min(ok, key=lambda r: (math.floor(abs(math.log(int(r["grains"]) / grains)) / math.log(NEAR)),
                                  _neg_date(r["date"])))


def _neg_date(s: str) -> float:
    try:
        return -_dt.datetime.fromisoformat(s).timestamp()
    except ValueError:
        return 0.0


def now_iso() -> str:
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


def record_run(runner) -> None:
    """Called once by a Runner whose stage ran to its end: append its rate (rank 0 only)."""
    from .parallel.comm import is_writer, launched_size
    st = runner.rate_stats
    if not is_writer() or st["wall"] < MIN_WALL_S or st["steps"] <= 0:
        return
    import numba
    from . import __version__
    sim = runner.sim
    n = int(sim.state.n)
    entry = dict(rate=st["steps"] * n / st["wall"],
                 kernel_rate=st["steps"] * n / st["kernel"] if st["kernel"] > 0 else None,
                 grains=n, steps=int(st["steps"]), wall_s=round(st["wall"], 3),
                 threads=int(numba.get_num_threads()), ranks=int(launched_size()),
                 friction=bool(sim.tangent), stage=runner.stage, host=host(), date=now_iso(),
                 version=__version__)
    try:
        record(entry)
    except OSError as exc:
        runner.console.warn(f"could not record this run's rate in {rates_path()} ({exc}); "
                            f"`cratersim check` will measure one (set {ENV} to a writable file)")
