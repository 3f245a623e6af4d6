"""The debugger: breakpoints and stepping on a live robot, between statements.

A `Debugger` attaches to a built run (`attach(run, frontend)`): each program of the run
becomes a `ProgramThread`, set as its interpreter's `debug`. The interpreter asks the
thread before every statement whether to stop (`should_stop`); a stop holds the program
there (`hold`) while the scheduler goes on ticking: the trajectory, the controller and
the backend run every tick with the program paused, so the arm holds actively where it
is, the simulated clock keeps running (on MuJoCo gravity and contacts act as on a real
robot, whose servo never stops either), and the log, the camera and the recorder see
those ticks. A paused tick is paced to the wall clock (one control period each), so a
kinematic run does not race ahead while someone reads the prompt.

Stops happen only before a statement, never inside one: a MOVE in progress runs to
its end before a `pause` lands. A stop costs no tick when the frontend answers at once
(a `continue` already typed), so a run continued through every stop ends with the same
report as a run without a debugger.

The frontend (the terminal prompt, the DAP adapter) is told of each stop and asked for
commands while the program is held (`Frontend`).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Generator
from dataclasses import dataclass
from enum import Enum
from typing import Protocol

from matrol.language import ast
from matrol.language.diagnostics import MatrolError
from matrol.runtime.compiler import MOTION_KINDS, Op, compile_expr
from matrol.runtime.interpreter import Interpreter, Pause


class Mode(Enum):
    """How a resumed program runs until its next stop."""

    CONTINUE = "continue"
    """To the next breakpoint."""
    STEP = "step"
    """To the next statement, into a GOSUB."""
    NEXT = "next"
    """To the next statement at this GOSUB depth or outside it (over a GOSUB)."""
    OUT = "out"
    """Until the current GOSUB has returned."""
    MOTION = "motion"
    """To the next motion statement (ABB's StepMotion): stops before it."""
    PAUSE = "pause"
    """At the next statement (a pause asked for while the program runs)."""


class Quit(Exception):
    """The frontend asked for a controlled stop (quit, disconnect)."""


class Frontend(Protocol):
    """Who drives a debugger: told of each stop, asked for commands while held."""

    def stopped(self, thread: ProgramThread, reason: str) -> None:
        """The program of `thread` stopped before its statement, for `reason` (entry,
        breakpoint, step, pause)."""
        ...

    def wait(self, thread: ProgramThread, timeout: float) -> None:
        """Take commands for at most `timeout` wall seconds, returning early once the
        thread is resumed (`Debugger.resume`) or quit (`Debugger.quit`)."""
        ...


@dataclass(frozen=True, slots=True)
class StackEntry:
    """A frame of the GOSUB stack as a debugger shows it, innermost first."""

    name: str
    """The procedure: a GOSUB's LABEL, or "main"."""
    span: ast.Span
    """Where it stands: the statement about to run (innermost), else the GOSUB call."""


@dataclass(frozen=True, slots=True)
class Breakpoint:
    """A breakpoint as set: asked for at `requested`, standing at `line` (the next line
    with a statement), or unverified (`line` None) with the reason in `message`."""

    path: str
    requested: int
    line: int | None
    message: str = ""

    @property
    def verified(self) -> bool:
        return self.line is not None


class ProgramThread:
    """One program of the run under the debugger (a DAP thread): its stepping state.
    Implements the interpreter's Debug protocol."""

    def __init__(self, debugger: Debugger, ident: int, interpreter: Interpreter, arm) -> None:
        self.debugger = debugger
        self.id = ident
        """1-based, as `robot.index` counts robots."""
        self.interpreter = interpreter
        self.arm = arm
        self.mode = Mode.CONTINUE
        self._depth = 0
        """The GOSUB depth when a NEXT or OUT began."""
        self._left: tuple[str, int] | None = None
        """The line of the last stop until a statement on another line runs: a
        breakpoint does not stop twice on one line (`IF a THEN b = 1`)."""
        self.stop: tuple[str, Op] | None = None
        """(reason, statement) while held, else None."""
        self._resumed = threading.Event()
        self._quit = False
        self._builtins = dict(interpreter.ns)
        """The namespace before the first statement: what the run put there."""

    @property
    def name(self) -> str:
        return f"robot {self.id}: {self.interpreter.program.path}"

    @property
    def stopped(self) -> bool:
        return self.stop is not None

    # --- the interpreter's side ---------------------------------------------------------

    def should_stop(self, interpreter: Interpreter, op: Op) -> bool:
        span = op.span
        left = self._left
        if left is not None and (span.line != left[1] or span.path != left[0]):
            self._left = left = None
        if left is None and self.debugger.has_breakpoint(span.path, span.line):
            return True
        mode = self.mode
        if mode is Mode.CONTINUE:
            return False
        if mode is Mode.STEP or mode is Mode.PAUSE:
            return True
        if mode is Mode.NEXT:
            return interpreter.depth <= self._depth
        if mode is Mode.OUT:
            return interpreter.depth < self._depth
        return op.kind in MOTION_KINDS

    def hold(self, interpreter: Interpreter, op: Op) -> Generator[Pause, None, None]:
        span = op.span
        mode = self.mode
        if self.debugger.has_breakpoint(span.path, span.line):
            reason = "breakpoint"
        elif mode is Mode.PAUSE:
            reason = "pause"
        elif self.debugger.entry_pending:
            reason = "entry"
        else:
            reason = "step"
        self.debugger.entry_pending = False
        self._resumed.clear()
        self.stop = (reason, op)
        self._left = (span.path, span.line)
        frontend = self.debugger.frontend
        frontend.stopped(self, reason)
        dt = self.arm.backend.dt
        deadline = time.perf_counter()
        timeout = 0.0  # a command already given resumes without a tick
        try:
            while True:
                frontend.wait(self, timeout)
                if self._quit:
                    raise KeyboardInterrupt("quit from the debugger")
                if self._resumed.is_set():
                    return
                yield Pause.STOPPED
                deadline += dt
                timeout = max(0.0, deadline - time.perf_counter())
        finally:
            self.stop = None

    # --- the frontend's side ------------------------------------------------------------

    def resume(self, mode: Mode) -> None:
        """Let the held program run on until the next stop `mode` gives."""
        self._depth = self.interpreter.depth
        self.mode = mode
        self._resumed.set()

    def pause(self) -> None:
        """Stop before the next statement (after the motion in progress)."""
        self.mode = Mode.PAUSE

    def quit(self) -> None:
        """End the run with a controlled stop at the next chance (the arm brakes, the
        report is written with status "interrupted")."""
        self._quit = True
        self.mode = Mode.PAUSE
        self._resumed.set()

    def wait_resumed(self, timeout: float) -> bool:
        """Block up to `timeout` until resumed (a frontend fed from another thread)."""
        return self._resumed.wait(timeout)

    # --- what a stopped program shows ----------------------------------------------------

    def stack(self) -> list[StackEntry]:
        """The GOSUB stack, innermost first: the statement about to run in its
        procedure, then each GOSUB that called in, in its caller."""
        interp = self.interpreter
        frames = interp.stack
        names = ["main", *(f.label for f in frames)]
        spans = [f.call for f in frames] + [interp.span]
        return [StackEntry(n, s) for n, s in zip(reversed(names), reversed(spans), strict=True)]

    def scopes(self) -> dict[str, dict[str, object]]:
        """The Variables pane: "Locals" (the program's variables), "GLOBALs", "Frames"
        (FRAME definitions by key) and "Robot" (the arm's state now)."""
        interp = self.interpreter
        names = classify(interp.ns, interp.global_names, self._builtins)
        return {
            "Locals": names["variables"],
            "GLOBALs": names["globals"],
            "Frames": {str(k): v for k, v in interp.frames.items()},
            "Robot": robot_state(self),
        }

    def evaluate(self, text: str) -> object:
        """The value of the MatRoL expression `text` in the program's namespace now;
        ValueError saying why when it does not parse or fails."""
        from matrol.language.parser import parse

        prefix = "__debug_value = "
        try:
            program = parse(prefix + text + "\n", "<print>")
        except MatrolError as exc:
            d = exc.diagnostics[0]
            raise ValueError(f"{d.message} (column {max(1, d.span.col - len(prefix))})") from None
        if len(program.body) != 1 or not isinstance(program.body[0], ast.Assign):
            raise ValueError(f"not an expression: {text}")
        try:
            return eval(compile_expr(program.body[0].value), self.interpreter.ns)  # noqa: S307
        except Exception as exc:  # noqa: BLE001 - shown to the user, the program goes on
            raise ValueError(f"{type(exc).__name__}: {exc}") from None


def robot_state(thread: ProgramThread) -> dict[str, object]:
    """The arm under `thread` now: time, joints, TCP frame, wrench, gripper, servo errors."""
    from matrol.geometry.pose import pose_to_frame

    arm = thread.arm
    backend = arm.backend
    state = _tick_state(thread)
    pos_err = math.nan if state is None else state.servo_pos_err
    ori_err = math.nan if state is None else state.servo_ori_err
    return {
        "time": backend.time,
        "q": backend.q.copy(),
        "TCP": pose_to_frame(arm.here()),
        "wrench": backend.wrench.copy(),
        "gripper": backend.gripper,
        "servo position error": pos_err,
        "servo orientation error": ori_err,
    }


def _tick_state(thread: ProgramThread):
    states = thread.debugger.run.scheduler.states
    return states[thread.id - 1] if thread.id <= len(states) else None


def classify(
    ns: dict, global_names: list[str], builtins: dict[str, object] | None = None
) -> dict[str, dict[str, object]]:
    """A program namespace split as a Variables pane shows it: "builtins" (the stdlib's
    names, `robot`, and whatever else `builtins` held before the program ran, unless the
    program rebound one), "operators" (the compiled
    expressions' `__m_` helpers), "vision" (atks, vsm_Rot, ... and their state),
    "globals" (the GLOBALs) and "variables" (everything else the program or its `!`
    blocks set). Done when asked, never per tick."""
    from matrol.runtime.builtins import BUILTINS
    from matrol.vision.builtins import VISION_NAMES

    vision_names = (*VISION_NAMES, "atk_seen", "atk_seen_letters")
    out: dict[str, dict[str, object]] = {
        k: {} for k in ("builtins", "operators", "vision", "globals", "variables")
    }
    globals_ = set(global_names)
    for name, value in ns.items():
        if name.startswith("__m_"):
            kind = "operators"
        elif name.startswith("__"):
            continue  # Python's own (__builtins__, __name__) and the debugger's
        elif name in globals_:
            kind = "globals"
        elif name in vision_names:
            kind = "vision"
        elif (
            (name in BUILTINS and BUILTINS[name] is value)
            or name == "robot"
            or (builtins is not None and name in builtins and builtins[name] is value)
        ):
            kind = "builtins"
        else:
            kind = "variables"
        out[kind][name] = value
    return out


def executable_lines(interpreter: Interpreter) -> dict[str, list[int]]:
    """The lines where a statement starts, by file (the program's and its INCLUDEs')."""
    lines: dict[str, set[int]] = {}
    for op in interpreter.ops:
        if op.boundary:
            lines.setdefault(op.span.path, set()).add(op.span.line)
    return {path: sorted(found) for path, found in lines.items()}


class Debugger:
    """Breakpoints and stepping for every program of a run (see the module docstring)."""

    def __init__(self, run, frontend: Frontend, stop_on_entry: bool = False) -> None:
        self.run = run
        self.frontend = frontend
        self.threads = [
            ProgramThread(self, i, task.interpreter, task.arm)
            for i, task in enumerate(run.scheduler.tasks, start=1)
        ]
        self.entry_pending = stop_on_entry
        self._breakpoints: dict[str, frozenset[int]] = {}
        self._lines: dict[str, list[int]] = {}
        for thread in self.threads:
            for path, lines in executable_lines(thread.interpreter).items():
                self._lines[path] = sorted({*self._lines.get(path, ()), *lines})
            if stop_on_entry:
                thread.mode = Mode.STEP
            thread.interpreter.debug = thread

    def thread(self, ident: int) -> ProgramThread:
        """The thread `ident` (1-based); LookupError when there is none."""
        if not 1 <= ident <= len(self.threads):
            raise LookupError(f"no program {ident} (this run has {len(self.threads)})")
        return self.threads[ident - 1]

    def has_breakpoint(self, path: str, line: int) -> bool:
        lines = self._breakpoints.get(path)
        return lines is not None and line in lines

    def set_breakpoints(self, path: str, lines: list[int]) -> list[Breakpoint]:
        """Replace the breakpoints of file `path` by those at `lines`, each moved to the
        next line where a statement starts (a comment, a blank, a LABEL have none)."""
        known = self._lines.get(path)
        out = []
        for line in lines:
            if known is None:
                out.append(Breakpoint(path, line, None, f"{path} is not part of this run"))
                continue
            at = next((n for n in known if n >= line), None)
            message = "" if at is not None else f"no statement at or after line {line}"
            out.append(Breakpoint(path, line, at, message))
        self._breakpoints[path] = frozenset(b.line for b in out if b.line is not None)
        return out

    def breakpoints(self) -> dict[str, frozenset[int]]:
        """The verified breakpoint lines by file."""
        return dict(self._breakpoints)

    def quit(self) -> None:
        """A controlled stop of every program (see ProgramThread.quit)."""
        for thread in self.threads:
            thread.quit()


def attach(run, frontend: Frontend, stop_on_entry: bool = False) -> Debugger:
    """Put every program of `run` (a runtime Run, or a Session's) under a debugger
    before its first tick; nothing per tick changes for a run without one."""
    return Debugger(run, frontend, stop_on_entry)
