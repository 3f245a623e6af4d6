"""What `matrol run` shows while a program runs.

On a terminal: a live panel (rich) with the current line, simulated time, TCP pose,
servo errors and gripper, redrawn about ten times a second of wall time. Elsewhere:
a plain progress line every second of simulated time. `--trace` prints each
executed statement with its time instead. All of it hangs on the scheduler's
after_tick hook (or the interpreter's trace hook) and costs nothing when off.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from matrol.motion.pose import pose_to_frame
from matrol.runtime.interpreter import Op
from matrol.runtime.runner import Run

REFRESH_S = 0.1
CHECK_EVERY_TICKS = 25
PROGRESS_EVERY_S = 1.0


def _pose(values) -> str:
    return "[" + " ".join(f"{v:+.3f}" for v in values) + "]"


def _source_line(run: Run, line: int) -> str:
    lines = run.program.source.splitlines()
    return lines[line - 1].strip() if 1 <= line <= len(lines) else ""


def _servo_errors(run: Run) -> str:
    ns = run.namespace
    ex, ey = ns.get("ex"), ns.get("ey")
    try:
        return f"{float(ex) * 1000:.1f} mm, {float(ey) * 57.29578:.1f} deg"
    except (TypeError, ValueError):
        return "-"


class LiveView:
    """The rich panel; `start()` before the run, `stop()` after."""

    def __init__(self, run: Run, stream: TextIO | None = None) -> None:
        from rich.console import Console
        from rich.live import Live

        self.run = run
        self._console = Console(file=sys.stderr if stream is None else stream)
        self._live = Live(console=self._console, auto_refresh=False, transient=True)
        self._ticks = 0
        self._last = 0.0

    def _render(self):
        from rich.table import Table

        run = self.run
        b = run.backend
        table = Table.grid(padding=(0, 2))
        table.add_column(style="bold cyan")
        table.add_column()
        line = run.interpreter.line
        table.add_row("program", f"{run.program.path}:{line}  {_source_line(run, line)}")
        table.add_row("time", f"{b.time:8.3f} s simulated   {run.scheduler.ticks} ticks")
        table.add_row("tcp", _pose(pose_to_frame(run.arm.here())))
        table.add_row("target", _pose(pose_to_frame(run.arm.x_d)))
        table.add_row("servo", _servo_errors(run))
        table.add_row("gripper", "open" if b.gripper >= 0.5 else "closed")
        return table

    def after_tick(self) -> None:
        self._ticks += 1
        if self._ticks % CHECK_EVERY_TICKS:
            return
        now = time.perf_counter()
        if now - self._last >= REFRESH_S:
            self._last = now
            self._live.update(self._render(), refresh=True)

    def start(self) -> None:
        self._live.start()

    def stop(self) -> None:
        self._live.stop()


class ProgressLines:
    """Plain progress for logs and pipes: one line per simulated second."""

    def __init__(self, run: Run, stream: TextIO | None = None) -> None:
        self.run = run
        # The stderr of now, not of import time (a test's captured stream may be closed).
        self.stream = sys.stderr if stream is None else stream
        self._next = PROGRESS_EVERY_S

    def after_tick(self) -> None:
        t = self.run.backend.time
        if t < self._next:
            return
        self._next += PROGRESS_EVERY_S
        run = self.run
        print(
            f"t={t:7.3f}s line {run.interpreter.line:4d} tcp {_pose(run.arm.here()[:3])} "
            f"gripper {run.backend.gripper:g}",
            file=self.stream,
            flush=True,
        )

    def start(self) -> None:
        pass

    def stop(self) -> None:
        pass


class Trace:
    """--trace: each executed statement with its simulated time."""

    def __init__(self, run: Run, stream: TextIO | None = None) -> None:
        self.run = run
        # The stderr of now, not of import time (a test's captured stream may be closed).
        self.stream = sys.stderr if stream is None else stream

    def __call__(self, op: Op) -> None:
        run = self.run
        line = op.span.line
        print(
            f"{run.backend.time:9.3f}s  {op.span.path}:{line}  {_source_line(run, line)}",
            file=self.stream,
        )
