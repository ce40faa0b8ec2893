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
        print_table(self.rc, title, columns, rows)


ELLIPSIS = "\u2026"


def _rich_table(title, columns, rows, justify):
    from rich.table import Table
    tb = Table(title=title)
    for j, c in enumerate(columns):
        tb.add_column(c, justify=justify[j] if justify else "left")
    for r in rows:
        tb.add_row(*[str(x) for x in r])
    return tb


def _fits(renderable, width: int) -> bool:
    """Whether rich draws renderable within width columns with no cell elided to an ellipsis."""
    from io import StringIO

    from rich.console import Console as RC
    buf = StringIO()
    RC(file=buf, width=width, color_system=None, highlight=False, legacy_windows=False).print(renderable)
    return all(len(line) <= width and ELLIPSIS not in line for line in buf.getvalue().splitlines())


def fit_tables(title, columns, rows, width: int, justify=None) -> list:
    """Renderables that show a table readably at width: the table itself when no cell has to be
    elided, else one key/value block per row, titled by its first cell, else plain lines."""
    rows = [[str(x) for x in r] for r in rows]
    whole = _rich_table(title, columns, rows, justify)
    if _fits(whole, width) or not rows:
        return [whole]
    if len(columns) > 2:
        from rich.text import Text
        blocks = [_rich_table(f"{columns[0]} {r[0]}", ("quantity", "value"), list(zip(columns[1:], r[1:])),
                              None) for r in rows]
        if all(_fits(b, width) for b in blocks):
            return ([Text(title)] if title else []) + blocks
    from rich.text import Text
    out = [Text(title)] if title else []
    for r in rows:
        for c, v in zip(columns, r):
            out.append(Text(f"  {c}: {v}"))
        out.append(Text(""))
    return out


def print_table(rc, title, columns, rows, justify=None) -> None:
    """Print a table on the rich console rc, readable at its width (see fit_tables)."""
    for r in fit_tables(title, columns, rows, rc.width, justify):
        rc.print(r)
