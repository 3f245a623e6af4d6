"""`matrol repl`: type MatRoL, watch the robot move.

`ReplSession` is the engine: one live robot (backend + arm) and one namespace, on
which every input runs at once as a small program that shares the frames, GLOBALs
and variables of the inputs before it. Procedures loaded with `:load FILE` stay
callable with GOSUB. The simulated clock is paced to the wall clock (unless
`realtime=False`), so a MOVE takes as long as it would on the robot and Ctrl-C can
interrupt it: the arm brakes smoothly and the session goes on.

`run_prompt` is the terminal front end (prompt_toolkit): history, completion of
keywords, frames, labels and variables, MatRoL highlighting, and multi-line blocks
(REPEAT ... UNTIL, IF ... ENDIF, FOR ... NEXT, `!` blocks ending in `:`) with a
continuation prompt.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from matrol.language import ast
from matrol.language.diagnostics import Diagnostic, MatrolError
from matrol.language.loader import load_program
from matrol.language.parser import KEYWORDS, parse
from matrol.motion.arm import Arm
from matrol.motion.pose import pose_to_frame
from matrol.runtime.builtins import make_namespace
from matrol.runtime.interpreter import Interpreter, ProgramError

HELP = """\
Type MatRoL statements; each runs at once on the robot. Blocks (REPEAT ... UNTIL,
IF ... ENDIF, FOR ... NEXT) continue until closed; a `!` line ending in `:` starts a
Python block that ends with an empty line. Ctrl-C stops a motion; Ctrl-D quits.

  :help          this text
  :state         time, joints, TCP pose, gripper, speed settings
  :frames        the frames defined so far
  :load FILE     make FILE's procedures (LABEL ... RETURN) callable with GOSUB
  :run FILE      run FILE on this robot, sharing frames and variables
  :reset         robot back to its start posture, frames and variables cleared
  :quit          leave (also Ctrl-D)
"""

STOP_TIMEOUT_S = 3.0


class ReplSession:
    """A live robot and a namespace that every input runs against."""

    def __init__(
        self,
        backend,
        realtime: bool = True,
        out: Callable[[str], None] = print,
    ) -> None:
        self.backend = backend
        self.realtime = realtime
        self.out = out
        self._q_start = backend.q.copy()  # the scene's start posture (not always home)
        self._reset_state()

    def _reset_state(self) -> None:
        self.backend.reset(self._q_start)
        self.arm = Arm(self.backend)
        self.namespace = make_namespace(self.arm)
        self.frames: dict = {}
        self.global_names: list[str] = []
        self.library: list[ast.Stmt] = []  # procedures from :load
        self.count = 0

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
        try:
            program = parse(text + "\n", f"<repl {self.count}>")
        except MatrolError as exc:
            self._print_diags(exc.diagnostics, exc.source)
            return True
        self.run_program(program)
        return True

    # --- running ----------------------------------------------------------------------

    def run_program(self, program: ast.Program) -> str:
        """Run `program` (plus the :load-ed procedures) to its end on the live robot."""
        if self.library:
            end = ast.EndStmt(ast.Span(program.path, 1, 1, 1, 1))
            program.body = [*program.body, end, *self.library]
        interp = Interpreter(program, self.arm, self.namespace, self.frames, self.global_names)
        coroutine = interp.run()
        backend = self.backend
        t_wall = time.perf_counter()
        t_sim = backend.time
        try:
            while True:
                try:
                    next(coroutine)
                except StopIteration:
                    break
                self.arm.tick()
                if self.realtime:
                    ahead = (backend.time - t_sim) - (time.perf_counter() - t_wall)
                    if ahead > 0.005:
                        time.sleep(ahead)
            return "ok"
        except ProgramError as exc:
            self._stop()
            self._print_diags([exc.diagnostic], program.source)
            return "error"
        except KeyboardInterrupt:
            self._stop()
            self.out("interrupted: the robot braked to a stop")
            return "interrupted"

    def _stop(self) -> None:
        self.arm.stop()
        end = self.backend.time + STOP_TIMEOUT_S
        while self.arm.busy and self.backend.time < end:
            self.arm.tick()
        self.arm.hold_here()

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
                self._print_diags(exc.diagnostics, exc.source)
                return True
            if cmd == ":load":
                self.library.extend(program.body)
                labels = [s.name for s in program.body if isinstance(s, ast.Label)]
                self.out(f"loaded {arg}: " + (", ".join(labels) or "no labels"))
            else:
                self.out(f"{arg}: {self.run_program(program)}")
        elif cmd == ":reset":
            self._reset_state()
            self.out("robot back at its start; frames and variables cleared")
        else:
            self.out(f"unknown command {cmd}; :help lists them")
        return True

    def state(self) -> str:
        b, arm = self.backend, self.arm
        tcp = pose_to_frame(arm.here())
        return (
            f"t = {b.time:.3f} s   backend {b.name}\n"
            f"q   = [{' '.join(f'{v:+.3f}' for v in b.q)}] rad\n"
            f"tcp = [{' '.join(f'{v:+.4f}' for v in tcp)}]\n"
            f"gripper {b.gripper:g}   SPEED {arm.speed:g}   ACC {arm.acc:g}   "
            f"TRAJECTORY {arm.interpolation} {arm.timing}   FORCE {'on' if arm.force_on else 'off'}"
        )

    def completions(self) -> list[str]:
        """Words the prompt offers: keywords, frames, labels, variables, builtins."""
        names = {k.upper() for k in KEYWORDS}
        names |= {str(k) for k in self.frames if isinstance(k, str)}
        names |= {s.name for s in self.library if isinstance(s, ast.Label)}
        names |= {n for n in self.namespace if not n.startswith("_")}
        names |= {":help", ":state", ":frames", ":load", ":run", ":reset", ":quit"}
        return sorted(names)

    def _print_diags(self, diagnostics: list[Diagnostic], source: str | None) -> None:
        for d in diagnostics:
            self.out(d.render(source))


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
        prompt_continuation=lambda width, line_number, is_soft_wrap: "." * (width - 1) + " ",
    )
    session.out(f"matrol repl on the {session.backend.name} backend; :help for help")
    while True:
        try:
            text = prompt.prompt("matrol> ")
        except KeyboardInterrupt:
            continue
        except EOFError:
            return 0
        if not session.handle(text):
            return 0
