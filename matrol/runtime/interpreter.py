"""The MatRoL interpreter: a program as a coroutine stepped once per control tick.

The AST is compiled once (matrol.runtime.compiler.compile_program) into a flat list of
typed operations with resolved jumps, which makes GOTO, GOSUB/RETURN and the block
statements one mechanism. `run()` is a generator: each `next()` is one tick's worth of
the program. It runs operations until one blocks (a motion in progress, DELAY,
NULLMOVE), until a jump goes backwards (one loop iteration per tick at most, so a
REPEAT with no motion in it still lets time pass, as in Simulink), or until a
statement budget is spent; then it yields why (`Pause`) and the scheduler ticks the
arm. A debugger (`debug`) is asked before each statement and may hold the program
there, yielding Pause.STOPPED each tick while the arm's ticks go on (matrol.debug).

Errors become `ProgramError` carrying a MatRoL diagnostic at the statement (and,
inside a `!` block, at the Python line that failed); the caller stops the arm.
"""

from __future__ import annotations

import math
import traceback
from collections.abc import Callable, Generator
from dataclasses import dataclass
from enum import Enum
from types import CodeType
from typing import Protocol

import numpy as np

from matrol.geometry.pose import as_frame, frame_to_pose, offset_base, offset_tool, pose_to_frame
from matrol.language import ast
from matrol.language.diagnostics import Diagnostic, MatrolError, Severity
from matrol.language.rules import is_fraction
from matrol.motion.arm import Arm, MotionError
from matrol.motion.timing import TIMING_LAWS
from matrol.motion.trajectory import INTERPOLATIONS
from matrol.runtime.compiler import (
    FRAME_FN,
    HERE_FN,
    Op,
    OpKind,
    compile_program,
    escape_filename,
)
from matrol.runtime.values import MatrolTypeError, ProgramAbort, assign_index, truth
from matrol.runtime.watchdog import exempt

STATEMENT_BUDGET = 10_000
"""Operations one tick may run without blocking or jumping back (a guard, not a limit
a program should meet: straight-line code is far shorter)."""

EMPTY = np.zeros(0)
EMPTY.flags.writeable = False


class ProgramError(Exception):
    """A MatRoL runtime error, with its diagnostic (never shown as a traceback)."""

    def __init__(self, diagnostic: Diagnostic, kind: str = "runtime"):
        super().__init__(diagnostic.message)
        self.diagnostic = diagnostic
        self.kind = kind


class Pause(Enum):
    """Why `run()` yielded: the program's slice of this tick is over, for this reason."""

    MOTION = "motion"
    """A motion (MOVE, APPRO, DEPART, TDEPART, NULLMOVE) is in progress."""
    DELAY = "delay"
    """DELAY: simulated time has to pass."""
    LOOP = "loop"
    """A jump back: one loop iteration per tick."""
    BUDGET = "budget"
    """STATEMENT_BUDGET operations ran without blocking."""
    STOPPED = "stopped"
    """A debugger holds the program before a statement (the arm's controller runs on)."""


class Debug(Protocol):
    """What the interpreter asks of a debugger (matrol.debug.core.Debugger)."""

    def should_stop(self, interpreter: Interpreter, op: Op) -> bool:
        """Whether to stop before `op`, the first operation of a statement."""
        ...

    def hold(self, interpreter: Interpreter, op: Op) -> Generator[Pause, None, None]:
        """Keep the program stopped before `op`, yielding Pause.STOPPED once a tick,
        until it is resumed; raises KeyboardInterrupt for a controlled stop."""
        ...


@dataclass(frozen=True, slots=True)
class CallFrame:
    """One GOSUB in progress: the LABEL it called and where the call stands."""

    label: str
    call: ast.Span


class Interpreter:
    """Runs one program against one arm; `run()` is the per-tick coroutine."""

    def __init__(
        self,
        program: ast.Program,
        arm: Arm,
        namespace: dict,
        frames: dict[int | str, np.ndarray] | None = None,
        global_names: list[str] | None = None,
    ) -> None:
        """`frames` and `global_names` may be shared with earlier interpreters on the same
        namespace (the REPL runs each input as a new program on one live robot)."""
        self.program = program
        self.arm = arm
        self.ns = namespace
        try:
            self.ops, self.labels = compile_program(program.body)
        except MatrolError as exc:  # invalid `!` Python, a name Python reserves
            raise MatrolError(exc.diagnostics, program.source) from None
        self.frames: dict[int | str, np.ndarray] = {} if frames is None else frames
        self.global_names: list[str] = [] if global_names is None else global_names
        self.op: Op | None = None
        """The operation running now (None before the first)."""
        self._no_span = ast.Span(program.path, 0, 0, 0, 0)
        self.trace: Callable[[Op], None] | None = None
        """Called with each operation before it runs (--trace); set before the first tick."""
        self.debug: Debug | None = None
        """The debugger asked before each statement; set before the first tick. None
        costs nothing per tick."""
        self.finished = False
        self.shared: dict[str, object] | None = None
        """The GLOBAL values of all programs on the clock (set by the Scheduler)."""
        self._loops: dict[int, list] = {}
        self._stack: list[int] = []
        """The GOSUB operations in progress, by index (RETURN goes to the one after)."""
        namespace[FRAME_FN] = self._frame
        namespace[HERE_FN] = self._here

    @property
    def span(self) -> ast.Span:
        """Where the statement running now stands, in its own file (an INCLUDEd one's
        path for a library procedure): for diagnostics, logs, the live view and captions.
        Line 0 until the first statement runs."""
        op = self.op
        return self._no_span if op is None else op.span

    @property
    def line(self) -> int:
        """The line of `span` (0 before the first statement)."""
        return self.span.line

    @property
    def stack(self) -> list[CallFrame]:
        """The GOSUB calls in progress, outermost first (empty in the main program)."""
        ops = self.ops
        return [CallFrame(ops[i].label, ops[i].span) for i in self._stack]

    @property
    def depth(self) -> int:
        """How many GOSUBs are in progress."""
        return len(self._stack)

    def escape_span(self, exc: BaseException) -> ast.Span | None:
        """The `!` line that was running when `exc` went through the current escape."""
        op = self.op
        if op is None or op.kind is not OpKind.ESCAPE:
            return None
        stmt: ast.Escape = op.stmt
        line_no = _escape_lineno(exc, escape_filename(stmt))
        if line_no is None or not 1 <= line_no <= len(stmt.lines):
            return None
        line = stmt.lines[line_no - 1]
        return ast.Span(op.span.path, line.line, line.col, line.line, line.col + len(line.code))

    # --- helpers the compiled code calls ---------------------------------------------

    def _here(self) -> np.ndarray:
        return pose_to_frame(self.arm.here())

    def _frame(self, key: int | str) -> np.ndarray:
        try:
            return self.frames[key]
        except KeyError:
            raise LookupError(f"frame {key} is not defined") from None

    # --- the coroutine -------------------------------------------------------------------

    def run(self) -> Generator[Pause, None, None]:
        """The program, one tick's slice per `next()`; each yield says why the slice
        ended. A debugger stops it only before a statement, never inside one."""
        ops = self.ops
        n = len(ops)
        arm = self.arm
        pc = 0
        budget = STATEMENT_BUDGET
        trace = self.trace
        debug = self.debug
        while pc < n:
            op = ops[pc]
            self.op = op
            if debug is not None and op.boundary and debug.should_stop(self, op):
                yield from debug.hold(self, op)
            if trace is not None:
                trace(op)
            try:
                nxt = self._execute(op, pc)
            except ProgramError:
                raise
            except (Exception, SystemExit) as exc:  # noqa: BLE001 - all become diagnostics
                # SystemExit too: `! exit()` used to end matrol itself with status 0, no
                # report and the robot as it was.
                raise self._error(op, exc) from None
            if nxt is None:
                pc += 1
            elif nxt is _WAIT:
                while arm.busy:
                    yield Pause.MOTION
                if arm.failure is not None:
                    failure, arm.failure = arm.failure, None
                    raise self._error(op, MotionError(failure))
                pc += 1
            elif isinstance(nxt, float):  # DELAY: wait until that time
                while arm.time < nxt:
                    yield Pause.DELAY
                pc += 1
            elif nxt < 0:  # END / STOP
                break
            else:
                if nxt <= pc:  # a jump back: one loop iteration per tick
                    budget = STATEMENT_BUDGET
                    yield Pause.LOOP
                pc = nxt
            budget -= 1
            if budget <= 0:
                budget = STATEMENT_BUDGET
                yield Pause.BUDGET
        self.finished = True

    def _eval(self, code: CodeType):
        return eval(code, self.ns)  # noqa: S307 - MatRoL expressions compiled by us

    def _execute(self, op: Op, pc: int):
        """Run one operation; return None (next), a pc, -1 (end), _WAIT, or a time."""
        kind = op.kind
        arm = self.arm
        if kind is _ESCAPE:
            exec(op.code, self.ns)  # noqa: S102 - `!` lines run host-language statements
            return None
        if kind is _JUMP_IF_FALSE:
            return None if truth(self._eval(op.value)) else op.target
        if kind is _ASSIGN:
            self.ns[op.name] = self._eval(op.value)
            return None
        if kind is _MOVE:
            self._move(self._pose(op.value))
            return _WAIT
        if kind is _JUMP:
            return op.target
        if kind is _EVAL:
            self._eval(op.value)
            return None
        if kind is _FOR_INIT:
            return self._for_init(op)
        if kind is _FOR_NEXT:
            return self._for_next(op)
        if kind is _GOTO:
            return self._label_target(op)
        if kind is _GOSUB:
            target = self._label_target(op)
            self._stack.append(pc)
            return target
        if kind is _RETURN:
            if not self._stack:
                raise LookupError("RETURN without GOSUB (the subroutine stack is empty)")
            return self._stack.pop() + 1
        if kind is _END:
            return -1
        if kind is _FRAME:
            value = self._eval(op.value)
            self.frames[op.name] = frame = as_frame(value)
            if isinstance(op.name, str):
                self.ns[op.name] = frame
            return None
        if kind is _GLOBAL:
            shared = self.shared
            for name in op.words:
                if name not in self.global_names:
                    self.global_names.append(name)
                    # As Matlab's `global x`: bind to the value another program gave it
                    # (publishing the empty default instead would erase that value).
                    if shared is not None and name in shared:
                        self.ns[name] = shared[name]
                        continue
                self.ns.setdefault(name, EMPTY)
            return None
        if kind is _INDEX_ASSIGN:
            if op.name not in self.ns:
                raise NameError(f"name '{op.name}' is not defined", name=op.name)
            indices = tuple(self._eval(i) for i in op.indices)
            self.ns[op.name] = assign_index(self.ns[op.name], indices, self._eval(op.value))
            return None
        if kind is _APPRO:
            target = self._pose(op.value)
            distance = 0.0 if op.extra is None else _scalar(self._eval(op.extra), "APPRO distance")
            self._move(offset_tool(target, [0.0, 0.0, -distance]))
            return _WAIT
        if kind is _DEPART:
            value = self._eval(op.value)
            here = arm.here()
            if np.ndim(value) == 0:
                self._move(offset_tool(here, [0.0, 0.0, -_scalar(value, "DEPART distance")]))
            else:
                self._move(offset_base(here, _vector(value, (3, 6), "DEPART offset")))
            return _WAIT
        if kind is _TDEPART:
            offset = _vector(self._eval(op.value), (3, 6), "TDEPART offset")
            self._move(offset_tool(arm.here(), offset))
            return _WAIT
        if kind is _SPEED or kind is _ACC:
            word = kind.value.upper()
            value = _scalar(self._eval(op.value), word)
            if not is_fraction(value):
                raise ValueError(
                    f"{word} {value:g} is outside (0, 1]: it is a fraction of the robot's maximum"
                )
            setattr(arm, kind.value, value)
            return None
        if kind is _FORCE:
            on = truth(self._eval(op.value))
            wrench = None
            if op.extra is not None:
                wrench = np.atleast_1d(np.asarray(self._eval(op.extra), dtype=float)).ravel()
                if not 1 <= wrench.size <= 6:
                    raise ValueError(f"FORCE takes 1 to 6 wrench values, got {wrench.size}")
            arm.set_force(on, wrench)
            return None
        if kind is _NULLMOVE:
            return self._nullmove(op)
        if kind is _TRAJECTORY:
            for mode in op.words:
                if mode in INTERPOLATIONS:
                    arm.interpolation = mode
                elif mode in TIMING_LAWS:
                    arm.timing = mode
                else:
                    raise ValueError(
                        f"unknown TRAJECTORY mode {mode!r}; use one of "
                        + ", ".join(INTERPOLATIONS + TIMING_LAWS)
                    )
            return None
        if kind is _GRIP:
            opening = _scalar(self._eval(op.value), "GRIP")
            if not 0.0 <= opening <= 1.0:  # docs/language.md: 1 opens, 0 closes, between
                raise ValueError(f"GRIP {_num(opening)} is outside [0, 1]: 1 opens, 0 closes")
            arm.grip(opening, op.span)
            return None
        if kind is _DELAY:
            seconds = _scalar(self._eval(op.value), "DELAY")
            if seconds < 0 or not math.isfinite(seconds):
                raise ValueError(f"DELAY needs a time >= 0 in seconds, got {seconds}")
            arm.hold_current_goal()
            return arm.time + seconds - 0.5 * arm.backend.dt
        raise TypeError(f"unknown operation {kind}")

    def _label_target(self, op: Op) -> int:
        if op.target is None:
            raise LookupError(f"label {op.label!r} is not defined")
        return op.target

    def _move(self, goal: np.ndarray) -> None:
        """Start a Cartesian motion. Its plan (the line checked, the self-motion searched
        before a refusal) is matrol's own bounded work, not the program's: the escape
        watchdog does not count it (on a loaded machine a refused line takes seconds)."""
        with exempt():
            self.arm.move(goal)

    def _pose(self, code: CodeType) -> np.ndarray:
        return frame_to_pose(self._eval(code))

    def _for_init(self, op: Op):
        stop_c, step_c = op.extra, op.step
        start = self._eval(op.value)
        if stop_c is None:  # FOR v = <vector or range>
            values = np.atleast_1d(np.asarray(start)).ravel()
            if values.size == 0:
                return op.target
            self._loops[op.slot] = [values, 0]
            self.ns[op.name] = values[0].item()
            return None
        stop = _scalar(self._eval(stop_c), "FOR limit")
        step = 1 if step_c is None else _scalar(self._eval(step_c), "FOR step")
        start = _scalar(start, "FOR start")
        if step == 0:
            raise ValueError("FOR STEP must not be 0")
        if (step > 0 and start > stop) or (step < 0 and start < stop):
            return op.target
        self._loops[op.slot] = [start, stop, step]
        self.ns[op.name] = _num(start)
        return None

    def _for_next(self, op: Op):
        state = self._loops.get(op.slot)
        if state is None:
            raise LookupError("NEXT reached without its FOR (did a GOTO jump into the loop?)")
        if len(state) == 2:
            values, i = state
            i += 1
            if i >= values.size:
                del self._loops[op.slot]
                return None
            state[1] = i
            self.ns[op.name] = values[i].item()
            return op.target
        current, stop, step = state
        current = _num(self.ns.get(op.name, current)) + step
        if (step > 0 and current > stop + 1e-12) or (step < 0 and current < stop - 1e-12):
            del self._loops[op.slot]
            return None
        state[0] = current
        self.ns[op.name] = _num(current)
        return op.target

    def _nullmove(self, op: Op):
        arm = self.arm
        if op.value is None:
            arm.null_move(None, None)
            return None
        first = self._eval(op.value)
        n = arm.model.nq
        if op.extra is None:
            posture = _vector(first, (n,), "NULLMOVE posture")
            arm.null_move(None, posture)
            return _WAIT
        joint = _scalar(first, "NULLMOVE joint")
        if joint != int(joint) or not 1 <= joint <= n:
            raise ValueError(f"NULLMOVE joint must be 1..{n}, got {joint:g}")
        arm.null_move(int(joint) - 1, _scalar(self._eval(op.extra), "NULLMOVE angle"))
        return _WAIT

    # --- errors ------------------------------------------------------------------------

    def _error(self, op: Op, exc: BaseException) -> ProgramError:
        span = op.span
        message = _describe(exc)
        kind = "motion" if isinstance(exc, MotionError) else "runtime"
        if op.kind is OpKind.ESCAPE:
            span = self.escape_span(exc) or span
            message = f"in `!` escape: {type(exc).__name__}: {exc}"
        if isinstance(exc, ProgramAbort):  # error('...'): the program's words, as written
            message = str(exc)
        if isinstance(exc, SystemExit):
            message = "exit() would end matrol: end the program with STOP"
            if op.kind is OpKind.ESCAPE:
                message = "in `!` escape: " + message
        diag = Diagnostic(Severity.ERROR, "R001", message, span)
        return ProgramError(diag, kind)


# The kinds as module globals: _execute tests them in turn for every statement, and a
# global is read faster than an Enum class's attribute (straight-line code ran 13%
# slower with `OpKind.X` than with the string kinds before; as fast with these).
_ESCAPE, _JUMP_IF_FALSE, _ASSIGN = OpKind.ESCAPE, OpKind.JUMP_IF_FALSE, OpKind.ASSIGN
_MOVE, _JUMP, _EVAL = OpKind.MOVE, OpKind.JUMP, OpKind.EVAL
_FOR_INIT, _FOR_NEXT, _GOTO = OpKind.FOR_INIT, OpKind.FOR_NEXT, OpKind.GOTO
_GOSUB, _RETURN, _END = OpKind.GOSUB, OpKind.RETURN, OpKind.END
_FRAME, _GLOBAL, _INDEX_ASSIGN = OpKind.FRAME, OpKind.GLOBAL, OpKind.INDEX_ASSIGN
_APPRO, _DEPART, _TDEPART = OpKind.APPRO, OpKind.DEPART, OpKind.TDEPART
_SPEED, _ACC, _FORCE = OpKind.SPEED, OpKind.ACC, OpKind.FORCE
_NULLMOVE, _TRAJECTORY, _GRIP = OpKind.NULLMOVE, OpKind.TRAJECTORY, OpKind.GRIP
_DELAY = OpKind.DELAY


class _Wait:
    """Sentinel: block until the arm is idle."""


_WAIT = _Wait()


def _escape_lineno(exc: BaseException, filename: str) -> int | None:
    line = None
    for frame in traceback.extract_tb(exc.__traceback__):
        if frame.filename == filename:
            line = frame.lineno
    return line


def _describe(exc: Exception) -> str:
    if isinstance(exc, NameError):
        name = getattr(exc, "name", None)
        return f"undefined variable '{name}'" if name else str(exc)
    if isinstance(exc, (MotionError, MatrolTypeError, LookupError, ValueError)):
        return str(exc).strip("'\"")
    if isinstance(exc, ZeroDivisionError):
        return "division by zero"
    return f"{type(exc).__name__}: {exc}"


def _num(x: float) -> int | float:
    return int(x) if float(x).is_integer() else float(x)


def _scalar(value: object, what: str) -> float:
    if isinstance(value, np.ndarray):
        if value.size != 1:
            raise MatrolTypeError(f"{what} needs a number, got {value.size} values")
        value = value.item()
    if isinstance(value, (str, bytes)) or not isinstance(value, (int, float, np.number, bool)):
        raise MatrolTypeError(f"{what} needs a number, got {type(value).__name__}")
    return float(value)


def _vector(value: object, sizes: tuple[int, ...], what: str) -> np.ndarray:
    if isinstance(value, str):
        raise MatrolTypeError(f"{what} needs numbers, got a string")
    v = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    if v.size not in sizes:
        want = " or ".join(str(s) for s in sizes)
        raise MatrolTypeError(f"{what} needs {want} values, got {v.size}")
    return v
