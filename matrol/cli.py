"""The `matrol` command line: run, repl and lint.

    matrol run programs/visual_servo.mrl --sim --report run.json
    matrol repl --sim
    matrol lint programs/*.mrl --format json

Exit codes: 0 ok, 1 program error (syntax, lint, runtime), 2 usage error (bad
arguments, unreadable file), 130 interrupted. Heavy libraries (pinocchio, mujoco,
cv2) are imported only by the subcommands that need them, so `--help` stays fast.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import sys
import tempfile
from pathlib import Path

from matrol import __version__

EXIT_OK, EXIT_PROGRAM, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
PLOT_LOG_HZ = 200
"""Rows per simulated second of the log `run --plot` draws from when there is no --log."""

RUN_EXAMPLES = """examples:
  matrol run programs/visual_servo.mrl --sim
  matrol run prog.mrl --backend kinematic --report run.json --log run.csv --log-every 10
  matrol run prog.mrl --set word=MATROL --max-time 60
  matrol run prog.mrl --seed 7 --cubes MATROL --report run.json
  matrol run pick.mrl --scene placed --max-force 40
  matrol run prog.mrl --record run.mp4 --record-inset
"""
REPL_EXAMPLES = """examples:
  matrol repl --sim
  matrol repl --backend kinematic --fast
"""
PLOT_EXAMPLES = """examples:
  matrol run prog.mrl --log run.csv && matrol plot run.csv -o run.png
  matrol plot run.csv -o run.svg
"""
LINT_EXAMPLES = """examples:
  matrol lint programs/*.mrl
  matrol lint prog.mrl --format json
"""


class UsageError(Exception):
    """Bad command-line input: reported in one line, exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="matrol",
        description="MatRoL robot-language interpreter (Nemec 2010) with a simulated PA10.",
    )
    parser.add_argument("--version", action="version", version=f"matrol {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--debug", action="store_true", help="show Python tracebacks of internal errors"
    )

    def subcommand(name: str, help: str, description: str, epilog: str):
        return sub.add_parser(
            name,
            parents=[common],
            help=help,
            description=description,
            epilog=epilog,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )

    run = subcommand(
        "run",
        "run a MatRoL program on a simulated robot",
        "Run a MatRoL program. Without --backend it runs on the simulator; "
        "never on a real robot by default.",
        RUN_EXAMPLES,
    )
    run.add_argument("file", type=Path, help="the .mrl program")
    _add_target(run)
    run.add_argument("--report", type=Path, metavar="FILE.json", help="write a JSON run report")
    run.add_argument("--log", type=Path, metavar="FILE.csv", help="write one CSV row per tick")
    run.add_argument("--log-every", type=int, default=1, metavar="N", help="log every N ticks")
    run.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a GLOBAL before the program starts (VALUE is a MatRoL constant or text)",
    )
    run.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="control rate")
    run.add_argument(
        "--max-time", type=float, default=None, metavar="S", help="simulated-time limit"
    )
    run.add_argument("--seed", type=int, default=None, help="scene seed (recorded in the report)")
    run.add_argument(
        "--camera-rate", type=float, default=30.0, metavar="HZ",
        help="wrist-camera frame rate on the simulated clock (default 30, the paper's webcam)",
    )  # fmt: skip
    run.add_argument(
        "--camera-noise", type=float, default=1.0, metavar="LEVEL",
        help="wrist-camera blur and noise: 0 perfect images, 1 a cheap webcam (default)",
    )  # fmt: skip
    run.add_argument(
        "--plot", type=Path, metavar="FILE.png",
        help="plot joints against their limits, the TCP path, tracking and servo errors "
        "(the paper's Fig. 7); .png or .svg",
    )  # fmt: skip
    run.add_argument(
        "--scene",
        metavar="NAME",
        help="mujoco scene: default (cube table, drop shelf, seeded cubes), placed (a low "
        "bench, each cube at the program's FRAME cube_<LETTER>), empty (the arm alone), "
        "word (seeded clutter on a low table and a free slot row; cubes MATROLXY)",
    )
    run.add_argument(
        "--cubes", metavar="LETTERS", help="letter cubes in the scene, repeats allowed (ABC)"
    )
    run.add_argument(
        "--max-force",
        type=float,
        metavar="N",
        help="protective stop: wrist force limit in newtons (default 60)",
    )
    run.add_argument("--view", action="store_true", help="open MuJoCo's viewer (needs a display)")
    run.add_argument(
        "--record", type=Path, metavar="FILE.mp4|.gif",
        help="film the run from a scene camera, offscreen (mujoco backend)",
    )  # fmt: skip
    run.add_argument(
        "--record-fps", type=float, metavar="N",
        help="video frames per simulated second (default 25)",
    )  # fmt: skip
    run.add_argument("--record-size", metavar="WxH", help="video size (default 640x480)")
    run.add_argument(
        "--record-inset", action="store_true",
        help="show the wrist camera's picture in a corner of the video",
    )  # fmt: skip
    run.add_argument("--quiet", action="store_true", help="print nothing but errors")
    run.add_argument(
        "--trace", action="store_true", help="print each executed statement with its time"
    )

    repl = subcommand(
        "repl",
        "type MatRoL statements and run them on a live simulated robot",
        "An interactive MatRoL prompt: each statement runs at once on the robot. "
        "Ctrl-C stops a motion, Ctrl-D quits, :help lists the meta-commands.",
        REPL_EXAMPLES,
    )
    _add_target(repl)
    repl.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="control rate")
    repl.add_argument(
        "--fast", action="store_true", help="do not pace simulated time to the wall clock"
    )
    repl.add_argument(
        "--history",
        type=Path,
        default=Path.home() / ".matrol_history",
        metavar="FILE",
        help="input history file (default ~/.matrol_history)",
    )

    plot = subcommand(
        "plot",
        "draw a run log: joints against their limits, the TCP path, tracking error",
        "Plot a CSV log written by `matrol run --log` (PNG or SVG).",
        PLOT_EXAMPLES,
    )
    plot.add_argument("log", type=Path, help="the CSV log of a run")
    plot.add_argument(
        "-o", "--output", type=Path, default=None, metavar="FILE", help="default: LOG.png"
    )

    lint = subcommand(
        "lint",
        "check MatRoL programs without running them",
        "Report syntax errors and likely mistakes as path:line:col diagnostics.",
        LINT_EXAMPLES,
    )
    lint.add_argument("files", nargs="+", type=Path, help=".mrl files")
    lint.add_argument("--format", choices=["text", "json"], default="text")
    lint.add_argument(
        "--no-reach", action="store_true", help="skip the inverse-kinematics reach check"
    )
    return parser


def _add_target(parser: argparse.ArgumentParser) -> None:
    """--sim or --backend: which robot a command drives (never a real one by default)."""
    target = parser.add_mutually_exclusive_group()
    target.add_argument("--sim", action="store_true", help="the simulator (the default)")
    target.add_argument(
        "--backend",
        choices=["kinematic", "mujoco"],
        help="robot backend (mujoco: physics, the default; kinematic: ideal, no physics)",
    )


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return _dispatch(args)
    except UsageError as exc:
        print(f"matrol {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - a bug of ours, not of the program
        if getattr(args, "debug", False):
            raise
        print(
            f"matrol {args.command}: internal error: {type(exc).__name__}: {exc}\n"
            "  this is a bug in matrol, not in your program; rerun with --debug for the "
            "traceback and report it",
            file=sys.stderr,
        )
        return EXIT_PROGRAM


def _dispatch(args) -> int:
    commands = {"run": cmd_run, "repl": cmd_repl, "plot": cmd_plot, "lint": cmd_lint}
    return commands[args.command](args)


# --- output ----------------------------------------------------------------------------


def _print_diagnostics(diagnostics, source: str | None, stream=None, path=None) -> None:
    """rustc-style text; coloured by rich when the stream is a terminal. The stream is
    looked up when called (default sys.stderr), so a redirected stderr gets the text."""
    stream = sys.stderr if stream is None else stream
    if not diagnostics:
        return
    sources = _SourcesByPath(diagnostics, source, path)
    text = "\n".join(d.render(sources[d]) for d in diagnostics)
    if stream.isatty():
        from rich.console import Console
        from rich.syntax import Syntax
        from rich.text import Text

        from matrol.language.highlight import MatrolLexer

        console = Console(file=stream, highlight=False)
        syntax = Syntax("", MatrolLexer(), theme="ansi_dark")
        for d in diagnostics:
            lines = d.render(sources[d]).split("\n")
            colour = "bold red" if d.is_error else "bold yellow"
            block = Text(lines[0], style=colour)
            for line in lines[1:]:
                gutter, bar, code = line.partition(" | ")
                block.append("\n")
                if bar and gutter.strip().isdigit():  # the source line: highlighted
                    block.append(gutter + bar, style="blue")
                    highlighted = syntax.highlight(code)
                    highlighted.rstrip()  # in place: highlight() ends with a newline
                    block.append_text(highlighted)
                else:
                    block.append(line, style="blue" if line.lstrip().startswith("|") else "")
            console.print(block)
    else:
        print(text, file=stream)


class _SourcesByPath:
    """The text each diagnostic points into: the given source for its own file, the file
    itself for an included one (so the caret line is the right line)."""

    def __init__(self, diagnostics, source: str | None, path: str | None) -> None:
        self._source = source
        self._main = path or (diagnostics[0].span.path if diagnostics else None)
        self._cache: dict[str, str | None] = {}

    def __getitem__(self, diagnostic) -> str | None:
        path = diagnostic.span.path
        if path == self._main or path.startswith("<"):
            return self._source
        if path not in self._cache:
            try:
                self._cache[path] = Path(path).read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError):
                self._cache[path] = None
        return self._cache[path]


# --- lint ------------------------------------------------------------------------------


def cmd_lint(args) -> int:
    from matrol.language.diagnostics import MatrolError
    from matrol.language.lint import lint_source
    from matrol.language.loader import read_source

    everything = []
    errors = 0
    reported: set = set()  # a library included by several files is reported once
    for path in args.files:
        try:
            source = read_source(path)
        except MatrolError as exc:
            raise UsageError(exc.diagnostics[0].message) from None
        diagnostics = []
        for d in lint_source(source, str(path), check_reach=not args.no_reach):
            key = (str(Path(d.span.path).resolve()), d.span.line, d.span.col, d.code, d.message)
            if key not in reported:
                reported.add(key)
                diagnostics.append(d)
        errors += sum(d.is_error for d in diagnostics)
        if args.format == "json":
            everything.extend(d.as_json() for d in diagnostics)
        else:
            _print_diagnostics(diagnostics, source, sys.stdout, str(path))
    if args.format == "json":
        print(json.dumps(everything, indent=2))
    return EXIT_PROGRAM if errors else EXIT_OK


# --- run -------------------------------------------------------------------------------


def parse_assignment(text: str) -> tuple[str, object]:
    """--set NAME=VALUE: VALUE is read as a MatRoL constant ([1 2 3], 0.5, 'x'), else text."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not name.isidentifier():
        raise UsageError(f"--set needs NAME=VALUE, got {text!r}")
    from matrol.language import ast
    from matrol.language.diagnostics import MatrolError
    from matrol.language.parser import parse
    from matrol.runtime.compiler import compile_expr
    from matrol.runtime.values import OPERATORS

    try:
        program = parse(f"__value = {value}\n", "--set")
        stmt = program.body[0]
        if len(program.body) == 1 and isinstance(stmt, ast.Assign):
            return name, eval(compile_expr(stmt.value), dict(OPERATORS))  # noqa: S307
    except (MatrolError, Exception):  # noqa: BLE001 - anything else is plain text
        pass
    return name, value


def stated_cube_poses(program) -> dict:
    """Scene "placed": {cube key: pose} from the program's top-level `FRAME cube_KEY = ...`
    (a constant [x y z qw qx qy qz] or 4x4: the cube centre and orientation)."""
    from matrol.language import ast
    from matrol.motion.pose import frame_to_pose
    from matrol.runtime.compiler import compile_expr
    from matrol.runtime.values import OPERATORS

    poses = {}
    for stmt in program.body:
        if not (isinstance(stmt, ast.FrameDef) and str(stmt.key).startswith("cube_")):
            continue
        key = str(stmt.key)[len("cube_") :]
        try:
            poses[key] = frame_to_pose(eval(compile_expr(stmt.value), dict(OPERATORS)))  # noqa: S307
        except Exception:  # noqa: BLE001 - any failure means "not a constant pose"
            raise UsageError(
                f"line {stmt.span.line}: FRAME {stmt.key} must be a constant pose "
                "[x y z qw qx qy qz] for scene 'placed'"
            ) from None
    if not poses:
        raise UsageError(
            "scene 'placed' puts each cube at a FRAME cube_<LETTER> = [x y z qw qx qy qz] "
            "of the program, and this program has none"
        )
    return poses


STATED_OPTIONS = re.compile(r"^%\s*matrol run:(.*)$")


def stated_scene_options(program) -> dict:
    """The simulated cell a program asks for on a `% matrol run: --scene word [--cubes
    LETTERS]` line among its leading comments: {"scene": ..., "cubes": ...} as given."""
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
            try:
                stated, rest = parser.parse_known_args(shlex.split(m[1]))
            except (argparse.ArgumentError, ValueError) as exc:
                raise UsageError(f"{program.path}:{number}: {exc}") from None
            if rest:
                raise UsageError(
                    f"{program.path}:{number}: a program may state --scene and --cubes "
                    f"only, not {rest[0]!r}"
                )
            return {k: v for k, v in vars(stated).items() if v is not None}
    return {}


def backend_options(args, backend: str, program) -> dict:
    """create_backend options from --scene, --seed, --cubes, --max-force and --view; the
    scene (and its cubes) the program states for itself when --scene is not given."""
    given = {"scene": args.scene, "cubes": args.cubes, "max_force": args.max_force}
    if backend == "mujoco" and args.scene is None:
        stated = stated_scene_options(program)
        given["scene"] = stated.get("scene")
        given["cubes"] = args.cubes or stated.get("cubes")
    if backend != "mujoco":
        flags = [f"--{k.replace('_', '-')}" for k, v in given.items() if v is not None]
        if args.view:
            flags.append("--view")
        if flags:
            raise UsageError(f"{', '.join(flags)}: only the mujoco backend has a scene")
        return {}
    options = {k: v for k, v in given.items() if v is not None}
    options["seed"] = args.seed
    options["view"] = args.view
    if given["scene"] == "placed":
        options["poses"] = stated_cube_poses(program)
    return options


def cmd_run(args) -> int:
    from matrol.language.diagnostics import MatrolError
    from matrol.language.loader import load_program, read_source

    globals_ = dict(parse_assignment(s) for s in args.set)
    if not args.rate > 0:
        raise UsageError(f"--rate must be positive, got {args.rate:g}")
    if args.log_every < 1:
        raise UsageError(f"--log-every must be at least 1, got {args.log_every}")
    if not args.camera_rate > 0:
        raise UsageError(f"--camera-rate must be positive, got {args.camera_rate:g}")
    if not args.camera_noise >= 0:
        raise UsageError(f"--camera-noise must be >= 0, got {args.camera_noise:g}")
    recording = _check_record(args)
    try:
        source = read_source(args.file)
    except MatrolError as exc:
        raise UsageError(exc.diagnostics[0].message) from None
    try:
        program = load_program(args.file, source)
    except MatrolError as exc:
        _print_diagnostics(exc.diagnostics, exc.source)
        return EXIT_PROGRAM

    from matrol.language.lint import lint

    diagnostics = lint(program)
    if not args.quiet or any(d.is_error for d in diagnostics):
        _print_diagnostics(diagnostics, source, path=str(args.file))
    if any(d.is_error for d in diagnostics):
        return EXIT_PROGRAM

    if args.plot and args.plot.suffix.lower() not in (".png", ".svg"):
        raise UsageError(f"--plot writes .png or .svg, not {args.plot.suffix or 'no suffix'}")

    from matrol.robots import DEFAULT_SIMULATOR, create_backend
    from matrol.runtime.runner import Run, RunOptions

    backend_name = args.backend or DEFAULT_SIMULATOR
    try:
        backend = create_backend(
            backend_name, rate_hz=args.rate, **backend_options(args, backend_name, program)
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    options = RunOptions(
        max_time=args.max_time,
        globals=globals_,
        log_path=args.log,
        log_every=args.log_every,
        seed=args.seed,
        camera_rate=args.camera_rate,
        camera_noise=args.camera_noise,
    )
    if args.plot and options.log_path is None:  # the plot is drawn from the run's log
        handle, name = tempfile.mkstemp(prefix="matrol-", suffix=".csv")
        os.close(handle)
        options.log_path = Path(name)
        options.log_every = max(1, round(args.rate / PLOT_LOG_HZ))
    run = Run(program, backend, options)
    recorder = None
    view = _run_view(run, args)
    try:
        if recording is not None:
            recorder = _start_recorder(run, args.record, recording)
        view.start()
        status = run.execute()
    finally:
        view.stop()
        if recorder is not None:
            recorder.close()
        backend.close()
    if args.report:
        args.report.write_text(json.dumps(run.report(), indent=2))
    if args.plot:
        _write_plot(run, args.plot, options.log_path)
        if args.log is None:
            options.log_path.unlink(missing_ok=True)
    if run.error is not None:
        _print_diagnostics([run.error], source, path=str(args.file))
    if not args.quiet:
        print(
            f"{args.file}: {status} after {run.backend.time:.3f} s simulated "
            f"({run.ticks} ticks, {run.wall_time:.2f} s wall) on {backend.name}",
            file=sys.stderr,
        )
    if recorder is not None and not args.quiet:
        print(f"wrote {args.record} ({recorder.frames} frames)", file=sys.stderr)
    if status == "interrupted":
        return EXIT_INTERRUPTED
    return EXIT_OK if status == "ok" else EXIT_PROGRAM


def _check_record(args) -> dict | None:
    """--record and its options, checked before anything is built: the Recorder's
    options, or None without --record."""
    given = {
        "--record-fps": args.record_fps is not None,
        "--record-size": args.record_size is not None,
        "--record-inset": args.record_inset,
    }
    if args.record is None:
        if any(given.values()):
            raise UsageError(f"{', '.join(f for f, g in given.items() if g)}: only with --record")
        return None
    from matrol import record

    fps = record.DEFAULT_FPS if args.record_fps is None else args.record_fps
    try:
        size = record.parse_size(args.record_size) if args.record_size else record.DEFAULT_SIZE
        record.check_request(args.record, fps, size, args.backend or "mujoco")
    except record.RecordError as exc:
        raise UsageError(str(exc)) from None
    return {"fps": fps, "size": size, "inset": args.record_inset}


def _start_recorder(run, path: Path, options: dict):
    from matrol.record import Recorder, RecordError

    try:
        return Recorder(run, path, **options)
    except RecordError as exc:
        raise UsageError(str(exc)) from None


def _write_plot(run, path: Path, log_path: Path) -> None:
    """--plot: joints, speeds, TCP path and tracking error from the run's log, and the
    servo errors (Fig. 7) when it servoed. matplotlib loads only here."""
    from matrol.plot import PlotError, plot_log, read_log

    episodes = run.vision.episodes if run.vision is not None else None
    try:
        plot_log(read_log(log_path), path, run.backend.model.name, episodes)
    except PlotError as exc:
        raise UsageError(f"--plot: {exc}") from None
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None


def _run_view(run, args):
    """--trace, a live panel on a terminal, plain progress lines elsewhere, or nothing."""
    from matrol import live
    from matrol.runtime.runner import chain_hooks

    if args.trace:
        run.interpreter.trace = live.Trace(run)
        return _NoView()
    if args.quiet:
        return _NoView()
    view = live.LiveView(run) if sys.stderr.isatty() else live.ProgressLines(run)
    # Join the hook already there (the wrist camera's tracker ticks through it).
    run.scheduler.after_tick = chain_hooks(run.scheduler.after_tick, view.after_tick)
    return view


class _NoView:
    def start(self) -> None:
        pass

    def stop(self) -> None:
        pass


# --- plot ----------------------------------------------------------------------------


def cmd_plot(args) -> int:
    from matrol.plot import PlotError, plot_log, read_log

    out = args.output or args.log.with_suffix(".png")
    try:
        plot_log(read_log(args.log), out)
    except PlotError as exc:
        raise UsageError(str(exc)) from None
    print(f"wrote {out}", file=sys.stderr)
    return EXIT_OK


# --- repl ------------------------------------------------------------------------------


def cmd_repl(args) -> int:
    from matrol.repl import ReplSession, run_prompt
    from matrol.robots import DEFAULT_SIMULATOR, create_backend

    if not args.rate > 0:
        raise UsageError(f"--rate must be positive, got {args.rate:g}")
    if not sys.stdin.isatty():
        raise UsageError("the REPL needs a terminal; to run a file use `matrol run FILE`")
    try:
        backend = create_backend(args.backend or DEFAULT_SIMULATOR, rate_hz=args.rate)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:
        return run_prompt(ReplSession(backend, realtime=not args.fast), args.history)
    finally:
        backend.close()
