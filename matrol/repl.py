"""`matrol repl`: type MatRoL, watch the robot move.

`ReplSession` is the engine. It builds its world as `matrol run` does, through the
composition root (`matrol.session.build_run` of a RunSpec with an empty program): the
same backend and scene, the wrist camera and every vision builtin on mujoco. Then every
input runs at once, as a small program on that one live robot (`Run.load`), sharing the
frames, GLOBALs and variables of the inputs before it; `:run FILE` runs a whole program
so. Procedures loaded with `:load FILE` stay callable with GOSUB. The simulated clock is
paced to the wall clock by a tick hook (unless `realtime=False`), so a MOVE takes as long
as it would on the robot and Ctrl-C can interrupt it: the arm brakes smoothly (the run's
own stop) and the session goes on.

`run_prompt` is the terminal front end (prompt_toolkit): history, completion of
keywords, frames, labels and variables, MatRoL highlighting, and multi-line blocks
(REPEAT ... UNTIL, IF ... ENDIF, FOR ... NEXT, `!` blocks ending in `:`) with a
continuation prompt.

Several robots (`matrol repl --robots 2`, or `--scene pair` on mujoco: docs/multi.md):
the cell is built as `matrol run` builds it for several programs, and the typed
statements drive one robot at a time, robot 1 first; `:robot N` chooses another. Each
robot keeps its own variables and frames; GLOBALs are shared, as between programs.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

from matrol.geometry.pose import pose_to_frame
from matrol.language import ast
from matrol.language.diagnostics import Diagnostic, MatrolError
from matrol.language.loader import load_program
from matrol.language.parser import KEYWORDS, parse
from matrol.runtime.interpreter import Interpreter
from matrol.runtime.values import show_value
from matrol.session import RunSpec, build_run

HELP = """\
Type MatRoL statements; each runs at once on the robot. Blocks (REPEAT ... UNTIL,
IF ... ENDIF, FOR ... NEXT) continue until closed; a `!` line ending in `:` starts a
Python block that ends with an empty line. Ctrl-C stops a motion; Ctrl-D quits.

  :help          this text
  :state         time, joints, TCP pose, gripper, speed settings, servo errors
  :frames        the frames defined so far
  :load FILE     make FILE's procedures (LABEL ... RETURN) callable with GOSUB
  :run FILE      run FILE on this robot, sharing frames and variables
  :reset         a new robot and cell as at the start, frames and variables cleared
  :robot [N]     which robot the typed statements drive (with several robots)
  :quit          leave (also Ctrl-D)
"""


VALUE = "__repl_value"
"""Where an input that is an expression leaves its value to be shown."""


def _as_expression(text: str, name: str, parsed: ast.Program | None = None):
    """An input that is one expression (`x`, `HERE`, `x(2)`, `robot.tcp`) as the program
    `VALUE = <expression>`, spans as typed; None if it is not one. A call statement
    (`print(1)`, `x(2)`) counts: its value is shown unless it is None."""
    if parsed is not None:
        if len(parsed.body) == 1 and isinstance(parsed.body[0], ast.CallStmt):
            call = parsed.body[0]
            return ast.Program(name, parsed.source, [ast.Assign(call.span, VALUE, call.call)])
        return None
    if "\n" in text.strip():
        return None
    prefix = f"{VALUE} = "
    try:
        program = parse(prefix + text + "\n", name)
    except MatrolError:
        return None
    if len(program.body) != 1 or not isinstance(program.body[0], ast.Assign):
        return None
    stmt = program.body[0]
    _shift(stmt.value, -len(prefix))
    stmt.span = stmt.value.span
    return ast.Program(name, text + "\n", [stmt])


def _shift(expr: ast.Expr, cols: int) -> None:
    """Move an expression's spans (all on line 1) by `cols` columns, in place."""
    s = expr.span
    expr.span = ast.Span(s.path, s.line, s.col + cols, s.end_line, s.end_col + cols)
    for child in ast.child_expressions(expr):
        _shift(child, cols)


class _Pace:
    """A tick hook that holds simulated time back to the wall clock (from `restart`)."""

    def __init__(self) -> None:
        self.restart(0.0)

    def restart(self, t_sim: float) -> None:
        self._t_sim = t_sim
        self._t_wall = time.perf_counter()

    def __call__(self, state) -> None:
        ahead = (state.t - self._t_sim) - (time.perf_counter() - self._t_wall)
        if ahead > 0.005:
            time.sleep(ahead)


class _StatusLine:
    """A tick hook keeping one line on the terminal up to date while a motion runs:
    time, statement, TCP and the servo's error, about ten times a second of wall time;
    `clear()` when the input is done."""

    def __init__(self, stream) -> None:
        self._stream = stream
        self._next = 0.0
        self.shown = False

    def __call__(self, state) -> None:
        now = time.perf_counter()
        if now < self._next:
            return
        self._next = now + 0.1
        from matrol.live import servo_errors

        tcp = " ".join(f"{v:+.3f}" for v in state.tcp[:3])
        text = (f"t {state.t:7.3f} s  {state.span.path}:{state.span.line}  tcp [{tcp}]  "
                f"servo {servo_errors(state)}")  # fmt: skip
        self._stream.write("\r" + text + "\x1b[K")
        self._stream.flush()
        self.shown = True

    def restart(self) -> None:
        """A new input: the line appears only if it runs longer than 0.3 s."""
        self._next = time.perf_counter() + 0.3

    def clear(self) -> None:
        if self.shown:
            self._stream.write("\r\x1b[K")
            self._stream.flush()
            self.shown = False


class ReplSession:
    """A live robot and a namespace that every input runs against."""

    def __init__(
        self,
        spec: RunSpec | None = None,
        realtime: bool = True,
        out: Callable[[str], None] = print,
        status=None,
    ) -> None:
        """`spec` names the robot and its cell (its program and outputs are ignored); a
        UsageError for a bad one comes from here, before the prompt."""
        from dataclasses import replace

        base = spec or RunSpec()
        self.spec = replace(base, program="<repl>", source="", includes={}, report=None,
                            log=None, plot=None, record=None, max_time=None)  # fmt: skip
        self.realtime = realtime
        self.out = out
        self._status_stream = status
        """Where the one-line status goes while a motion runs (a terminal), or None."""
        self.session = None
        self._start()

    def _start(self) -> None:
        if self.session is not None:
            self.session.close()
        self.session = build_run(self.spec, lint=False)
        self.run = self.session.run
        from matrol.robots.backend import Parking

        own_clock = isinstance(self.run.backend, Parking)  # a linked robot paces itself
        self._pace = _Pace() if self.realtime and not own_clock else None
        if self._pace is not None:
            self.run.scheduler.add_hook(self._pace)
        self._status = None if self._status_stream is None else _StatusLine(self._status_stream)
        if self._status is not None:
            self._add_hooks(self._status)
        self.library: list[ast.Stmt] = []  # procedures from :load
        self._library_sources: dict[str, str] = {}
        self.count = 0
        self.robot = 1
        """Which robot (1-based) the typed statements drive (`:robot N`)."""

    def _add_hooks(self, hook) -> None:
        """`hook` on the tick of the robot the statements drive now (whichever it is)."""
        for r in self.run.robots:
            index = r.index

            def mine(state, index=index) -> None:
                if self.robot == index:
                    hook(state)

            r.scheduler.add_hook(hook if len(self.run.robots) == 1 else mine)

    @property
    def current(self):
        """The robot the statements drive (matrol.runtime.runner.Robot)."""
        return self.run.robots[self.robot - 1]

    @property
    def backend(self):
        return self.current.backend

    @property
    def arm(self):
        return self.current.arm

    @property
    def namespace(self) -> dict:
        return self.current.namespace

    @property
    def frames(self) -> dict:
        return self.current.interpreter.frames

    def close(self) -> None:
        self.session.close()

    # --- input ------------------------------------------------------------------------

    @staticmethod
    def needs_more(text: str) -> bool:
        """Whether `text` is an unfinished block the prompt should continue."""
        stripped = text.rstrip()
        if not stripped or stripped.startswith(":"):
            return False
        if stripped.endswith("..."):
            return True
        lines = text.split("\n")
        escape_block = [ln for ln in lines if ln.strip()]
        if escape_block and all(ln.lstrip().startswith("!") for ln in escape_block):
            # A Python block opened with ':' ends with an empty line.
            opened = any(ln.split("%", 1)[0].rstrip().endswith(":") for ln in escape_block)
            return opened and bool(lines[-1].strip())
        try:
            parse(text, "<repl>")
        except MatrolError as exc:
            return any("is never closed" in d.message for d in exc.diagnostics)
        return False

    def handle(self, text: str) -> bool:
        """Run one input (statements or a meta-command). False means quit."""
        stripped = text.strip()
        if not stripped:
            return True
        if stripped.startswith(":"):
            return self._meta(stripped)
        self.count += 1
        program_name = f"<repl {self.count}>"
        try:
            program = parse(text + "\n", program_name)
        except MatrolError as exc:
            program = _as_expression(text, program_name)
            if program is None:
                self._print_diags(exc.diagnostics, {program_name: exc.source})
                return True
        else:
            program = _as_expression(text, program_name, program) or program
        program.sources[program_name] = text + "\n"
        status = self.run_program(program)
        if VALUE in self.namespace:
            value = self.namespace.pop(VALUE)
            if status == "ok" and value is not None:
                self.out(show_value(value))
        return True

    # --- running ----------------------------------------------------------------------

    def run_program(self, program: ast.Program) -> str:
        """Run `program` (plus the :load-ed procedures) to its end on the live robot: the
        status, "ok", "error" or "interrupted"; an error is printed at its line."""
        if self.library:
            end = ast.EndStmt(ast.Span(program.path, 1, 1, 1, 1))
            program.body = [*program.body, end, *self.library]
        previous = self.current.interpreter
        try:
            interp = Interpreter(program, self.arm, self.namespace, previous.frames,
                                 previous.global_names)  # fmt: skip
        except MatrolError as exc:
            self._print_diags(exc.diagnostics, program.sources)
            return "error"
        self.run.load(interp, self.robot)
        if self._pace is not None:
            self._pace.restart(self.backend.time)
        if self._status is not None:
            self._status.restart()
        try:
            status = self.run.execute()
            self.session.settle()
        finally:
            if self._status is not None:
                self._status.clear()
        self._print_diags(self.run.warnings, program.sources)
        if self.run.error is not None:
            self._print_diags([self.run.error], program.sources)
        elif status == "interrupted":
            self.out("interrupted: the robot braked to a stop")
        return status

    # --- meta-commands ----------------------------------------------------------------

    def _meta(self, text: str) -> bool:
        cmd, _, arg = text.partition(" ")
        arg = arg.strip()
        if cmd in (":quit", ":q", ":exit"):
            return False
        if cmd == ":help":
            self.out(HELP.rstrip())
        elif cmd == ":state":
            self.out(self.state())
        elif cmd == ":frames":
            if not self.frames:
                self.out("no frames defined")
            for key, pose in self.frames.items():
                self.out(f"FRAME {key} = [{' '.join(f'{v:.4f}' for v in pose)}]")
        elif cmd in (":load", ":run"):
            if not arg:
                self.out(f"{cmd} needs a file name")
                return True
            try:
                program = load_program(Path(arg).expanduser())
            except MatrolError as exc:
                d = exc.diagnostics[0] if exc.diagnostics else None
                self._print_diags(exc.diagnostics, {d.span.path: exc.source} if d else {})
                return True
            if cmd == ":load":
                self.library.extend(program.body)
                self._library_sources.update(program.sources)
                labels = [s.name for s in program.body if isinstance(s, ast.Label)]
                self.out(f"loaded {arg}: " + (", ".join(labels) or "no labels"))
            else:
                self.out(f"{arg}: {self.run_program(program)}")
        elif cmd == ":reset":
            self._start()
            self.out("robot back at its start; frames and variables cleared")
        elif cmd == ":robot":
            self._choose_robot(arg)
        else:
            self.out(f"unknown command {cmd}; :help lists them")
        return True

    def _choose_robot(self, arg: str) -> None:
        n = len(self.run.robots)
        if not arg:
            self.out(f"statements drive robot {self.robot} of {n}")
            return
        if not (arg.isdigit() and 1 <= int(arg) <= n):
            self.out(f":robot takes a robot number from 1 to {n}, got {arg!r}")
            return
        self.robot = int(arg)
        self.out(f"statements drive robot {self.robot} of {n}")

    def state(self) -> str:
        b, arm = self.backend, self.arm
        tcp = pose_to_frame(arm.here())
        text = (
            f"t = {b.time:.3f} s   backend {b.name}"
            + (
                f"   robot {self.robot} of {len(self.run.robots)}"
                if len(self.run.robots) > 1
                else ""
            )
            + "\n"
            f"q   = [{' '.join(f'{v:+.3f}' for v in b.q)}] rad\n"
            f"tcp = [{' '.join(f'{v:+.4f}' for v in tcp)}]\n"
            f"gripper {b.gripper:g}   SPEED {arm.speed:g}   ACC {arm.acc:g}   "
            f"TRAJECTORY {arm.interpolation} {arm.timing}   FORCE {'on' if arm.force_on else 'off'}"
        )
        vision = self.current.vision
        errors = None if vision is None else vision.last_errors()
        if errors is not None:
            ex, ey = errors
            text += (f"\nservo {vision.episode.pattern}: {ex * 1000:.1f} mm, "
                     f"{math.degrees(ey):.1f} deg")  # fmt: skip
        return text

    def completions(self) -> list[str]:
        """Words the prompt offers: keywords, frames, labels, variables, builtins."""
        names = {k.upper() for k in KEYWORDS}
        names |= {str(k) for k in self.frames if isinstance(k, str)}
        names |= {s.name for s in self.library if isinstance(s, ast.Label)}
        names |= {n for n in self.namespace if not n.startswith("_")}
        names |= {":help", ":state", ":frames", ":load", ":run", ":reset", ":robot", ":quit"}
        return sorted(names)

    def _print_diags(self, diagnostics: list[Diagnostic], sources: dict[str, str]) -> None:
        for d in diagnostics:
            text = sources.get(d.span.path, self._library_sources.get(d.span.path))
            self.out(d.render(text))


def run_prompt(session: ReplSession, history: Path | None = None) -> int:
    """The interactive loop on a terminal (prompt_toolkit)."""
    from prompt_toolkit import PromptSession
    from prompt_toolkit.completion import Completer, Completion
    from prompt_toolkit.history import FileHistory, InMemoryHistory
    from prompt_toolkit.key_binding import KeyBindings
    from prompt_toolkit.lexers import PygmentsLexer

    from matrol.language.highlight import MatrolLexer

    class _Words(Completer):
        def get_completions(self, document, complete_event):
            word = document.get_word_before_cursor(WORD=False)
            if not word:
                return
            for candidate in session.completions():
                if candidate.lower().startswith(word.lower()):
                    yield Completion(candidate, start_position=-len(word))

    keys = KeyBindings()

    @keys.add("enter")
    def _enter(event) -> None:
        buffer = event.current_buffer
        if session.needs_more(buffer.text):
            buffer.insert_text("\n")
        else:
            buffer.validate_and_handle()

    prompt = PromptSession(
        history=FileHistory(str(history)) if history else InMemoryHistory(),
        lexer=PygmentsLexer(MatrolLexer),
        completer=_Words(),
        key_bindings=keys,
        multiline=True,
        prompt_continuation=lambda width, line_number, is_soft_wrap: "...".rjust(width - 1) + " ",
    )
    session.out(f"matrol repl on the {session.backend.name} backend; :help for help")
    while True:
        try:
            several = len(session.run.robots) > 1
            text = prompt.prompt(f"matrol[{session.robot}]> " if several else "matrol> ")
        except KeyboardInterrupt:
            continue
        except EOFError:
            return 0
        if not session.handle(text):
            return 0
