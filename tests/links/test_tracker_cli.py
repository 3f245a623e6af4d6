"""`matrol tracker` in a process of its own on a video file the test makes (a marker moved
along a known path, seen by a known camera), read by a hand-made client; and the bad
inputs of `matrol tracker`, `matrol run --vision` and `robot-server --tracker-bind`, each
one line with exit code 2."""

from __future__ import annotations

import math
import os
import select
import socket
import sys
import time

import numpy as np
import pytest

from matrol.cli import main
from matrol.geometry.rotations import matrix_angle, rotation_exp
from matrol.links import tracker_wire as tw
from matrol.links import wire
from matrol.robots import markers
from matrol.vision.calibration import Calibration, load_calibration
from matrol.vision.detect import CameraIntrinsics
from matrol.vision.synthetic import render_faces
from tests.links.support import Process, environment

CAMERA = CameraIntrinsics(640, 480, 610.0, 605.0, 322.0, 236.5)
FACE = 0.06
MARKER = FACE * markers.MARKER_FRACTION
A = markers.marker_id("A")
FRAMES = 45


def _truth(k: int) -> np.ndarray:
    """The marker's pose in the camera frame at frame k: a loop across the view, closer
    as it goes, tilted 30 to 40 deg (far from the fronto-parallel ambiguity) and turning."""
    s = k / FRAMES
    T = np.eye(4)
    tilt = rotation_exp(np.array([math.radians(30.0 + 10.0 * s), 0.0, 0.0]))
    turn = rotation_exp(np.array([0.0, 0.0, math.radians(-20.0 + 60.0 * s)]))
    facing = np.diag([1.0, -1.0, -1.0])  # marker z toward the camera
    T[:3, :3] = facing @ tilt @ turn
    T[:3, 3] = [0.06 * math.sin(2 * math.pi * s), 0.04 * math.cos(2 * math.pi * s), 0.45 - 0.1 * s]
    return T


def _write_calibration(path) -> None:
    import cv2

    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", CAMERA.width)
    fs.write("image_height", CAMERA.height)
    fs.write("camera_matrix", CAMERA.K)
    fs.write("distortion_coefficients", np.zeros((1, 5)))
    fs.write("rms_reprojection_error", 0.1)
    fs.release()


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """(video, calibration): the marker along _truth, losslessly encoded (FFV1)."""
    import cv2

    folder = tmp_path_factory.mktemp("tracker")
    video, cal = folder / "marker.avi", folder / "cam.yaml"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"FFV1"), 30.0, (640, 480))
    assert writer.isOpened()
    texture = markers.marker_image(A, 480)
    for k in range(FRAMES):
        gray = render_faces(CAMERA, [(_truth(k), texture, FACE)], background=120)
        writer.write(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR))
    writer.release()
    _write_calibration(cal)
    assert isinstance(load_calibration(cal), Calibration)
    return video, cal


class HandClient:
    """A tracker client made by hand: T_HELLO, SELECT, and the POSEs it is sent."""

    def __init__(self, address: str, key: bytes = wire.NO_KEY) -> None:
        host, _, port = address.rpartition(":")
        self.peer = (host, int(port))
        self.codec = tw.TrackerCodec(key)
        self.key = key
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.seq = 0

    def receive(self, timeout: float = 5.0) -> bytes | None:
        ready, _, _ = select.select([self.sock], [], [], timeout)
        return self.sock.recv(4096) if ready else None

    def connect(self) -> None:
        hello = self.codec.buffer(tw.T_HELLO)
        nonce = os.urandom(16)
        self.codec.hello.pack_into(hello, wire.HEADER.size, nonce)
        self.codec.seal(hello, tw.T_HELLO, 0, 0)
        self.sock.sendto(hello, self.peer)
        data = self.receive()
        self.session, _ = self.codec.open(data, tw.T_WELCOME, None)
        self.welcome = self.codec.welcome.unpack_from(data, wire.HEADER.size)
        self.codec.set_key(wire.session_key(self.key, nonce, self.welcome[1], self.session))

    def select(self, marker: int) -> None:
        self.seq += 1
        buf = self.codec.buffer(tw.SELECT)
        self.codec.select.pack_into(buf, wire.HEADER.size, marker)
        self.codec.seal(buf, tw.SELECT, self.session, self.seq)
        self.sock.sendto(buf, self.peer)

    def poses(self) -> list:
        """Every POSE until the tracker falls silent (the end of its video)."""
        out = []
        while (data := self.receive(3.0)) is not None:
            kind = wire.Codec.kind_of(data)
            self.codec.open(data, kind, self.session)
            if kind == tw.POSE:
                out.append(self.codec.unpack_pose(data))
        return out


def test_poses_from_a_video_file_are_within_2_mm_and_1_deg_of_the_truth(recording):
    video, cal = recording
    cmd = [sys.executable, "-m", "matrol", "tracker", "--camera", str(video), "--calibration",
           str(cal), "--marker-size", str(MARKER), "--bind", "127.0.0.1:0"]  # fmt: skip
    proc = Process(cmd, r"on udp://(127\.0\.0\.1:\d+)", env=environment())
    client = HandClient(proc.match.group(1))
    try:
        client.connect()
        assert client.welcome[2] == pytest.approx(30.0)  # the file's frame rate
        assert client.welcome[3] == pytest.approx(MARKER)
        client.select(A)
        poses = client.poses()
        assert proc.proc.wait(20) == 0
    finally:
        proc.kill()
        client.sock.close()
    assert any(f"the end of {video} after {FRAMES} frames" in line for line in proc.lines)
    assert [p[0] for p in poses] == list(range(FRAMES))  # every frame, from the first
    for frame, t_capture, t_sent, marker, records in poses:
        assert marker == A and 0.0 <= t_sent - t_capture < 1.0
        [(marker_id, solutions, refined, confidence)] = records
        assert marker_id == A and confidence > 0.5
        R, t, err = min(solutions, key=lambda s: s[2])  # the image decides, this far tilted
        truth = _truth(frame)
        assert np.linalg.norm(t - truth[:3, 3]) < 2e-3, frame
        assert math.degrees(matrix_angle(R, truth[:3, :3])) < 1.0, frame
        assert err < 0.5


def test_the_tracker_reports_nothing_for_another_marker(recording):
    video, cal = recording
    cmd = [sys.executable, "-m", "matrol", "tracker", "--camera", str(video), "--calibration",
           str(cal), "--marker-size", str(MARKER), "--bind", "127.0.0.1:0"]  # fmt: skip
    proc = Process(cmd, r"on udp://(127\.0\.0\.1:\d+)", env=environment())
    client = HandClient(proc.match.group(1))
    try:
        client.connect()
        client.select(markers.marker_id("B"))
        poses = client.poses()
    finally:
        proc.kill()
        client.sock.close()
    assert len(poses) == FRAMES and all(not p[4] for p in poses)  # heartbeats only


@pytest.mark.parametrize(
    "argv, message",
    [
        (["tracker", "--camera", "missing.avi", "--calibration", "CAL", "--marker-size", "0.05"],
         "OpenCV cannot open it"),
        (["tracker", "--camera", "VIDEO", "--marker-size", "0.05"], "needs --calibration"),
        (["tracker", "--camera", "VIDEO", "--calibration", "nope.yaml", "--marker-size", "0.05"],
         "no such calibration file"),
        (["tracker", "--camera", "VIDEO", "--calibration", "CAL", "--marker-size", "-1"],
         "--marker-size must be positive"),
        (["tracker", "--camera", "VIDEO", "--calibration", "CAL", "--marker-size", "0.05",
          "--bind", "nowhere"], "--bind takes HOST:PORT"),
        (["tracker", "--camera", "VIDEO", "--calibration", "CAL", "--marker-size", "0.05",
          "--bind", "0.0.0.0:0"], "needs a key"),
        (["tracker", "--camera", "VIDEO", "--calibration", "CAL", "--marker-size", "0.05",
          "--mount", "[1 2]"], "--mount takes a frame"),
        (["run", "PROGRAM", "--vision", "tcp://127.0.0.1:5"], "--vision takes udp://HOST:PORT"),
        (["run", "PROGRAM", "--backend", "kinematic", "--vision", "udp://127.0.0.1:9"],
         "no tracker answered"),
        (["run", "PROGRAM", "--vision", "udp://127.0.0.1:9", "--camera-drop", "0.1"],
         "with --vision the frames are the tracker's"),
        (["robot-server", "--backend", "kinematic", "--bind", "127.0.0.1:0",
          "--tracker-bind", "127.0.0.1:0"], "the kinematic backend has no camera"),
    ],
)  # fmt: skip
def test_bad_inputs_are_one_line_with_exit_2(recording, tmp_path, capsys, argv, message):
    video, cal = recording
    program = tmp_path / "p.mrl"
    program.write_text("! atks('A')\n")
    names = {"VIDEO": str(video), "CAL": str(cal), "PROGRAM": str(program)}
    start = time.perf_counter()
    assert main([names.get(a, a) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert time.perf_counter() - start < 30
