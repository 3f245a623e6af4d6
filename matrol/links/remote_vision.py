"""`LinkTracker`: the marker-tracker link as the vision session's measurement source
(`matrol run PROG --vision udp://HOST:PORT`).

It has the simulated tracker's face (matrol.vision.tracker.Tracker: select, set_face,
tick, latest, last_seen, stats), so the vision builtins and the servo do not know which
one they have. `connect()` is the handshake (T_HELLO until T_WELCOME, retried); `select`
sends SELECT, retried every SELECT_RETRY_S until SELECTED acknowledges it and then
repeated every KEEPALIVE_S (the tracker ends a silent session). Every control tick,
`tick` records the TCP pose, takes the POSE packets that arrived, and gives each one's
records of the selected marker to the selection path (matrol.vision.selection.Selector)
with the TCP pose at the frame's capture time, read from that record.

Capture times to the client's clock (docs/links.md, "The clock"). A tracker serving a
robot server's wrist camera (T_WELCOME's clock CLOCK_ROBOT) stamps each frame with the
robot's time, the time its STATEs carry; RemoteBackend.time is that time less the first
STATE's (`clock_origin`), so the capture is at t_capture - origin on the run's clock,
exactly, and its TCP pose is the one the run had at that tick. A tracker on its own
clock (CLOCK_OWN: a camera on another computer) stamps the capture and the sending on
its clock; their difference is the frame's age when it left, so the capture is placed
at the arrival tick's time less that age (the network's own delay, well under a frame
period on a LAN, is not known and not counted).

A frame whose capture is older than STALE_FRAMES frame periods counts as not seen (a
measurement with seen False is delivered once, so atk_seen turns False): a tracker that
died, a network that stopped. vsm_Rot's timeout then ends the servo with its error.
"""

from __future__ import annotations

import math
import os
import select
import socket
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from matrol.links import tracker_wire as tw
from matrol.links import wire
from matrol.vision.selection import Measurement, Selector, Sighting
from matrol.vision.tracker import TrackerStats

Array = NDArray[np.float64]

STALE_FRAMES = 3
"""A pose older than this many frame periods counts as not seen."""
CONNECT_TIMEOUT_S = 2.0
HELLO_RETRY_S = 0.1
SELECT_RETRY_S = 0.1
KEEPALIVE_S = 1.0
HISTORY = 2048
"""TCP poses kept, one per control tick: 2 s at 1 kHz, far more than a frame's age."""


class TrackerRefused(ValueError):
    """The tracker cannot be reached or answers wrongly (a usage error, one line)."""


class LinkCamera:
    """What the servo needs to know of the camera behind the link: its mount."""

    def __init__(self, mount: Array) -> None:
        self.mount = mount


class LinkTracker:
    """The tracker link's client (module docstring). `tcp_pose()` is the TCP pose now (a
    7-vector), `now()` the run's time; `clock_origin()` the robot link's first STATE
    time, for a tracker on the robot's clock (None: no robot link)."""

    def __init__(
        self,
        address: str,
        key: bytes | None,
        pattern_id: Callable[[str], int],
        tcp_pose: Callable[[], Array],
        *,
        face: str = "side",
        cube_size: float = 0.05,
        clock_origin: Callable[[], float] | None = None,
    ) -> None:
        host, _, port = address.rpartition(":")
        self.address = address
        try:
            self._peer = (socket.gethostbyname(host), int(port))
        except (OSError, ValueError):
            raise TrackerRefused(f"--vision udp://{address}: no such host {host!r}") from None
        self.key = wire.NO_KEY if key is None else key
        self._codec = tw.TrackerCodec(self.key)
        self._pattern_id = pattern_id
        self._tcp_pose = tcp_pose
        self._clock_origin = clock_origin
        self._face_arg, self._cube_size = face, cube_size
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self._select = self._codec.buffer(tw.SELECT)
        self._times = np.full(HISTORY, -math.inf)
        self._poses = np.zeros((HISTORY, 7))
        self._head = 0
        self._sid = 0
        self._seq = 0
        self._rx_seq = 0
        self._acked = 0  # the last SELECT seq the tracker acknowledged
        self._sent_at = -math.inf
        self.pattern: str | None = None
        self.latest: Measurement | None = None
        self.last_seen: Measurement | None = None
        self.delivered = 0
        self._stale_reported = True
        self.stats = TrackerStats()
        self.counts = {"poses": 0, "heartbeats": 0, "lost": 0, "duplicate": 0, "stale": 0,
                       "too_old": 0, "late_frames": 0, "rejected": {}}  # fmt: skip
        self.detector = None
        """No image comes over the link (atk_scan needs the simulator's camera)."""

    # --- the handshake ---------------------------------------------------------------

    def connect(self) -> None:
        """T_HELLO until T_WELCOME (retried every HELLO_RETRY_S), then the session key;
        TrackerRefused after CONNECT_TIMEOUT_S."""
        codec = self._codec
        hello = codec.buffer(tw.T_HELLO)
        nonce = os.urandom(wire.NONCE_BYTES)
        codec.hello.pack_into(hello, wire.HEADER.size, nonce)
        codec.seal(hello, tw.T_HELLO, 0, 0)
        give_up = time.perf_counter() + CONNECT_TIMEOUT_S
        while True:
            if time.perf_counter() > give_up:
                raise TrackerRefused(
                    f"--vision udp://{self.address}: no tracker answered within "
                    f"{CONNECT_TIMEOUT_S:.0f} s (is `matrol tracker` or `matrol robot-server "
                    "--tracker-bind` running there, with the same key?)"
                )
            try:
                self.sock.sendto(hello, self._peer)
            except OSError as exc:
                raise TrackerRefused(f"--vision udp://{self.address}: {exc.strerror}") from None
            welcome = self._await_welcome(nonce, time.perf_counter() + HELLO_RETRY_S)
            if welcome is not None:
                break
        sid, server_nonce, rate, side, clock, mount = welcome
        if not (math.isfinite(rate) and rate > 0 and math.isfinite(side) and side > 0):
            raise TrackerRefused(f"--vision udp://{self.address}: the tracker sent rate {rate}")
        self._sid = sid
        self.rate = rate
        self.period = 1.0 / rate
        self.marker_length = side
        self.clock = clock
        if clock == tw.CLOCK_ROBOT and self._clock_origin is None:
            raise TrackerRefused(
                f"--vision udp://{self.address}: this tracker serves a robot server's wrist "
                "camera on the robot's clock; run with that server's --backend udp://..."
            )
        self.camera = LinkCamera(mount)
        self.selector = Selector(mount, self._face_arg, self._cube_size)
        codec.set_key(wire.session_key(self.key, nonce, server_nonce, sid))

    def _await_welcome(self, nonce: bytes, until: float):
        codec = self._codec
        while (remaining := until - time.perf_counter()) > 0:
            ready, _, _ = select.select([self.sock], [], [], remaining)
            if not ready:
                return None
            try:
                data = self.sock.recv(4096)
            except OSError:  # nobody listens there (ICMP): retry until the deadline
                return None
            try:
                sid, _ = codec.open(data, tw.T_WELCOME, None)
                v = codec.welcome.unpack_from(data, wire.HEADER.size)
                wire.check_finite(v[2:4] + v[5:])
            except wire.Reject as exc:
                self._reject(exc.reason)
                continue
            if v[0] != nonce:
                self._reject("nonce")
                continue
            mount = np.eye(4)
            mount[:3, :4] = np.array(v[5:17]).reshape(3, 4)
            return sid, v[1], v[2], v[3], v[4], mount
        return None

    # --- the tracker's face ----------------------------------------------------------

    @property
    def marker(self) -> int | None:
        return self.selector.marker

    @property
    def face(self) -> str:
        return self.selector.face

    def select(self, pattern: str | None, now: float, near: Array | None = None) -> None:
        """Track `pattern` from the next POSE on (None: stop); SELECT goes out now."""
        self.selector.select(None if pattern is None else self._pattern_id(pattern), near)
        self.pattern = pattern
        self.latest = self.last_seen = None
        self.delivered = 0
        self._stale_reported = True
        self._send_select()

    def set_face(self, face: str) -> None:
        self.selector.set_face(face)

    def snapshot(self, now: float | None = None):
        from matrol.vision.builtins import VisionError

        raise VisionError(
            "atk_scan: the tracker link sends poses, not images; atk_scan needs the "
            "simulator's wrist camera (matrol run --sim)"
        )

    def _send_select(self) -> None:
        marker = self.selector.marker
        codec, buf = self._codec, self._select
        self._seq += 1
        codec.select.pack_into(buf, wire.HEADER.size, tw.NO_MARKER if marker is None else marker)
        codec.seal(buf, tw.SELECT, self._sid, self._seq)
        self._sent_at = time.perf_counter()
        try:  # noqa: SIM105 - per tick: no context manager to build
            self.sock.sendto(buf, self._peer)
        except OSError:  # the tracker is gone: its silence says so
            pass

    # --- per tick ----------------------------------------------------------------------

    def tick(self, now: float, moving: bool = False) -> Measurement | None:
        """Every control tick: the TCP pose into the history, the SELECT's retry or
        keep-alive, and the newest POSE that arrived, through the selection path; a
        not-seen measurement once the last sighting is STALE_FRAMES periods old."""
        i = self._head = (self._head + 1) % HISTORY
        self._times[i] = now
        self._poses[i] = self._tcp_pose()
        wall = time.perf_counter()
        wait = KEEPALIVE_S if self._acked == self._seq else SELECT_RETRY_S
        if wall - self._sent_at > wait:
            self._send_select()
        delivered = self._receive(now)
        if delivered is None and not self._stale_reported:
            last = self.last_seen
            if last is not None and now - last.t_capture > STALE_FRAMES * self.period:
                self._stale_reported = True
                delivered = Measurement(last.frame, last.t_capture, last.T_r, False)
                self._deliver(delivered)
        return delivered

    def _receive(self, now: float) -> Measurement | None:
        """The newest valid POSE waiting, as a measurement (None: none came)."""
        sock, codec, counts = self.sock, self._codec, self.counts
        newest = None
        while True:
            try:
                data = sock.recv(4096)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # an ICMP error: the tracker is gone
                continue
            kind = wire.Codec.kind_of(data)
            try:
                if kind not in (tw.POSE, tw.SELECTED):
                    raise wire.Reject("type")
                _, seq = codec.open(data, kind, self._sid)
                wire.check_sequence(seq, self._rx_seq)
                if kind == tw.POSE:
                    pose = codec.unpack_pose(data)
            except wire.Reject as exc:
                if exc.reason in ("duplicate", "stale"):
                    counts[exc.reason] += 1
                else:
                    self._reject(exc.reason)
                continue
            if self._rx_seq and seq > self._rx_seq + 1:
                counts["lost"] += seq - self._rx_seq - 1
            self._rx_seq = seq
            if kind == tw.SELECTED:
                acked, _ = codec.selected.unpack_from(data, wire.HEADER.size)
                self._acked = max(self._acked, min(acked, self._seq))
                continue
            if newest is not None:
                counts["late_frames"] += 1  # two frames in one tick: the older one unused
            newest = pose
        if newest is None:
            return None
        return self._measure(newest, now)

    def _measure(self, pose, now: float) -> Measurement | None:
        frame, t_capture, t_sent, marker, records = pose
        counts = self.counts
        selector = self.selector
        if marker != selector.marker or selector.marker is None:
            counts["heartbeats"] += 1
            return None  # for an earlier SELECT, or nothing selected
        if self.clock == tw.CLOCK_ROBOT:
            t = t_capture - self._clock_origin()
        else:
            t = now - max(0.0, t_sent - t_capture)
        if now - t > STALE_FRAMES * self.period:
            counts["too_old"] += 1  # arrived too late to be used: not seen
            return None
        sightings = [Sighting(sol, "ippe_square", None, refined)
                     for mid, sol, refined, _ in records if mid == marker]  # fmt: skip
        if sightings:
            counts["poses"] += 1
        else:
            counts["heartbeats"] += 1
        from matrol.geometry.pose import pose_to_matrix

        t0 = time.perf_counter()
        T_r = pose_to_matrix(self._pose_at(t))
        predicted = selector.predicted(T_r)
        m = selector.choose(Measurement(frame, t, T_r, False), sightings, predicted)
        m.detect_s = time.perf_counter() - t0
        self.stats.frames += 1
        self.stats.detect_s.append(m.detect_s)
        self._deliver(m)
        return m

    def _pose_at(self, t: float) -> Array:
        """The TCP pose of the tick nearest time t (the history's oldest, if before it)."""
        i = int(np.argmin(np.abs(self._times - t)))
        return self._poses[i]

    def _deliver(self, m: Measurement) -> None:
        self.latest = m
        self.delivered += 1
        if m.seen:
            self.last_seen = m
            self._stale_reported = False

    def _reject(self, reason: str) -> None:
        rejected = self.counts["rejected"]
        rejected[reason] = rejected.get(reason, 0) + 1

    def report_fields(self) -> dict:
        """The run report's camera "link" entry: what the tracker link's packets did."""
        return {"address": f"udp://{self.address}", "rate_hz": self.rate, **self.counts}

    def close(self) -> None:
        """Stop the tracker's reports (SELECT none), then the socket."""
        if self._sid:
            self.selector.marker = None
            self._send_select()
            self._sid = 0
        self.sock.close()
