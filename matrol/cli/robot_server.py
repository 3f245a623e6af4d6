"""`matrol robot-server`: a backend served over the robot link, on its own clock."""

from __future__ import annotations

import signal
import sys

from matrol.cli.common import EXIT_INTERRUPTED, EXIT_OK, UsageError

EXAMPLES = """examples:
  matrol robot-server --backend kinematic
  matrol robot-server --backend mujoco --scene default --seed 3 --bind 127.0.0.1:47000
  matrol keygen link.key && matrol robot-server --bind 0.0.0.0:47000 --key-file link.key
  matrol run prog.mrl --backend udp://127.0.0.1:47000
"""
DEFAULT_BIND = "127.0.0.1:47000"


def register(subcommand) -> None:
    server = subcommand(
        "robot-server",
        "serve a robot over the robot link (UDP, authenticated, on the robot's clock)",
        "Run a backend behind the robot link: every period it sends STATE and applies the "
        "client's COMMAND; late or missing commands slow the arm to rest, 20 in a row latch "
        "a fault (docs/links.md).",
        EXAMPLES,
    )
    server.add_argument("--backend", choices=["kinematic", "mujoco"], default="mujoco")
    server.add_argument("--scene", metavar="NAME", help="mujoco scene (as `matrol run`)")
    server.add_argument("--seed", type=int, default=None, help="the scene's seed (default 0)")
    server.add_argument("--cubes", metavar="LETTERS", help="letter cubes in the scene")
    server.add_argument("--start", metavar="POSTURE", help="where the arm starts (as `matrol run`)")
    server.add_argument("--max-force", type=float, metavar="N", help="protective stop, N")
    server.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="the link's rate")
    server.add_argument(
        "--bind", default=DEFAULT_BIND, metavar="HOST:PORT",
        help=f"where to listen (default {DEFAULT_BIND}; port 0: any free one, printed)",
    )  # fmt: skip
    server.add_argument(
        "--key-file", metavar="FILE",
        help="the link key (mode 0600); default MATROL_LINK_KEY; required off loopback",
    )  # fmt: skip
    server.add_argument("--once", action="store_true", help="exit when the first session ends")
    server.add_argument(
        "--tracker-bind", metavar="HOST:PORT",
        help="also serve the wrist camera's markers over the tracker link there (mujoco; "
        "`matrol run --vision udp://HOST:PORT`, docs/links.md)",
    )  # fmt: skip
    server.add_argument(
        "--camera-rate", type=float, default=30.0, metavar="HZ",
        help="the served wrist camera's frame rate on the robot's clock (default 30)",
    )  # fmt: skip
    server.add_argument(
        "--camera-noise", type=float, default=1.0, metavar="LEVEL",
        help="the served wrist camera's blur and noise (as `matrol run`; default 1)",
    )  # fmt: skip


def main(args) -> int:
    from matrol.links.keys import KeyFileError, load_key
    from matrol.links.server import RobotServer, bind, is_loopback
    from matrol.robots import create_backend

    if not args.rate > 0:
        raise UsageError(f"--rate must be positive, got {args.rate:g}")
    host, sep, port = args.bind.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise UsageError(f"--bind takes HOST:PORT, got {args.bind!r}")
    try:
        key = load_key(args.key_file)
    except KeyFileError as exc:
        raise UsageError(str(exc)) from None
    if key is None and not is_loopback(host):
        raise UsageError(
            f"--bind {args.bind}: serving beyond this machine needs a key (--key-file FILE "
            "or MATROL_LINK_KEY; `matrol keygen FILE` makes one)"
        )
    if args.tracker_bind is not None:
        _check_tracker(args, key)
    options = {"start": args.start}
    if args.backend == "mujoco":
        options.update(scene=args.scene, seed=args.seed, cubes=args.cubes,
                       max_force=args.max_force)  # fmt: skip
    elif any(v is not None for v in (args.scene, args.seed, args.cubes, args.max_force)):
        raise UsageError("--scene, --seed, --cubes and --max-force are for --backend mujoco")
    options = {k: v for k, v in options.items() if v is not None}
    try:
        backend = create_backend(args.backend, rate_hz=args.rate, **options)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:
        sock = bind(args.bind)
    except OSError as exc:
        backend.close()
        raise UsageError(f"--bind {args.bind}: {exc.strerror or exc}") from None

    def log(line: str) -> None:
        print(f"matrol robot-server: {line}", file=sys.stderr, flush=True)

    host, port = sock.getsockname()
    log(f"serving {backend.name} at {args.rate:g} Hz on udp://{host}:{port}"
        f"{'' if key else ' (no key: loopback only)'}")  # fmt: skip
    stopping = []
    signal.signal(signal.SIGTERM, lambda *_: stopping.append(True))
    server = RobotServer(backend, sock, key, log)
    tracker = None
    try:
        if args.tracker_bind is not None:
            tracker = _serve_tracker(args, backend, key, options, server, log)
        server.serve(lambda: bool(stopping), max_sessions=1 if args.once else None)
    except KeyboardInterrupt:
        server._end("interrupted")
        return EXIT_INTERRUPTED
    finally:
        if tracker is not None:
            proc, conn, feed = tracker
            log(f"tracker: {feed.skipped} frames skipped while the last was processed")
            conn.close()  # the tracker process ends when its pipe does
            proc.join(5)
            if proc.is_alive():
                proc.kill()
        _log_objects(backend, log)
        sock.close()
        backend.close()
    return EXIT_OK


def _check_tracker(args, key) -> None:
    """--tracker-bind's options, before anything is built."""
    from matrol.links.server import is_loopback

    if args.backend != "mujoco":
        raise UsageError("--tracker-bind: the kinematic backend has no camera; use mujoco")
    host, sep, port = args.tracker_bind.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise UsageError(f"--tracker-bind takes HOST:PORT, got {args.tracker_bind!r}")
    if key is None and not is_loopback(host):
        raise UsageError(f"--tracker-bind {args.tracker_bind}: beyond this machine it needs a key")
    if not 0 < args.camera_rate <= args.rate:
        raise UsageError(f"--camera-rate must be in (0, --rate], got {args.camera_rate:g}")
    if not args.camera_noise >= 0:
        raise UsageError(f"--camera-noise must be >= 0, got {args.camera_noise:g}")


def _serve_tracker(args, backend, key, options, server, log):
    """The wrist camera's tracker on --tracker-bind, in a process of its own (it renders
    and detects there: matrol.links.tracker_server.wrist_tracker), fed the state after
    every period. Returns (process, connection, feed)."""
    import multiprocessing

    from matrol.links.tracker_server import WristFeed, wrist_tracker

    ctx = multiprocessing.get_context("spawn")  # a fresh process: no EGL state forked
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=wrist_tracker, name="matrol-wrist-tracker", daemon=True,
                       args=(child, {"rate_hz": args.rate, **options}, args.tracker_bind,
                             key, args.camera_rate, args.camera_noise, args.seed or 0))  # fmt: skip
    proc.start()
    child.close()
    try:
        what, *rest = parent.recv() if parent.poll(120) else ("error", "did not start")
    except EOFError:
        what, rest = "error", ["its process ended"]
    if what != "ready":
        proc.kill()
        raise UsageError(f"--tracker-bind: the wrist camera's tracker: {rest[0]}")
    feed = WristFeed(backend, args.camera_rate, parent, log)
    server.after_period.append(feed)
    log(f"tracker: the wrist camera at {args.camera_rate:g} Hz on udp://{rest[0]}:{rest[1]} "
        f"(process {proc.pid})")  # fmt: skip
    return proc, parent, feed


def _log_objects(backend, log) -> None:
    """The cubes where the run left them, as the run report's "objects" has them."""
    import json

    from matrol.geometry.pose import pose_to_frame
    from matrol.robots.backend import ObjectPoses

    if isinstance(backend, ObjectPoses):
        objects = {k: pose_to_frame(p).tolist() for k, p in backend.object_poses().items()}
        log(json.dumps({"objects": objects}, sort_keys=True))
