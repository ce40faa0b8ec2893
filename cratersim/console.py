"""The only module that draws on the terminal (rich).  Progress bars on a terminal, plain
periodic lines otherwise, nothing with --quiet."""
from __future__ import annotations

import sys
import time


class Console:
    def __init__(self, quiet: bool = False, rank: int = 0, interval: float = 10.0):
        self.quiet = quiet or rank != 0
        self.rank = rank
        from rich.console import Console as RC
        self.rc = RC(stderr=False, highlight=False)
        self.err = RC(stderr=True, highlight=False)
        self.tty = sys.stdout.isatty()
        self.interval = interval
        self._progress = None
        self._tasks = {}

    def print(self, *a, **kw):
        if not self.quiet:
            kw.setdefault("soft_wrap", True)
            self.rc.print(*a, **kw)

    def warn(self, msg: str):
        if self.rank != 0:
            return  # under MPI every rank runs the same stage code: rank 0 speaks for them
        self.err.print(f"[yellow]warning:[/yellow] {msg}", soft_wrap=True)

    def error(self, msg: str):
        from rich.markup import escape
        self.err.print(f"[bold red]error:[/bold red] {escape(msg)}", highlight=False, soft_wrap=True)

    # -- progress ------------------------------------------------------------------------
    def task(self, label: str, t0: float, t_end: float):
        if self.quiet:
            return None
        if self.tty:
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
            if self._progress is None:
                self._progress = Progress(TextColumn("{task.description}"), BarColumn(),
                                          TextColumn("t={task.fields[t]:.4g}/{task.total:.4g} s"),
                                          TextColumn("step {task.fields[step]}"),
                                          TextColumn("{task.fields[rate]:.3g} particle-steps/s"),
                                          TimeRemainingColumn(), console=self.rc, transient=False)
                self._progress.start()
            tid = self._progress.add_task(label, total=t_end, completed=t0, t=t0, step=0, rate=0.0)
            return ("rich", tid)
        return ("plain", label, t_end, [time.monotonic(), time.monotonic()])

    def update(self, task, t, step, rate):
        if task is None:
            return
        if task[0] == "rich":
            self._progress.update(task[1], completed=t, t=t, step=step, rate=rate)
        else:
            _, label, t_end, clock = task
            now = time.monotonic()
            if now - clock[1] >= self.interval:
                clock[1] = now
                el = now - clock[0]
                self.rc.print(f"{label}: t = {t:.5g} / {t_end:.5g} s, step {step}, {rate:.3g} particle-steps/s, "
                              f"{el:.0f} s elapsed", highlight=False, soft_wrap=True)

    def finish(self, task):
        if task is None:
            return
        if task[0] == "rich" and self._progress is not None:
            self._progress.stop()
            self._progress = None

    def table(self, title: str, rows, columns=("quantity", "value")):
        if self.quiet:
            return
        from rich.table import Table
        tb = Table(title=title)
        for c in columns:
            tb.add_column(c)
        for r in rows:
            tb.add_row(*[str(x) for x in r])
        self.rc.print(tb)
