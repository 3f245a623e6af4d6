"""The tracker link in process: a TrackerServer fed synthetic frames, a LinkTracker client
on loopback, and hand-made packets: SELECT acknowledged, POSE through the selection path
to the same face the in-process tracker finds, a pose older than 3 frames not seen, and
every forged packet on either side rejected, counted and without effect."""

from __future__ import annotations

import math
import select
import socket
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from matrol.geometry.pose import pose_to_matrix, transform_inverse
from matrol.geometry.rotations import matrix_angle
from matrol.links import tracker_wire as tw
from matrol.links import wire
from matrol.links.remote_vision import STALE_FRAMES, LinkTracker
from matrol.links.server import bind
from matrol.links.tracker_server import FrameDetector, TrackerServer
from matrol.robots import markers
from matrol.vision.detect import MarkerDetector
from matrol.vision.synthetic import SyntheticCamera, cube_faces
from matrol.vision.tracker import Tracker

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "vision"))
from vision_harness import INTRINSICS, MOUNT, cube_pose  # noqa: E402

KEY = bytes(range(32))
OBSERVE = np.array([0.0, 0.0, 1.1, 0.7071068, 0.0, -0.7071068, 0.0])  # the listing's FRAME 1
CUBE = cube_pose(-0.62, 0.05, 0.2)
A = markers.marker_id("A")


class Bench:
    """A tracker on loopback polled by a thread, a camera looking at cube A, a client."""

    def __init__(self, key: bytes = KEY) -> None:
        detector = MarkerDetector(markers.DICTIONARY, INTRINSICS, 0.0375)
        self.sock = bind("127.0.0.1:0")
        self.log: list[str] = []
        self.server = TrackerServer(self.sock, key, FrameDetector(detector), 30.0,
                                    mount=MOUNT, log=self.log.append)  # fmt: skip
        self.camera = SyntheticCamera(INTRINSICS, MOUNT, lambda: OBSERVE,
                                      cube_faces(CUBE, A, 0.05))  # fmt: skip
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True)
        self._thread.start()
        host, port = self.sock.getsockname()
        self.client = LinkTracker(f"{host}:{port}", key, markers.marker_id, lambda: OBSERVE)
        self.t = 0.0

    def _poll(self) -> None:
        while not self._stop.is_set():
            select.select([self.sock], [], [], 0.005)
            with self.lock:
                self.server.poll()

    def frame(self, k: int) -> None:
        gray = self.camera.capture()
        with self.lock:
            self.server.frame(k, time.monotonic(), gray)

    def ticks(self, n: int = 200):
        """Client ticks (1 ms of run time each, a little wall time) until a measurement."""
        for _ in range(n):
            self.t += 1e-3
            m = self.client.tick(self.t)
            if m is not None:
                return m
            time.sleep(0.002)
        return None

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.client.close()
        self.sock.close()


@pytest.fixture
def bench():
    b = Bench()
    b.client.connect()
    yield b
    b.close()


def _selected(bench, pattern="A") -> None:
    bench.client.select(pattern, bench.t)
    for _ in range(100):
        bench.ticks(1)
        if bench.server.marker == (None if pattern is None else markers.marker_id(pattern)):
            return
    raise AssertionError("the SELECT never arrived")


def test_the_welcome_carries_the_rate_and_the_mount(bench):
    assert bench.client.rate == 30.0
    assert bench.client.marker_length == pytest.approx(0.0375)
    np.testing.assert_allclose(bench.client.camera.mount, MOUNT)


def test_a_pose_goes_through_the_selection_path_as_in_process(bench):
    """The link's measurement is the in-process tracker's, from the same image: one
    selection path, fed by either source."""
    _selected(bench)
    bench.frame(0)
    m = bench.ticks()
    assert m is not None, bench.client.counts
    assert m.seen and m.faces >= 1 and m.refined
    detector = MarkerDetector(markers.DICTIONARY, INTRINSICS, 0.0375)
    local = Tracker(bench.camera, detector, markers.marker_id, lambda: OBSERVE, noise=0.0,
                    latency_frames=0)  # fmt: skip
    local.select("A", 0.0)
    want = local.tick(0.0)
    assert want.seen
    np.testing.assert_allclose(m.T_c, want.T_c, atol=1e-9)
    marker = CUBE @ markers.marker_in_cube("+x", 0.05)
    truth = transform_inverse(pose_to_matrix(OBSERVE) @ MOUNT) @ marker
    assert np.linalg.norm(m.T_c[:3, 3] - truth[:3, 3]) < 5e-3  # 0.67 m away, 23 px wide
    assert math.degrees(matrix_angle(m.T_c[:3, :3], truth[:3, :3])) < 1.0
    assert bench.client.last_seen is m
    assert bench.client.counts["poses"] == 1


def test_heartbeats_without_a_pattern_and_the_select_acknowledged(bench):
    bench.frame(0)  # nothing selected: a heartbeat
    assert bench.ticks(20) is None
    assert bench.client.counts["heartbeats"] == 1
    _selected(bench)
    bench.ticks(20)
    assert bench.client._acked == bench.client._seq  # SELECTED came back


def test_a_pose_older_than_3_frames_counts_as_not_seen(bench):
    _selected(bench)
    bench.frame(0)
    m = bench.ticks()
    assert m.seen
    t_seen = m.t_capture
    out = None
    while bench.t - t_seen < STALE_FRAMES / 30.0 + 0.01:
        out = bench.client.tick(bench.t) or out
        bench.t += 1e-3
    assert out is not None and not out.seen  # the tracker went quiet: not seen
    assert bench.client.last_seen is m  # vsm_Rot's timeout counts from here


def _forged_selects(bench, codec: tw.TrackerCodec, sid: int):
    """Packets the tracker must refuse: {reason: [packet]}."""

    def select_packet(marker, seq, session=sid, key_codec=codec):
        buf = key_codec.buffer(tw.SELECT)
        key_codec.select.pack_into(buf, wire.HEADER.size, marker)
        key_codec.seal(buf, tw.SELECT, session, seq)
        return buf

    other = tw.TrackerCodec(bytes(32))
    other.set_key(b"x" * 32)
    flipped = select_packet(5, 10**6)
    flipped[-3] ^= 0x10
    return {
        "tag": [flipped, select_packet(5, 10**6 + 1, key_codec=other)],
        "size": [
            bytes(select_packet(5, 10**6 + 2))[:-1],
            bytes(select_packet(5, 10**6 + 3)) + b"\0",
        ],
        "session": [select_packet(5, 10**6 + 4, session=sid ^ 0x33)],
        "type": [bytes(select_packet(5, 10**6 + 5)[:3]) + bytes([tw.POSE]) + bytes(36)],
        "limits": [select_packet(-7, 10**6 + 6)],
    }


def test_forged_selects_are_rejected_counted_and_change_nothing(bench):
    _selected(bench)
    client = bench.client
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        # What the client sent, replayed: the same bytes (a duplicate) and an older one.
        old = bytes(client._select)
        for packets in _forged_selects(bench, client._codec, client._sid).values():
            for packet in packets:
                peer.sendto(bytes(packet), bench.sock.getsockname())
        peer.sendto(old, bench.sock.getsockname())
        time.sleep(0.2)
        with bench.lock:
            bench.server.poll()
            rejected = dict(bench.server.session.rejected)
        assert bench.server.marker == A  # nothing changed
        assert rejected == {"tag": 2, "size": 2, "session": 1, "type": 1, "limits": 1,
                            "duplicate": 1}, rejected  # fmt: skip
    finally:
        peer.close()


def test_forged_poses_are_rejected_by_the_client(bench):
    _selected(bench)
    client = bench.client
    server = bench.server
    forger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        to = client.sock.getsockname()
        codec = server._codec  # the session's key: only the forgery's flaw is wrong
        good = codec.buffer(tw.POSE)
        R, t = np.eye(3), np.array([0.0, 0.0, 0.3])
        codec.pack_pose(
            good, 1, time.monotonic(), time.monotonic(), A, [(A, [(R, t, 0.1)], True, 1.0)]
        )
        codec.seal(good, tw.POSE, server._sid, 10**6)
        flipped = bytearray(good)
        flipped[40] ^= 0x01
        nan = codec.buffer(tw.POSE)
        codec.pack_pose(nan, 2, math.nan, 0.0, A, [])
        codec.seal(nan, tw.POSE, server._sid, 10**6 + 1)
        stranger = tw.TrackerCodec(b"k" * 32)
        wrong_key = stranger.buffer(tw.POSE)
        stranger.pack_pose(wrong_key, 3, 0.0, 0.0, A, [])
        stranger.seal(wrong_key, tw.POSE, server._sid, 10**6 + 2)
        for packet in (flipped, bytes(good)[:-2], nan, wrong_key):
            forger.sendto(bytes(packet), to)
        time.sleep(0.1)
        assert bench.ticks(5) is None
        assert client.counts["rejected"] == {"tag": 2, "size": 1, "nonfinite": 1}
        forger.sendto(bytes(good), to)  # the good one once, then its replay
        time.sleep(0.05)
        assert bench.ticks(5) is not None
        forger.sendto(bytes(good), to)
        time.sleep(0.05)
        assert bench.ticks(5) is None
        assert client.counts["duplicate"] == 1
    finally:
        forger.close()


def test_a_wrong_key_gets_no_session():
    b = Bench()
    try:
        b.client = LinkTracker(b.client.address, bytes(32), markers.marker_id, lambda: OBSERVE)
        from matrol.links.remote_vision import TrackerRefused

        with pytest.raises(TrackerRefused, match="no tracker answered"):
            b.client.connect()
        assert b.server.session is None
    finally:
        b.close()


def test_a_select_from_an_earlier_session_is_refused(bench):
    _selected(bench, "B")
    old = bytes(bench.client._select)  # a SELECT of session 1, recorded
    bench.client.close()
    bench.client = LinkTracker(bench.client.address, KEY, markers.marker_id, lambda: OBSERVE)
    bench.client.connect()  # session 2 replaces session 1
    _selected(bench, "A")
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        peer.sendto(old, bench.sock.getsockname())
        time.sleep(0.2)
        with bench.lock:
            bench.server.poll()
            rejected = dict(bench.server.session.rejected)
    finally:
        peer.close()
    assert bench.server.marker == A  # still the new session's choice
    assert rejected == {"session": 1}, rejected
    assert len(bench.server.sessions) == 1 and "replaced" in bench.server.sessions[0].ended
