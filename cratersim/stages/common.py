"""What every stage shares: the chunked run loop with its observers (snapshots, energy budget,
checkpoints, progress, signals, the energy guard)."""
from __future__ import annotations

import math
import signal
import time as _time
from pathlib import Path

import numpy as np

from ..errors import Interrupted, StabilityError
from ..io.files import write_checkpoint
from ..parallel import stepper


def wall_time(p: dict) -> float:
    """Seconds of wall time the stage has run, over its restarts (not the time between them)."""
    now = _time.time()
    return float(p.get("wall_elapsed") or 0.0) + now - (p.get("wall_start") or now)


class Runner:
    """Advance a Simulation to target times, firing observers on their schedules.

    Schedules are simulated times kept in `progress` (a JSON-able dict saved with every
    checkpoint) so that a restarted run fires them exactly as the uninterrupted one.
    """

    def __init__(self, sim, out, progress: dict, deck_text: str, stage: str, ckpt_path: Path,
                 console, until: float | None = None, extra_counts=None):
        self.sim = sim
        self.stepper = stepper(sim)  # sim, or under mpiexec the engine that distributes it
        self.out = out
        self.p = progress
        self.deck_text = deck_text
        self.stage = stage
        self.ckpt_path = Path(ckpt_path)
        self.console = console
        self.until = until
        self.extra_counts = extra_counts or (lambda: {})
        d = sim.deck.output
        self.snap_dt = d.interval
        self.energy_dt = d.energy_interval or d.interval / 10.0
        self.ckpt_dt = d.checkpoint_interval
        self.ckpt_wall = d.checkpoint_wall
        self.p.setdefault("next_snapshot", 0.0)
        self.p.setdefault("next_energy", 0.0)
        self.p.setdefault("next_ckpt", self.ckpt_dt if self.ckpt_dt > 0 else math.inf)
        self.p.setdefault("energy_ref", None)
        self.p.setdefault("wall_elapsed", 0.0)
        if self.p.get("wall_start") is None:  # resumed: this process's wall clock counts from here
            self.p["wall_start"] = _time.time()
        self.p.setdefault("steps_run", 0)
        self.hooks = []  # (name, interval, callable(runner)) fired on their own schedule
        self.extra = None  # callable -> dict of arrays saved in checkpoints
        self.interrupted = None
        self._last_ckpt_wall = _time.monotonic()
        self._t_wall0 = _time.monotonic()
        self.chunk = 16
        self.ps_rate = 0.0
        # this run's rate, recorded for `cratersim check` when the stage ends (rates.py)
        self.rate_stats = dict(start=None, step0=0, kernel=0.0, wall=0.0, steps=0)
        # seconds of work per advance() call; under MPI each call ends with a gather of all
        # grains to every rank (as long as some steps), so calls are made 10 s long there
        # (outputs and checkpoints still end them on schedule)
        from ..parallel.comm import launched_size
        self.chunk_wall = 0.25 if launched_size() == 1 else 10.0

    # -- signals ---------------------------------------------------------------------
    def __enter__(self):
        self._old = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._on_signal)
            except ValueError:  # not the main thread
                pass
        return self

    def __exit__(self, *exc):
        for sig, h in self._old.items():
            signal.signal(sig, h)
        if exc[0] is None:
            self._record_rate()
        return False

    def _tally(self, w: float):
        """After each advance (w: its seconds): the first holds the priming and any compilation
        and is left out of the recorded rate."""
        st = self.rate_stats
        if st["start"] is None:
            st["start"], st["step0"] = _time.perf_counter(), self.sim.step
        else:
            st["kernel"] += w

    def _record_rate(self):
        """A stage that ran to its end (not stopped at --until) records its particle-steps per
        second on this machine (rates.py); a failure costs a warning, never the run."""
        st, sim = self.rate_stats, self.sim
        if st["start"] is None or (self.until is not None and sim.time >= self.until - 0.5 * sim.dt):
            return
        st["wall"] = _time.perf_counter() - st["start"]
        st["steps"] = sim.step - st["step0"]
        try:
            from ..rates import record_run
            record_run(self)
        except Exception as exc:  # noqa: BLE001 - the run's results come first
            self.console.warn(f"this run's rate was not recorded ({type(exc).__name__}: {exc})")

    def _on_signal(self, signum, frame):
        self.interrupted = signal.Signals(signum).name

    # -- observers -------------------------------------------------------------------
    def observe(self, force_all=False):
        sim, p = self.sim, self.p
        t = sim.time
        half = 0.5 * sim.dt
        if self.out is not None and sim.deck.output.snapshots and (t >= p["next_snapshot"] - half or force_all):
            self.out.snapshot(t, sim.step, sim.by_id("pos"), sim.by_id("vel"))
            while p["next_snapshot"] <= t + half:
                p["next_snapshot"] += self.snap_dt
        if t >= p["next_energy"] - half or force_all:
            row = sim.energies()
            self._guard(row)
            if self.out is not None:
                self.out.energy(row)
            while p["next_energy"] <= t + half:
                p["next_energy"] += self.energy_dt

    def _guard(self, row):
        """Total energy must not grow beyond its sources (model work and nothing else)."""
        p = self.p
        if p["energy_ref"] is None:
            p["energy_ref"] = [row["total"], row["kinetic"] + row["rotational"] + row["elastic_normal"]
                               + row["elastic_tangential"], row["potential"]]
            return
        tot0, mech0, pe0 = p["energy_ref"]
        scale = max(mech0, row["kinetic"] + row["rotational"] + row["elastic_normal"]
                    + row["elastic_tangential"]) + abs(row["potential"] - pe0) + 1e-300
        grow = row["total"] - tot0
        if not np.isfinite(row["total"]) or grow > self.sim.deck.guard.energy_growth * max(scale, abs(mech0)):
            sim = self.sim
            raise StabilityError(
                f"stability guard at t = {sim.time:.6g} s (step {sim.step}): total energy grew by {grow:.3g} J "
                f"with no source ({grow / scale:.2%} of the mechanical energy in play, limit guard.energy_growth = "
                f"{sim.deck.guard.energy_growth:g}). The time step does not resolve the contacts: "
                f"{sim.dt_advice()}.")

    def reset_energy_reference(self):
        self.p["energy_ref"] = None

    def checkpoint(self):
        prog = dict(self.p)
        # the wall time run so far, over every process of the run; a resume counts on from it
        prog["wall_elapsed"], prog["wall_start"] = wall_time(self.p), None
        if self.out is not None:
            self.out.f.flush()
            prog["out_counts"] = self.out.counts()
            prog["out_counts"]["extra_counts"] = self.extra_counts()
        write_checkpoint(self.ckpt_path, self.sim, prog, self.deck_text, self.stage,
                         self.extra() if self.extra else None)
        self._last_ckpt_wall = _time.monotonic()

    def add_hook(self, name, interval, fn):
        self.p.setdefault("next_" + name, self.sim.time)
        self.hooks.append((name, interval, fn))

    # -- the loop --------------------------------------------------------------------
    def run_until(self, t_end: float, label: str = "", stop=None) -> str:
        """Run to simulated time t_end.  Returns 'done', 'stopped' (stop() true) or 'until'."""
        sim, p = self.sim, self.p
        con = self.console
        self.observe()
        task = con.task(label or self.stage, sim.time, t_end)
        try:
            while sim.time < t_end - 0.5 * sim.dt:
                if self.until is not None and sim.time >= self.until - 0.5 * sim.dt:
                    self.checkpoint()
                    return "until"
                targets = [t_end, p["next_snapshot"], p["next_energy"], p["next_ckpt"]]
                if self.until is not None:
                    targets.append(self.until)
                if "next_check" in p:
                    targets.append(p["next_check"])
                for name, _, _ in self.hooks:
                    targets.append(p["next_" + name])
                nxt = min(x for x in targets if x > sim.time + 0.5 * sim.dt) if any(
                    x > sim.time + 0.5 * sim.dt for x in targets) else t_end
                nsteps = max(1, int(round((nxt - sim.time) / sim.dt)))
                nsteps = min(nsteps, self.chunk)
                w0 = _time.perf_counter()
                # (fewer steps where the adaptive time step changed dt: the next pass aims at
                # the targets with the new dt)
                done = self.stepper.advance(nsteps)
                w = _time.perf_counter() - w0
                self._tally(w)
                p["steps_run"] += done
                # adapt the chunk so that one call takes about a quarter of a second
                if w > 0 and done > 0:
                    rate = done / w
                    self.ps_rate = rate * sim.state.n
                    self.chunk = int(min(max(1, rate * self.chunk_wall), 10 * self.chunk + 1))
                for name, interval, h in self.hooks:
                    if sim.time >= p["next_" + name] - 0.5 * sim.dt:
                        h(self)
                        while p["next_" + name] <= sim.time + 0.5 * sim.dt:
                            p["next_" + name] += interval
                self.observe()
                if sim.time >= p["next_ckpt"] - 0.5 * sim.dt:
                    while p["next_ckpt"] <= sim.time + 0.5 * sim.dt:
                        p["next_ckpt"] += self.ckpt_dt
                    self.checkpoint()
                elif self.ckpt_wall > 0 and _time.monotonic() - self._last_ckpt_wall > self.ckpt_wall:
                    self.checkpoint()
                con.update(task, sim.time, sim.step, self.ps_rate)
                if self.interrupted:
                    self.checkpoint()
                    raise Interrupted(f"{self.interrupted} at t = {sim.time:.6g} s: checkpoint written to "
                                      f"{self.ckpt_path}; continue with `cratersim restart {self.ckpt_path}`")
                if stop is not None and "next_check" in p and sim.time >= p["next_check"] - 0.5 * sim.dt:
                    p["next_check"] += p["check_dt"]
                    if stop():
                        return "stopped"
        finally:
            con.finish(task)
        return "done"
