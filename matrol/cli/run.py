"""`matrol run`: a program on a simulated robot, from its arguments' RunSpec to exit code."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

from matrol.cli import debug_options
from matrol.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_PROGRAM,
    UsageError,
    add_target,
    add_world,
    parse_assignment,
    print_diagnostics,
    world_spec,
)
from matrol.session.spec import RunSpec

EXAMPLES = """examples:
  matrol run programs/visual_servo.mrl --sim
  matrol run prog.mrl --backend kinematic --report run.json --log run.csv --log-every 10
  matrol run prog.mrl --set word=MATROL --max-time 60
  matrol run prog.mrl --seed 7 --cubes MATROL --report run.json
  matrol run pick.mrl --scene placed --max-force 40
  matrol run prog.mrl --record run.mp4 --record-inset
  matrol run left.mrl right.mrl --backend kinematic --log run.csv   # run.1.csv, run.2.csv
  matrol run loop.mrl --robots 4 --backend kinematic --stall-timeout 5
"""


def register(subcommand) -> None:
    run = subcommand(
        "run",
        "run a MatRoL program on a simulated robot",
        "Run a MatRoL program. Without --backend it runs on the simulator; "
        "never on a real robot by default.",
        EXAMPLES,
    )
    run.add_argument(
        "files", type=Path, nargs="+", metavar="file",
        help="the .mrl program; several: one robot each, in order, on one clock "
        "(docs/multi.md)",
    )  # fmt: skip
    run.add_argument(
        "--robots", type=int, default=1, metavar="N",
        help="run N copies of one program, one robot each (robot.index tells them apart)",
    )  # fmt: skip
    run.add_argument(
        "--stall-timeout", type=float, default=10.0, metavar="S",
        help="with several robots: end the run when no arm has moved and no GLOBAL "
        "changed for S simulated seconds (default 10)",
    )  # fmt: skip
    add_target(run)
    add_world(run)
    run.add_argument("--report", type=Path, metavar="FILE.json", help="write a JSON run report")
    run.add_argument(
        "--log", type=Path, metavar="FILE.csv",
        help="write one CSV row per tick (several robots: FILE.1.csv, FILE.2.csv, ...)",
    )  # fmt: skip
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
    debug_options.add_debug_options(run)


def spec_from_args(args) -> RunSpec:
    """`matrol run`'s arguments as a RunSpec (checked by build_run)."""

    def path(p: Path | None) -> str | None:
        return None if p is None else str(p)

    files = [str(f) for f in args.files]
    return replace(
        world_spec(args),
        program=files[0],
        programs=files if len(files) > 1 else [],
        robots=args.robots,
        stall_timeout=args.stall_timeout,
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


def main(args) -> int:
    from matrol.session import ProgramRefused, build_run

    args.file = args.files[0]  # the first program: where a bare --break LINE points
    spec = spec_from_args(args)
    try:
        session = build_run(spec)
    except ProgramRefused as exc:
        print_diagnostics(exc.diagnostics, exc.sources)
        return EXIT_PROGRAM
    sources = {k: v for p in session.programs for k, v in p.sources.items()}
    if not args.quiet:
        print_diagnostics(session.diagnostics, sources)
    debug_options.attach_debugger(session, args)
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
            written = session.write_plot()
        except PlotError as exc:
            raise UsageError(f"--plot: {exc}") from None
        except OSError as exc:
            raise UsageError(f"--plot: cannot write {spec.plot}: {exc.strerror or exc}") from None
        if not args.quiet:
            for out in written:
                print(f"wrote {out}", file=sys.stderr)
    print_diagnostics(run.warnings, sources)
    # Each robot's error at its own line (a stall, an arm contact), each place once.
    errors = {(e.span, e.code, e.message): e for e in [run.error] + [r.error for r in run.robots]
              if e is not None}  # fmt: skip
    print_diagnostics(list(errors.values()), sources)
    if not args.quiet:
        if len(run.robots) > 1:
            for r in run.robots:
                print(f"robot {r.index} {r.program.path}: {r.status}", file=sys.stderr)
        names = " ".join(str(f) for f in args.files)
        print(
            f"{names}: {report.status} after {report.sim_time_s:.3f} s simulated "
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
        live.Trace.install(session.run)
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
