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
import sys
from pathlib import Path

from matrol import __version__
from matrol.session.spec import DEFAULT_BACKEND, RunSpec, UsageError

EXIT_OK, EXIT_PROGRAM, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130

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

    parser.subcommands = {}  # name -> its parser, for errors in the subcommand's usage

    def subcommand(name: str, help: str, description: str, epilog: str):
        parser.subcommands[name] = sub.add_parser(
            name,
            parents=[common],
            help=help,
            description=description,
            epilog=epilog,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        return parser.subcommands[name]

    run = subcommand(
        "run",
        "run a MatRoL program on a simulated robot",
        "Run a MatRoL program. Without --backend it runs on the simulator; "
        "never on a real robot by default.",
        RUN_EXAMPLES,
    )
    run.add_argument("file", type=Path, help="the .mrl program")
    _add_target(run)
    _add_world(run)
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
    run.add_argument(
        "--max-time", type=float, default=None, metavar="S", help="simulated-time limit"
    )
    run.add_argument(
        "--plot", type=Path, metavar="FILE.png",
        help="plot joints against their limits, the TCP path, tracking and servo errors "
        "(the paper's Fig. 7); .png or .svg",
    )  # fmt: skip
    run.add_argument(
        "--max-wall", type=float, default=None, metavar="S",
        help="wall-time limit for the whole run (the robot brakes and the report is written)",
    )  # fmt: skip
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
    _add_world(repl)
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


def _add_world(parser: argparse.ArgumentParser) -> None:
    """The robot's clock, its cell and its camera: options `run` and `repl` share."""
    parser.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="control rate")
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help="the run's seed: cube placement, camera noise and drops (default 0)",
    )
    parser.add_argument(
        "--camera-rate", type=float, default=30.0, metavar="HZ",
        help="wrist-camera frame rate on the simulated clock (default 30, the paper's webcam)",
    )  # fmt: skip
    parser.add_argument(
        "--camera-noise", type=float, default=1.0, metavar="LEVEL",
        help="wrist-camera blur and noise: 0 perfect images, 1 a cheap webcam (default)",
    )  # fmt: skip
    parser.add_argument(
        "--scene",
        metavar="NAME",
        help="mujoco scene: default (cube table, drop shelf, seeded cubes), placed (a low "
        "bench, each cube at the program's FRAME cube_<LETTER>), empty (the arm alone), "
        "word (seeded clutter on a low table and a free slot row; cubes MATROLXY)",
    )
    parser.add_argument(
        "--cubes", metavar="LETTERS", help="letter cubes in the scene, repeats allowed (ABC)"
    )
    parser.add_argument(
        "--camera-drop", type=float, default=0.0, metavar="P",
        help="lose each wrist-camera frame with probability P (seeded by --seed)",
    )  # fmt: skip
    parser.add_argument(
        "--camera-occlude", action="append", default=[], type=_window, metavar="T0:T1",
        help="no marker visible from T0 to T1 s of simulated time (repeatable)",
    )  # fmt: skip
    parser.add_argument(
        "--start", metavar="POSTURE",
        help="where the arm starts: home (the default, docs/conventions.md), a posture "
        "the scene names (observation in scene word), or a frame '[x y z qw qx qy qz]'",
    )  # fmt: skip
    parser.add_argument(
        "--escape-timeout", type=float, default=2.0, metavar="S",
        help="end the run when a ! block runs S seconds of wall time without returning "
        "(the robot is not controlled meanwhile; default 2)",
    )  # fmt: skip
    parser.add_argument(
        "--max-force",
        type=float,
        metavar="N",
        help="protective stop: wrist force limit in newtons (default 60)",
    )


def _window(text: str) -> list[float]:
    """--camera-occlude T0:T1 -> [T0, T1] (its range is checked with the spec)."""
    t0, sep, t1 = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return [float(t0), float(t1)]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected T0:T1 in seconds, got {text!r}") from None


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # said with the subcommand's own usage, not the top level's
        (parser.subcommands.get(args.command) or parser).error(
            f"unrecognized arguments: {' '.join(unknown)}"
        )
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


def _print_diagnostics(diagnostics, sources: dict[str, str], stream=None) -> None:
    """rustc-style text, each diagnostic under its own file's line (`sources`: text by
    span path, Program.sources); coloured by rich when the stream is a terminal. The
    stream is looked up when called (default sys.stderr), so a redirected stderr gets
    the text."""
    stream = sys.stderr if stream is None else stream
    if not diagnostics:
        return
    if not stream.isatty():
        print("\n".join(d.render(sources.get(d.span.path)) for d in diagnostics), file=stream)
        return
    from rich.console import Console
    from rich.syntax import Syntax
    from rich.text import Text

    from matrol.language.highlight import MatrolLexer

    console = Console(file=stream, highlight=False)
    syntax = Syntax("", MatrolLexer(), theme="ansi_dark")
    for d in diagnostics:
        lines = d.render(sources.get(d.span.path)).split("\n")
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
        sources: dict[str, str] = {}
        for d in lint_source(source, str(path), check_reach=not args.no_reach, sources=sources):
            key = (str(Path(d.span.path).resolve()), d.span.line, d.span.col, d.code, d.message)
            if key not in reported:
                reported.add(key)
                diagnostics.append(d)
        errors += sum(d.is_error for d in diagnostics)
        if args.format == "json":
            everything.extend(d.as_json() for d in diagnostics)
        else:
            _print_diagnostics(diagnostics, sources, sys.stdout)
    if args.format == "json":
        print(json.dumps(everything, indent=2))
    return EXIT_PROGRAM if errors else EXIT_OK


# --- run -------------------------------------------------------------------------------


def parse_assignment(text: str) -> tuple[str, str]:
    """--set NAME=VALUE -> (NAME, VALUE text); the value is checked with the program."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not name.isidentifier():
        raise UsageError(f"--set needs NAME=VALUE, got {text!r}")
    return name, value


def world_spec(args) -> RunSpec:
    """The options `run` and `repl` share (_add_world) as a RunSpec without a program."""
    return RunSpec(
        backend=args.backend or DEFAULT_BACKEND,
        scene=args.scene,
        seed=args.seed,
        cubes=args.cubes,
        max_force=args.max_force,
        start=args.start,
        rate=args.rate,
        escape_timeout=args.escape_timeout,
        camera_rate=args.camera_rate,
        camera_noise=args.camera_noise,
        camera_drop=args.camera_drop,
        camera_occlude=args.camera_occlude,
    )


def spec_from_args(args) -> RunSpec:
    """`matrol run`'s arguments as a RunSpec (checked by build_run)."""
    from dataclasses import replace

    def path(p: Path | None) -> str | None:
        return None if p is None else str(p)

    return replace(
        world_spec(args),
        program=str(args.file),
        view=args.view,
        set=dict(parse_assignment(s) for s in args.set),
        max_time=args.max_time,
        max_wall=args.max_wall,
        report=path(args.report),
        log=path(args.log),
        log_every=args.log_every,
        plot=path(args.plot),
        record=path(args.record),
        record_fps=args.record_fps,
        record_size=args.record_size,
        record_inset=args.record_inset,
    )


def cmd_run(args) -> int:
    from matrol.session import ProgramRefused, build_run

    spec = spec_from_args(args)
    try:
        session = build_run(spec)
    except ProgramRefused as exc:
        _print_diagnostics(exc.diagnostics, exc.sources)
        return EXIT_PROGRAM
    sources = session.program.sources
    if not args.quiet:
        _print_diagnostics(session.diagnostics, sources)
    view = _run_view(session, args)
    try:
        view.start()
        session.execute()
    finally:
        view.stop()
    report = session.report
    run = session.run
    if run.internal_error is not None and args.debug:
        raise run.internal_error
    if spec.plot:
        from matrol.plot import PlotError

        try:
            out = session.write_plot()
        except PlotError as exc:
            raise UsageError(f"--plot: {exc}") from None
        except OSError as exc:
            raise UsageError(f"--plot: cannot write {spec.plot}: {exc.strerror or exc}") from None
        if not args.quiet:
            print(f"wrote {out}", file=sys.stderr)
    _print_diagnostics(run.warnings, sources)
    if run.error is not None:
        _print_diagnostics([run.error], sources)
    if not args.quiet:
        print(
            f"{args.file}: {report.status} after {report.sim_time_s:.3f} s simulated "
            f"({report.ticks} ticks, {report.wall_time_s:.2f} s wall) on {report.backend}",
            file=sys.stderr,
        )
    if session.recorder is not None and not args.quiet:
        print(f"wrote {spec.record} ({session.recorder.frames} frames)", file=sys.stderr)
    if report.status == "interrupted":
        return EXIT_INTERRUPTED
    return EXIT_OK if report.ok else EXIT_PROGRAM


def _run_view(session, args):
    """--trace, a live panel on a terminal, plain progress lines elsewhere, or nothing."""
    from matrol import live

    if args.trace:
        session.interpreter.trace = live.Trace(session.run)
        return _NoView()
    if args.quiet:
        return _NoView()
    view = live.LiveView(session.run) if sys.stderr.isatty() else live.ProgressLines(session.run)
    session.scheduler.add_hook(view.after_tick)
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
    except OSError as exc:
        raise UsageError(f"cannot write {out}: {exc.strerror or exc}") from None
    except PlotError as exc:
        raise UsageError(str(exc)) from None
    print(f"wrote {out}", file=sys.stderr)
    return EXIT_OK


# --- repl ------------------------------------------------------------------------------


def cmd_repl(args) -> int:
    from matrol.repl import ReplSession, run_prompt
    from matrol.session.spec import check

    spec = world_spec(args)
    check(spec)  # the options first: a bad one is a usage error even off a terminal
    if not sys.stdin.isatty():
        raise UsageError("the REPL needs a terminal; to run a file use `matrol run FILE`")
    session = ReplSession(spec, realtime=not args.fast, status=sys.stderr)
    try:
        return run_prompt(session, args.history)
    finally:
        session.close()
