"""What `matrol run` shows while a program runs.

On a terminal: a live panel (rich) with the current line, simulated time, TCP pose,
servo errors and gripper, redrawn about ten times a second of wall time. Elsewhere:
a plain progress line every second of simulated time. `--trace` prints each
executed statement with its time instead. All of it hangs on the scheduler's tick hooks
(or the interpreter's trace hook), reads the tick's state (matrol.runtime.scheduler.
TickState) and costs nothing when off. A statement of an INCLUDEd file is shown under
that file's path and line, with its own text. With several robots (docs/multi.md) the
panel and the progress lines show every robot's line, and --trace prefixes each
statement with its robot's index (`[2]`).
"""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO

from matrol.geometry.pose import pose_to_frame
from matrol.runtime.interpreter import Op
from matrol.runtime.runner import Run
from matrol.runtime.scheduler import TickState

REFRESH_S = 0.1
CHECK_EVERY_TICKS = 25
PROGRESS_EVERY_S = 1.0


def _pose(values) -> str:
    return "[" + " ".join(f"{v:+.3f}" for v in values) + "]"


def robot_line(robot) -> str:
    """`path:line  text` of the statement robot `robot` (runner.Robot) runs now."""
    span = robot.interpreter.span
    if robot.task.done:
        return f"{span.path}  (ended)"
    return f"{span.path}:{span.line}  {robot.program.line_text(span).strip()}"


def servo_errors(state: TickState) -> str:
    """The servo's last errors in mm and deg, or "-" while nothing is servoed."""
    if math.isnan(state.servo_pos_err):
        return "-"
    return f"{state.servo_pos_err * 1000:.1f} mm, {math.degrees(state.servo_ori_err):.1f} deg"


class LiveView:
    """The rich panel; `start()` before the run, `stop()` after."""

    def __init__(self, run: Run, stream: TextIO | None = None) -> None:
        from rich.console import Console
        from rich.live import Live

        self.run = run
        self._console = Console(file=sys.stderr if stream is None else stream)
        self._live = Live(console=self._console, auto_refresh=False, transient=True)
        self._last = 0.0

    def _render(self, state: TickState):
        from rich.table import Table

        table = Table.grid(padding=(0, 2))
        table.add_column(style="bold cyan")
        table.add_column()
        robots = self.run.robots
        if len(robots) == 1:
            span = state.span
            table.add_row("program", f"{span.path}:{span.line}  {state.text}")
        else:
            for robot in robots:
                table.add_row(f"robot {robot.index}", robot_line(robot))
        table.add_row("time", f"{state.t:8.3f} s simulated   {state.tick} ticks")
        table.add_row("tcp", _pose(pose_to_frame(state.tcp)))
        table.add_row("target", _pose(pose_to_frame(state.target)))
        table.add_row("servo", servo_errors(state))
        table.add_row("gripper", "open" if state.gripper >= 0.5 else "closed")
        return table

    def after_tick(self, state: TickState) -> None:
        if state.tick % CHECK_EVERY_TICKS:
            return
        now = time.perf_counter()
        if now - self._last >= REFRESH_S:
            self._last = now
            self._live.update(self._render(state), refresh=True)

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

    def after_tick(self, state: TickState) -> None:
        t = state.t
        if t < self._next:
            return
        self._next += PROGRESS_EVERY_S
        robots = self.run.robots
        if len(robots) > 1:
            for robot in robots:
                tcp = robot.arm.here()[:3]
                print(
                    f"t={t:7.3f}s [{robot.index}] {robot_line(robot)}  tcp {_pose(tcp)} "
                    f"gripper {robot.backend.gripper:g}",
                    file=self.stream,
                    flush=True,
                )
            return
        span = state.span
        print(
            f"t={t:7.3f}s {span.path}:{span.line} {state.text}  tcp {_pose(state.tcp[:3])} "
            f"gripper {state.gripper:g}",
            file=self.stream,
            flush=True,
        )

    def start(self) -> None:
        pass

    def stop(self) -> None:
        pass


class Trace:
    """--trace: each executed statement with its simulated time (of robot `robot`, 1-based,
    prefixed `[N]` in a run of several)."""

    def __init__(self, run: Run, stream: TextIO | None = None, robot: int = 1) -> None:
        self.run = run
        self._robot = run.robots[robot - 1]
        self._prefix = f"[{robot}] " if len(run.robots) > 1 else ""
        # The stderr of now, not of import time (a test's captured stream may be closed).
        self.stream = sys.stderr if stream is None else stream

    def __call__(self, op: Op) -> None:
        robot = self._robot
        span = op.span
        print(
            f"{self._prefix}{robot.backend.time:9.3f}s  {span.path}:{span.line}  "
            f"{robot.program.line_text(span)}",
            file=self.stream,
        )

    @classmethod
    def install(cls, run: Run, stream: TextIO | None = None) -> None:
        """Trace every robot's program (before the first tick)."""
        for robot in run.robots:
            robot.interpreter.trace = cls(run, stream, robot.index)
