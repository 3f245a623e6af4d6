"""The composition root: `build_run(spec)` puts a run together from a RunSpec.

Every front end builds its runs here, so that they all get the same world: `matrol run`,
the REPL (incrementally, one input after another on one live robot), and what comes next
(graded lab runs, batch workers, the robot link, the debug adapter). In order:

1. `check(spec)`: every option's range, the choices, the output paths (spec.py);
2. the program is read and parsed with its INCLUDEs (`spec.includes` first), and
   linted; a program with lint errors is refused (`ProgramRefused`, and the report is
   written: status "error", `error.kind` "lint");
3. what needs the program: `--set` names must be GLOBALs of it and their values MatRoL
   constants or plain words; the program's `% matrol run:` line states its scene;
   scene "placed" reads the program's `FRAME cube_X = [...]`;
4. the backend (`matrol.robots.create_backend`), the runtime `Run` (arm, namespace,
   interpreter, scheduler), the vision session where the backend has a wrist camera,
   and the tick hooks for the outputs: the CSV log and the recorder.

`Session.execute()` runs it and returns the RunReport, which it writes (--report) and
draws (--plot) whatever the outcome. Every problem found before the first tick is a
`UsageError` (one line, exit code 2); nothing has moved then.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import tempfile
from dataclasses import dataclass
from pathlib import Path

from matrol.language import ast
from matrol.language.diagnostics import Diagnostic, MatrolError
from matrol.session.report import RunReport, of_run, refused
from matrol.session.spec import RunSpec, UsageError, check, link_address, record_options

DEFAULT_SEED = 0
"""The seed of a run that names none (the scene's default too)."""
PLOT_LOG_HZ = 200
"""Rows per simulated second of the log `--plot` draws from when there is no --log."""

STATED_OPTIONS = re.compile(r"^%\s*matrol run:(.*)$")
PLAIN_WORD = re.compile(r"^[A-Za-z_][A-Za-z0-9_ ]*$")
"""A --set value that is text as it stands (`--set word=MATROL`)."""


class ProgramRefused(Exception):
    """The program has syntax or lint errors: it did not run (exit code 1). `report` is
    the refusal's RunReport (already written where the spec asked)."""

    def __init__(self, diagnostics: list[Diagnostic], sources: dict[str, str], report: RunReport):
        super().__init__(diagnostics[0].message if diagnostics else "refused")
        self.diagnostics = diagnostics
        self.sources = sources
        self.report = report


@dataclass
class Prepared:
    """A checked spec with its program, before anything is built."""

    spec: RunSpec
    program: ast.Program
    diagnostics: list[Diagnostic]
    """Lint's findings (warnings only: errors refuse the program)."""
    globals: dict[str, object]
    backend_options: dict
    programs: list[ast.Program] | None = None
    """Every robot's program, in order (`program` is the first); None: `program` alone."""

    def all_programs(self) -> list[ast.Program]:
        return self.programs or [self.program]


def prepare(spec: RunSpec, *, lint: bool = True) -> Prepared:
    """Steps 1 to 3 of the module docstring: UsageError or ProgramRefused, or the
    program ready to be built."""
    from matrol.language.lint import lint as lint_program
    from matrol.language.loader import load_program, read_source

    check(spec)
    loaded: dict[str, ast.Program] = {}  # each distinct program once (--robots N copies)
    diagnostics: list[Diagnostic] = []
    sources: dict[str, str] = {}
    for path in spec.program_paths():
        if path in loaded:
            continue
        try:
            source = spec.source if path == spec.program else spec.includes.get(path)
            source = read_source(path) if source is None else source
        except MatrolError as exc:
            raise UsageError(exc.diagnostics[0].message) from None
        try:
            program = load_program(path, source, spec.includes)
        except MatrolError as exc:
            sources = {path: source}
            if exc.source is not None and exc.diagnostics:
                sources.setdefault(exc.diagnostics[0].span.path, exc.source)
            _refuse(spec, exc.diagnostics, sources)
        loaded[path] = program
        sources.update(program.sources)
        diagnostics += lint_program(program) if lint else []
    if lint and len(loaded) > 1:
        from matrol.language.multi import lint_together

        diagnostics += lint_together(list(loaded.values()))
    if any(d.is_error for d in diagnostics):
        _refuse(spec, diagnostics, sources)
    programs = [loaded[path] for path in spec.program_paths()]
    program = programs[0]
    globals_ = stated_globals(programs, spec.set)
    return Prepared(spec, program, diagnostics, globals_, backend_options(spec, program),
                    programs if len(programs) > 1 else None)  # fmt: skip


def _refuse(spec: RunSpec, diagnostics: list[Diagnostic], sources: dict[str, str]):
    report = refused(spec.program, diagnostics, spec.to_json())
    if spec.report:
        report.write(spec.report)
    raise ProgramRefused(diagnostics, sources, report)


def build_run(spec: RunSpec, *, backend=None, lint: bool = True) -> Session:
    """The run `spec` describes, ready to execute. `backend` replaces the one the spec
    names (a test's instrumented backend; later a robot link). UsageError for a bad
    spec, ProgramRefused for a program with errors; both before anything moves."""
    return Session(prepare(spec, lint=lint), backend)


class Session:
    """A run built from a RunSpec: the runtime Run with its backend, vision session and
    output hooks. `execute()` once; `close()` (which `execute` does) frees the backend."""

    def __init__(self, prepared: Prepared, backend=None) -> None:
        from matrol.runtime.runner import Run, RunOptions
        from matrol.session import contact, grasps
        from matrol.vision.session import attach

        spec = self.spec = prepared.spec
        self.program = prepared.program
        self.programs = prepared.all_programs()
        self.diagnostics = prepared.diagnostics
        if backend is None:
            backend = _create_world(spec, prepared.backend_options, len(self.programs))
        # One seed for everything random in a run (the cell, the camera's noise and drops),
        # 0 when none is given: the same command gives the same run, every time.
        seed = DEFAULT_SEED if spec.seed is None else spec.seed
        options = RunOptions(
            max_time=spec.max_time,
            globals=prepared.globals,
            seed=seed,
            escape_timeout=spec.escape_timeout,
            max_wall=spec.max_wall,
            stall_timeout=spec.stall_timeout,
        )
        try:
            self.run = run = Run(self.programs, backend, options)
        except BaseException:
            backend.close()
            raise
        self.world = run.world
        self.backend = run.backend
        """The first robot's backend (the only one of a run of one)."""
        try:
            link = None if spec.vision is None else _connect_tracker(spec, run)
        except BaseException:
            self.world.close()
            raise
        # Each robot its own camera, grasp watch and force-contact watch, on its own hooks.
        for robot in run.robots:
            robot.vision = attach(robot, spec.camera_rate, spec.camera_noise, seed,
                                  drop=spec.camera_drop, occlude=spec.camera_occlude,
                                  link=link)  # fmt: skip
        run.vision = run.robots[0].vision
        self._grasps = [grasps.install(r) for r in run.robots]  # "grasps", W301
        self._contacts = [contact.install(r) for r in run.robots]  # W302
        self._logs: list = []
        self._log_path = None if spec.log is None else Path(spec.log)
        self._temporary_log = False
        self.recorder = None
        try:
            if spec.plot is not None and self._log_path is None:
                handle, name = tempfile.mkstemp(prefix="matrol-", suffix=".csv")
                os.close(handle)
                self._log_path, self._temporary_log = Path(name), True
            if self._log_path is not None:
                self._open_logs()
            if spec.record is not None:
                from matrol.record import Recorder, RecordError

                try:
                    self.recorder = Recorder(run, Path(spec.record), **record_options(spec))
                except RecordError as exc:
                    raise UsageError(str(exc)) from None
        except BaseException:
            self.close()
            raise
        self.report: RunReport | None = None

    def log_paths(self) -> list[Path]:
        """Where each robot's CSV log goes: --log FILE.csv for a run of one; FILE.1.csv,
        FILE.2.csv, ... for several robots (also the plot's temporary logs)."""
        return self._per_robot(self._log_path)

    def plot_paths(self) -> list[Path]:
        """Where each robot's --plot figure goes, named as the logs are."""
        return self._per_robot(None if self.spec.plot is None else Path(self.spec.plot))

    def _per_robot(self, path: Path | None) -> list[Path]:
        if path is None:
            return []
        if len(self.run.robots) == 1:
            return [path]
        return [path.with_name(f"{path.stem}.{r.index}{path.suffix}") for r in self.run.robots]

    def _open_logs(self) -> None:
        from matrol.session.log import CsvLog

        spec = self.spec
        every = spec.log_every
        if self._temporary_log:
            every = max(1, round(spec.rate / PLOT_LOG_HZ))
        for robot, path in zip(self.run.robots, self.log_paths(), strict=False):
            backend = robot.backend
            about = {"backend": backend.name, "rate_hz": f"{1.0 / backend.dt:g}",
                     "program": Path(robot.program.path).name.replace(" ", "_")}  # fmt: skip
            if len(self.run.robots) > 1:
                about["robot_index"] = str(robot.index)
            try:
                log = CsvLog(path, backend.model.name, backend.model.nq, every, about)
            except OSError as exc:
                raise UsageError(f"--log: cannot write {path}: {exc.strerror}") from None
            self._logs.append(log)
            robot.scheduler.add_hook(log)

    # --- what the run holds ---------------------------------------------------------------

    @property
    def arm(self):
        return self.run.arm

    @property
    def interpreter(self):
        return self.run.interpreter

    @property
    def scheduler(self):
        return self.run.scheduler

    @property
    def namespace(self) -> dict:
        return self.run.namespace

    @property
    def vision(self):
        return self.run.vision

    @property
    def ticks(self) -> int:
        return self.run.ticks

    @property
    def status(self) -> str:
        return self.run.status

    @property
    def error(self):
        """The run's error diagnostic (None unless the status is "error")."""
        return self.run.error

    # --- running ------------------------------------------------------------------------

    def execute(self) -> str:
        """Run to the end, close the outputs and the backend, and write the report the
        spec asks for, whatever the outcome; the status ("ok", "error", "interrupted").
        `report` holds the RunReport then."""
        try:
            self.run.execute()
        finally:
            self._close_outputs()
            try:
                self.settle()
                self.report = of_run(self.run, self.diagnostics, self.spec.to_json(), self._grasps)
            finally:
                self.close()
        if self.spec.report:
            self.report.write(self.spec.report)
        return self.run.status

    def settle(self) -> None:
        """Decide what the watches were still waiting for (a motion's contact), as a
        program's end does; the REPL calls it after each input."""
        for watch in self._contacts:
            if watch is not None:
                watch.finish()

    def write_plot(self) -> list[Path]:
        """--plot, a figure per robot from its log (after execute): the files written
        (plot_paths); PlotError says what went wrong."""
        if self.spec.plot is None:
            return []
        from matrol.plot import plot_log, read_log

        written = []
        try:
            for robot, log, out in zip(self.run.robots, self.log_paths(), self.plot_paths(),
                                       strict=True):  # fmt: skip
                episodes = robot.vision.episodes if robot.vision is not None else None
                plot_log(read_log(log), out, episodes)
                written.append(out)
        finally:
            if self._temporary_log:
                for path in {self._log_path, *self.log_paths()}:
                    path.unlink(missing_ok=True)
        return written

    def _close_outputs(self) -> None:
        for log in self._logs:
            log.close()
        self._logs.clear()
        if self.recorder is not None:
            self.recorder.close()

    def close(self) -> None:
        """Free the outputs and the world (renderers, viewer); again: nothing."""
        self._close_outputs()
        for robot in self.run.robots:
            if robot.vision is not None:
                robot.vision.close()
        self.world.close()


def _create_world(spec: RunSpec, options: dict, n: int):
    """The run's backend (one robot), or a World of `n` arms (robots.create_world)."""
    if n == 1:
        return _create_backend(spec, options)
    from matrol.robots import create_world

    try:
        return create_world(spec.backend, n, rate_hz=spec.rate, **options)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _create_backend(spec: RunSpec, options: dict):
    from matrol.robots import create_backend

    address = link_address(spec.backend)
    if address is not None:
        return _connect_link(spec, address)
    try:
        return create_backend(spec.backend, rate_hz=spec.rate, **options)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _connect_link(spec: RunSpec, address: str):
    """A RemoteBackend in session with the robot server at `address` (docs/links.md)."""
    from matrol.links.keys import KeyFileError, load_key
    from matrol.links.remote import LinkRefused, RemoteBackend
    from matrol.links.server import is_loopback
    from matrol.robots.model import RobotModel

    try:
        key = load_key(spec.key_file)
    except KeyFileError as exc:
        raise UsageError(str(exc)) from None
    host = address.rpartition(":")[0]
    if key is None and not is_loopback(host):
        raise UsageError(
            f"{spec.backend}: a link beyond this machine needs a key (--key-file FILE or "
            "MATROL_LINK_KEY; `matrol keygen FILE` makes one)"
        )
    backend = RemoteBackend(RobotModel.load(), address, key, clear_fault=spec.clear_fault)
    try:
        backend.connect()
    except LinkRefused as exc:
        backend.close()
        raise UsageError(str(exc)) from None
    return backend


def _connect_tracker(spec: RunSpec, run):
    """A LinkTracker in session with the marker tracker at spec.vision, under the link's
    key (docs/links.md); its capture times map through a robot link's clock origin."""
    from matrol.links.keys import KeyFileError, load_key
    from matrol.links.remote_vision import LinkTracker, TrackerRefused
    from matrol.links.server import is_loopback
    from matrol.robots import markers

    address = link_address(spec.vision)
    try:
        key = load_key(spec.key_file)
    except KeyFileError as exc:
        raise UsageError(str(exc)) from None
    if key is None and not is_loopback(address.rpartition(":")[0]):
        raise UsageError(
            f"--vision {spec.vision}: a tracker beyond this machine needs a key (--key-file "
            "FILE or MATROL_LINK_KEY; `matrol keygen FILE` makes one)"
        )
    backend = run.backend
    origin = None
    if hasattr(type(backend), "clock_origin"):  # a robot link: STATE times are its clock

        def origin() -> float:
            return backend.clock_origin

    try:
        link = LinkTracker(address, key, markers.marker_id, run.arm.here, clock_origin=origin)
    except TrackerRefused as exc:
        raise UsageError(str(exc)) from None
    try:
        link.connect()
    except TrackerRefused as exc:
        link.close()
        raise UsageError(str(exc)) from None
    return link


# --- what needs the program ------------------------------------------------------------


def global_names(program: ast.Program) -> list[str]:
    """The names the program (with its INCLUDEd files) declares GLOBAL, in order."""
    names: list[str] = []
    for stmt in ast.walk_statements(program.body):
        if isinstance(stmt, ast.Global):
            names.extend(n for n in stmt.names if n not in names)
    return names


def stated_globals(
    program: ast.Program | list[ast.Program], given: dict[str, object]
) -> dict[str, object]:
    """--set NAME=VALUE, checked: each NAME a GLOBAL of the program (of one of several),
    each VALUE a MatRoL constant, a plain word (text), or a JSON value given through the
    Python API."""
    programs = program if isinstance(program, list) else [program]
    declared: list[str] = []
    for p in programs:
        declared += [n for n in global_names(p) if n not in declared]
    out = {}
    for name, value in given.items():
        if name not in declared:
            listed = ", ".join(declared) if declared else "none"
            which = " nor ".join(dict.fromkeys(p.path for p in programs))
            raise UsageError(
                f"--set {name}: {which} declares no GLOBAL {name} "
                f"({'its' if len(programs) == 1 else 'their'} GLOBALs: {listed}); a program "
                "reads --set values through GLOBAL"
            )
        out[name] = parse_value(name, value) if isinstance(value, str) else _json_value(value)
    return out


def _json_value(value: object) -> object:
    import numpy as np

    if isinstance(value, (list, tuple)):
        return np.asarray(value, dtype=float)
    return value


def parse_value(name: str, text: str) -> object:
    """A --set VALUE: a MatRoL constant ([1 2 3], 0.5, 'a b', [1 2; 3 4]) as its value; a
    plain word (letters, digits, _ and blanks, not starting with a digit) as text; else
    UsageError."""
    value = constant(text)
    if value is not _NOT_CONSTANT:
        return value
    if PLAIN_WORD.match(text.strip()):
        return text
    raise UsageError(
        f"--set {name}={text}: not a MatRoL constant; write a number (0.5), a vector "
        "([1 2 3]), a matrix ([1 2; 3 4]), quoted text ('a b') or a plain word"
    )


_NOT_CONSTANT = object()


def constant(text: str) -> object:
    """The value of `text` if it is a MatRoL constant expression, else _NOT_CONSTANT."""
    from matrol.language.parser import parse

    try:
        program = parse(f"__value = {text}\n", "--set")
    except MatrolError:
        return _NOT_CONSTANT
    stmt = program.body[0] if len(program.body) == 1 else None
    if not isinstance(stmt, ast.Assign):
        return _NOT_CONSTANT
    return constant_expr(stmt.value)


def _names_in(expr: ast.Expr) -> bool:
    """Whether `expr` refers to a name, a call or HERE (then it is no constant)."""
    if isinstance(expr, (ast.Name, ast.Here, ast.FrameRef, ast.Call, ast.Attribute)):
        return True
    return any(_names_in(e) for e in ast.child_expressions(expr))


def stated_scene_options(program: ast.Program) -> dict:
    """The simulated cell a program asks for on a `% matrol run: --scene word [--cubes
    LETTERS] [--start POSTURE]` line among its leading comments: {"scene": ..., "cubes":
    ..., "start": ...} as given."""
    for number, line in enumerate(program.source.split("\n"), start=1):
        text = line.strip()
        if not text:
            continue
        if not text.startswith("%"):
            break
        if m := STATED_OPTIONS.match(text):
            parser = argparse.ArgumentParser(
                prog="% matrol run:", add_help=False, exit_on_error=False
            )
            parser.add_argument("--scene")
            parser.add_argument("--cubes")
            parser.add_argument("--start")
            try:
                stated, rest = parser.parse_known_args(shlex.split(m[1]))
            except (argparse.ArgumentError, ValueError) as exc:
                raise UsageError(f"{program.path}:{number}: {exc}") from None
            if rest:
                raise UsageError(
                    f"{program.path}:{number}: a program may state --scene, --cubes and "
                    f"--start only, not {rest[0]!r}"
                )
            return {k: v for k, v in vars(stated).items() if v is not None}
    return {}


def stated_cube_poses(program: ast.Program, given: dict | None = None) -> dict:
    """Scene "placed": {cube key: pose} from the program's top-level `FRAME cube_KEY = ...`
    (a constant [x y z qw qx qy qz] or 4x4: the cube centre and orientation), with the
    spec's `cube_poses` (`given`) over them."""
    from matrol.geometry.pose import frame_to_pose

    poses = {}
    for stmt in program.body:
        if not (isinstance(stmt, ast.FrameDef) and str(stmt.key).startswith("cube_")):
            continue
        key = str(stmt.key)[len("cube_") :]
        value = constant_expr(stmt.value)
        try:
            if value is _NOT_CONSTANT:
                raise ValueError
            poses[key] = frame_to_pose(value)
        except Exception:  # noqa: BLE001 - any failure means "not a constant pose"
            raise UsageError(
                f"{stmt.span}: FRAME {stmt.key} must be a constant pose "
                "[x y z qw qx qy qz] for scene 'placed'"
            ) from None
    poses.update(given or {})
    if not poses:
        raise UsageError(
            "scene 'placed' puts each cube at a FRAME cube_<LETTER> = [x y z qw qx qy qz] "
            f"of the program, and {program.path} has none"
        )
    return poses


def constant_expr(expr: ast.Expr) -> object:
    """The value of a constant expression of the AST, else _NOT_CONSTANT."""
    from matrol.runtime.compiler import compile_expr
    from matrol.runtime.values import OPERATORS

    if _names_in(expr):
        return _NOT_CONSTANT
    try:
        return eval(compile_expr(expr), dict(OPERATORS))  # noqa: S307 - constants only
    except Exception:  # noqa: BLE001 - 1/0, [1 2; 3]: not a constant
        return _NOT_CONSTANT


def backend_options(spec: RunSpec, program: ast.Program) -> dict:
    """create_backend's options: the spec's scene, seed, cubes, force limit, viewer and
    start, and what the program states on its `% matrol run:` line (the command line
    wins): its scene and cubes when the spec names no scene, on mujoco only (a simulated
    cell); its start on both backends, where the arm starts being the same on every
    backend, unless the spec names another scene than the stated one (the start went
    with that scene); and scene "placed"'s cube poses."""
    stated = stated_scene_options(program)
    with_its_scene = spec.scene is None or stated.get("scene") in (None, spec.scene)
    start = spec.start
    if start is None and with_its_scene and spec.backend in ("kinematic", "mujoco"):
        start = stated.get("start")
    if spec.backend != "mujoco":
        return {} if start is None else {"start": start}
    scene, cubes = spec.scene, spec.cubes
    if spec.scene is None:
        scene = stated.get("scene")
        cubes = cubes or stated.get("cubes")
    seed = DEFAULT_SEED if spec.seed is None else spec.seed
    options = {"scene": scene, "cubes": cubes, "max_force": spec.max_force, "seed": seed,
               "view": spec.view, "start": start}  # fmt: skip
    options = {k: v for k, v in options.items() if v is not None}
    if scene == "placed":
        options["poses"] = stated_cube_poses(program, spec.cube_poses)
    return options
