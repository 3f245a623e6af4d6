"""`matrol tracker`: a camera's markers served over the tracker link, as ArToolKit did."""

from __future__ import annotations

import select
import signal
import sys
import time

from matrol.cli.common import EXIT_INTERRUPTED, EXIT_OK, UsageError

EXAMPLES = """examples:
  matrol tracker --camera 0 --calibration cam.yaml --marker-size 0.0375
  matrol tracker --camera take.mp4 --calibration cam.yaml --marker-size 0.05 --key-file k.key \
      --bind 0.0.0.0:47100
  matrol tracker --camera sim --bind 127.0.0.1:47100
  matrol run prog.mrl --vision udp://127.0.0.1:47100
"""
DEFAULT_BIND = "127.0.0.1:47100"


def register(subcommand) -> None:
    tracker = subcommand(
        "tracker",
        "serve a camera's marker poses over the tracker link (UDP, authenticated)",
        "Detect the ArUco markers of the letter cubes in a camera's frames (a device index "
        "or a video file, read with OpenCV; or sim, the simulator's wrist camera) and serve "
        "the selected one's poses at the frame rate (docs/links.md). A video file is read "
        "from its start when the first client selects a pattern, at its own frame rate, "
        "and the tracker exits at its end.",
        EXAMPLES,
    )
    add = tracker.add_argument
    add("--camera", required=True, metavar="DEVICE|FILE|sim",
        help="a camera's index (0), a video file, or sim")  # fmt: skip
    add("--calibration", metavar="FILE",
        help="the camera's calibration (`matrol calibrate-camera`'s YAML)")  # fmt: skip
    add("--marker-size", type=float, metavar="M",
        help="the black square's side, m (sim: the scene's, 0.0375)")  # fmt: skip
    add("--rate", type=float, metavar="HZ",
        help="frames per second (default: the file's or the device's; sim 30)")  # fmt: skip
    tracker.add_argument(
        "--bind", default=DEFAULT_BIND, metavar="HOST:PORT",
        help=f"where to listen (default {DEFAULT_BIND}; port 0: any free one, printed)",
    )  # fmt: skip
    tracker.add_argument(
        "--key-file", metavar="FILE",
        help="the link key (mode 0600); default MATROL_LINK_KEY; required off loopback",
    )  # fmt: skip
    tracker.add_argument(
        "--mount", metavar="FRAME",
        help="the camera's pose in the robot's TCP frame, '[x y z qw qx qy qz]' (sim: the "
        "scene's; default: at the TCP, as the paper's Eq. 6 has it)",
    )  # fmt: skip
    tracker.add_argument("--seed", type=int, default=0, help="sim: the scene's seed")


def main(args) -> int:
    from matrol.links.keys import KeyFileError, load_key
    from matrol.links.server import bind, is_loopback

    host, sep, port = args.bind.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise UsageError(f"--bind takes HOST:PORT, got {args.bind!r}")
    if args.rate is not None and not args.rate > 0:
        raise UsageError(f"--rate must be positive, got {args.rate:g}")
    try:
        key = load_key(args.key_file)
    except KeyFileError as exc:
        raise UsageError(str(exc)) from None
    if key is None and not is_loopback(host):
        raise UsageError(
            f"--bind {args.bind}: serving beyond this machine needs a key (--key-file FILE "
            "or MATROL_LINK_KEY; `matrol keygen FILE` makes one)"
        )
    mount = _mount(args.mount)
    source = _SimCamera(args) if args.camera == "sim" else _VideoCamera(args)
    try:
        if mount is None:
            mount = source.mount
        try:
            sock = bind(args.bind)
        except OSError as exc:
            raise UsageError(f"--bind {args.bind}: {exc.strerror or exc}") from None
        try:
            return _serve(args, source, sock, key, mount)
        finally:
            sock.close()
    finally:
        source.close()


def _mount(text: str | None):
    if text is None:
        return None
    from matrol.geometry.pose import frame_to_pose, pose_to_matrix
    from matrol.session.build import constant

    try:
        return pose_to_matrix(frame_to_pose(constant(text)))
    except (TypeError, ValueError):
        raise UsageError(f"--mount takes a frame '[x y z qw qx qy qz]', got {text!r}") from None


def _serve(args, source, sock, key, mount) -> int:
    from matrol.links.tracker_server import FrameDetector, TrackerServer
    from matrol.robots import markers
    from matrol.vision.detect import MarkerDetector

    def log(line: str) -> None:
        print(f"matrol tracker: {line}", file=sys.stderr, flush=True)

    detector = MarkerDetector(markers.DICTIONARY, source.intrinsics, source.marker_size)
    server = TrackerServer(sock, key, FrameDetector(detector, source.dist), source.rate,
                           mount=mount, log=log)  # fmt: skip
    host, port = sock.getsockname()
    log(f"serving {source.name} at {source.rate:g} Hz on udp://{host}:{port}"
        f"{'' if key else ' (no key: loopback only)'}")  # fmt: skip
    stopping = []
    signal.signal(signal.SIGTERM, lambda *_: stopping.append(True))
    period = 1.0 / source.rate
    try:
        if source.from_start:  # a recording: from its start once someone looks
            while not stopping and server.marker is None:
                select.select([sock], [], [], 0.05)
                server.poll()
        k = 0
        deadline = time.monotonic()
        while not stopping:
            t_capture = time.monotonic()
            gray = source.read()
            if gray is None:
                log(f"the end of {source.name} after {k} frames")
                break
            server.frame(k, t_capture, gray)
            k += 1
            deadline = max(deadline + period, time.monotonic()) if source.paced else deadline
            while source.paced and (remaining := deadline - time.monotonic()) > 0:
                select.select([sock], [], [], remaining)
                server.poll()
    except KeyboardInterrupt:
        server.close("interrupted")
        return EXIT_INTERRUPTED
    server.close()
    return EXIT_OK


class _VideoCamera:
    """A device or a video file through cv2.VideoCapture, in grey."""

    def __init__(self, args) -> None:
        import cv2

        from matrol.vision.calibration import CalibrationError, load_calibration

        if args.calibration is None or args.marker_size is None:
            raise UsageError("--camera DEVICE|FILE needs --calibration FILE and --marker-size M")
        if not args.marker_size > 0:
            raise UsageError(f"--marker-size must be positive (m), got {args.marker_size:g}")
        try:
            cal = load_calibration(args.calibration)
        except CalibrationError as exc:
            raise UsageError(str(exc)) from None
        device = args.camera.isdigit()
        self.name = f"camera {args.camera}" if device else args.camera
        self.from_start = not device
        self._cap = cv2.VideoCapture(int(args.camera) if device else args.camera)
        if not self._cap.isOpened():
            raise UsageError(
                f"--camera {args.camera}: OpenCV cannot open it (no such device or file, or "
                "a format it cannot read)"
            )
        self._cv2 = cv2
        ok, first = self._cap.read()
        if not ok:
            raise UsageError(f"--camera {args.camera}: no frame could be read")
        h, w = first.shape[:2]
        if (w, h) != tuple(cal.size):
            raise UsageError(
                f"--calibration {args.calibration} is for {cal.size[0]}x{cal.size[1]} images; "
                f"{self.name} gives {w}x{h}: calibrate this camera at this size"
            )
        self._first = first
        fps = self._cap.get(cv2.CAP_PROP_FPS)
        self.rate = args.rate or (fps if fps and fps > 0 else 30.0)
        self.paced = not device  # a device delivers at its own rate
        self.intrinsics = cal.intrinsics()
        self.dist = cal.dist
        self.marker_size = args.marker_size
        self.mount = None

    def read(self):
        frame, self._first = self._first, None
        if frame is None:
            ok, frame = self._cap.read()
            if not ok:
                return None
        if frame.ndim == 2:
            return frame
        return self._cv2.cvtColor(frame, self._cv2.COLOR_BGR2GRAY)

    def close(self) -> None:
        self._cap.release()


class _SimCamera:
    """`--camera sim`: the simulator's wrist camera over the default scene, the arm at
    its start (a tracker to try the link with, no hardware)."""

    paced = True
    from_start = False

    def __init__(self, args) -> None:
        import numpy as np

        from matrol.robots import create_backend
        from matrol.vision.builtins import ServoConfig
        from matrol.vision.detect import CameraIntrinsics

        if args.calibration is not None:
            raise UsageError("--camera sim: the simulated camera needs no --calibration")
        self._backend = create_backend("mujoco", seed=args.seed)
        K = self._backend.camera_matrix()
        w, h = self._backend.camera_size
        self.intrinsics = CameraIntrinsics(w, h, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        self.dist = None
        self.marker_size = args.marker_size or ServoConfig.marker_length
        self.rate = args.rate or 30.0
        self.mount = self._backend.camera_in_tool()
        self.name = "the simulated wrist camera"
        self._rgb = np.empty((h, w, 3), np.uint8)

    def read(self):
        import cv2

        self._backend.render_wrist_camera(out=self._rgb)
        return cv2.cvtColor(self._rgb, cv2.COLOR_RGB2GRAY)

    def close(self) -> None:
        self._backend.close()
