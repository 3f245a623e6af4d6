r"""The marker tracker: the wrist camera at its own rate on the simulated clock.

Timing. Frames are captured at t_k = k / f (f = `rate`, 30 Hz by default, the paper's
webcam) on the same clock as the control loop: `tick(now)` is called every control tick,
and at the first tick with now >= t_k it captures frame k (render, noise, detection,
pose) together with the TCP pose T_r at that instant. The measurement is delivered
`latency` frame periods later (one, by default: a real camera's exposure, transfer and
processing), at the first tick with now >= t_k + latency / f. A tick with nothing due
costs one comparison; with no pattern selected the camera is not rendered at all, and
while the program is blocked in a motion (MOVE, TDEPART, ...: the arm is busy) no frame
is taken either (`skip_while_moving`): nothing can read one then, and rendering is the
costliest part of a simulated second. Frames resume on the clock when the motion ends,
so the first new measurement arrives one to two frame periods after it.

Faults (--camera-drop P, --camera-occlude T0:T1). Each frame the camera takes is lost
with probability `drop` (its own seeded stream, `seed`): nothing is rendered and nothing
is delivered for it, as a webcam that skips a frame; the tracker's `latest` stays the
frame before. A frame captured inside an `occlude` window [t0, t1] of simulated time is
delivered as a frame in which nothing is seen (seen False, no faces; nothing is rendered
or detected), as when the fingers or a hand hide the marker; `snapshot` (atk_scan) taken
in such a window sees a featureless grey image. `stats` counts both.

Noise (`CameraNoise`, the --camera-noise level L): the image is blurred with a Gaussian
of sigma 0.7 L px (focus and motion blur of a cheap webcam), then white Gaussian noise of
sigma 3 L grey levels is added (sensor noise). The noise is drawn from a seeded bank
larger than the image, read at a random offset every frame: independent enough frame to
frame, and a fraction of the cost of drawing 300k normals.

Which marker. All six faces of a letter cube carry the same marker (matrol.robots.markers),
so a frame may show two or three of them. Each detection is turned into a marker pose
(matrol.vision.detect, with the ambiguity prior below). With `face` "side" (the listing's
grasp, the default) the targets are the side faces (normal within 45 deg of horizontal;
a frame that shows only the top counts as not seeing the pattern), each given the
in-plane quarter turn that points its y axis most nearly up in the world; the tracked
face is the one whose grasp direction (tool z along -normal) is nearest the tool's
current z: the nearest of the cube's four yaw quarter turns. Once a face is tracked it is
kept while it is seen, unless another is nearer by HYSTERESIS_RAD, so a cube seen at
45 deg does not make the servo dither between two faces. With `face` "top" the target
is the face whose normal is within 45 deg of up, given the in-plane quarter turn whose x
axis is nearest the tool's x (the top grasp then turns the tool by at most 45 deg about
the vertical), again kept unless another quarter turn is nearer by HYSTERESIS_RAD.

Which cube. Several cubes can carry the pattern (two O's in ROBOT). Each detection implies
a cube centre, cube_size / 2 in from its marker along the normal (in the base frame,
through the nominal mount); detections whose centres are within half an edge are one
cube's faces. With `near` (a base-frame point given to `select`) the first sighting takes
the cube nearest it; the top face without `near` takes the cube nearest the TCP (the one
below the tool). From then on only detections within half an edge of the tracked cube's
last centre count (a frame that shows only the other cubes of the letter does not see
the pattern), so the servo keeps to that cube. Side faces without `near` are chosen by
their grasp direction alone, over all cubes of the letter, as the listing has them.

Ambiguity prior. A face seen before is predicted through the camera's own motion: its
world pose from the previous frame (through the nominal mount), re-expressed in the new
camera frame. A face not seen before is taken in the solution whose normal is nearest a
cube face's possible directions on a table (horizontal or vertical).

Up and "world" here use the nominal mount and the TCP pose, so they carry the mount
error; they only make discrete choices (which face, which solution, which quarter turn),
which a few degrees of error do not change.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from matrol.motion.pose import transform_inverse
from matrol.motion.rotations import matrix_angle
from matrol.vision.detect import (
    CameraIntrinsics,
    MarkerDetector,
    refine_edges,
    square_object_points,
    table_face_cost,
)

Array = NDArray[np.float64]

DEFAULT_RATE_HZ = 30.0
DEFAULT_LATENCY_FRAMES = 1
HYSTERESIS_RAD = math.radians(10.0)
FACES = ("side", "top")
"""What the tracker follows: a side face of the cube (the listing's grasp) or its top."""
SIDE_FACE_MAX_TILT = math.radians(45.0)
SAME_FACE_M = 0.02
"""A detection is the tracked face again if its centre is within this of the prediction."""
SAME_CUBE_EDGES = 0.5
"""Detections whose implied cube centres are within this many cube edges are one cube
(cubes 5 mm apart have centres 1.1 edges apart)."""
DROP_STREAM = 0x64726F70
"""Second word of the drop stream's seed, so that drops and image noise are independent."""
WINDOW_GROWTH = 1.0
WINDOW_MIN_PX = 24.0
_UP = np.array([0.0, 0.0, 1.0])
_Z = np.array([0.0, 0.0, 1.0])
# Rz(k * 90 deg), k = 0..3: the in-plane quarter turns of a square marker.
_QUARTER = [
    np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0, 0, 1.0]])
    for a in (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)
]
for _q in _QUARTER:
    _q[np.abs(_q) < 1e-12] = 0.0


class Camera(Protocol):
    """A camera in the gripper: intrinsics, nominal mount, and a way to take a picture."""

    intrinsics: CameraIntrinsics
    mount: Array
    """Nominal 4x4 pose of the OpenCV camera frame in the TCP frame."""

    def capture(self) -> NDArray[np.uint8]:
        """The image now: (H, W, 3) RGB or (H, W) grey, uint8."""


class CameraNoise:
    """Blur then additive Gaussian noise at level `level` (0: a perfect image)."""

    BLUR_PX = 0.7
    NOISE_DN = 3.0
    _PAD = 64

    def __init__(self, level: float, shape: tuple[int, int], seed: int | None = 0) -> None:
        import cv2

        self._cv2 = cv2
        self.level = float(level)
        if self.level < 0.0 or not math.isfinite(self.level):
            raise ValueError(f"the camera noise level must be >= 0, got {level}")
        self._rng = np.random.default_rng(seed)
        h, w = shape
        self._shape = shape
        self.blur_sigma = self.BLUR_PX * self.level
        self.noise_sigma = self.NOISE_DN * self.level
        self._bank = None
        if self.noise_sigma > 0.0:
            bank = self._rng.normal(0.0, self.noise_sigma, (h + self._PAD, w + self._PAD))
            self._bank = np.round(bank).astype(np.int16)
        self._tmp = np.empty(shape, np.uint8)

    def apply(self, gray: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """The noisy image (a buffer reused by the next call)."""
        cv2 = self._cv2
        if self.level == 0.0:
            return gray
        src = gray
        if self.blur_sigma > 0.0:
            cv2.GaussianBlur(gray, (0, 0), self.blur_sigma, dst=self._tmp)
            src = self._tmp
        if self._bank is not None:
            h, w = self._shape
            oy, ox = (int(v) for v in self._rng.integers(0, self._PAD, 2))
            out = np.empty(self._shape, np.uint8)
            cv2.add(src, self._bank[oy : oy + h, ox : ox + w], dst=out, dtype=cv2.CV_8U)
            return out
        return src.copy() if src is self._tmp else src


@dataclass(slots=True)
class Measurement:
    """One processed camera frame of the selected pattern."""

    frame: int
    """Frame number k (captured at k / rate)."""
    t_capture: float
    T_r: Array
    """TCP pose (4x4, base frame) at capture."""
    seen: bool
    T_c: Array | None = None
    """Tracked marker in the camera frame (4x4), when seen."""
    error_px: float = math.nan
    ambiguous: bool = False
    faces: int = 0
    """Detections of the pattern's marker in the frame (faces of the cube seen)."""
    refined: bool = False
    """The corners came from the edge refinement (else from OpenCV's subpixel step)."""
    detect_s: float = 0.0
    """Wall time of detection and pose, s."""


@dataclass
class _Face:
    T_world: Array
    """The tracked face's marker pose in the base frame (through the nominal mount)."""
    centre: Array
    """The centre of its cube in the base frame (cube_size / 2 in from the marker)."""


@dataclass
class TrackerStats:
    frames: int = 0
    """Frames rendered and processed (each with its detection time in detect_s)."""
    detect_s: list[float] = field(default_factory=list)
    dropped: int = 0
    """Frames lost (--camera-drop): no measurement at all."""
    occluded: int = 0
    """Frames inside an occlusion window (--camera-occlude): delivered, nothing seen."""


def check_faults(
    drop: float, occlude: Sequence[Sequence[float]]
) -> tuple[float, tuple[tuple[float, float], ...]]:
    """The camera faults, checked: the drop probability in [0, 1), the occlusion windows
    as (t0, t1) with 0 <= t0 < t1, both finite; ValueError saying what is wrong."""
    drop = float(drop)
    if not 0.0 <= drop < 1.0:
        raise ValueError(f"the frame drop probability is from 0 to below 1, got {drop:g}")
    windows = []
    for w in occlude:
        try:
            t0, t1 = (float(t) for t in w)
        except (TypeError, ValueError):
            raise ValueError(f"an occlusion window is [t0, t1] in s, got {w!r}") from None
        if not (math.isfinite(t0) and math.isfinite(t1) and 0.0 <= t0 < t1):
            raise ValueError(f"an occlusion window needs 0 <= t0 < t1 (s), got {w!r}")
        windows.append((t0, t1))
    return drop, tuple(windows)


class Tracker:
    """Camera-rate tracking of one selected pattern; see the module docstring."""

    def __init__(
        self,
        camera: Camera,
        detector: MarkerDetector,
        pattern_id: Callable[[str], int],
        tcp_pose: Callable[[], Array],
        *,
        rate: float = DEFAULT_RATE_HZ,
        latency_frames: int = DEFAULT_LATENCY_FRAMES,
        noise: float = 1.0,
        seed: int | None = 0,
        skip_while_moving: bool = True,
        face: str = "side",
        cube_size: float = 0.05,
        drop: float = 0.0,
        occlude: Sequence[Sequence[float]] = (),
    ) -> None:
        import cv2

        self._cv2 = cv2
        if not rate > 0.0:
            raise ValueError(f"the camera rate must be positive, got {rate}")
        if latency_frames < 0:
            raise ValueError("the camera latency is a number of frames >= 0")
        self.camera = camera
        R_m = np.asarray(camera.mount)[:3, :3]
        self._tool_x = R_m.T @ np.array([1.0, 0.0, 0.0])  # the tool's axes, camera frame
        self._tool_z = R_m.T @ _Z
        self.detector = detector
        self._pattern_id = pattern_id
        self._tcp_pose = tcp_pose
        self.rate = float(rate)
        self.period = 1.0 / self.rate
        self.skip_while_moving = skip_while_moving
        self.latency = latency_frames * self.period
        intr = camera.intrinsics
        self.noise = CameraNoise(noise, (intr.height, intr.width), seed)
        self.drop, self.occlude = check_faults(drop, occlude)
        """Fault injection (module docstring): P(frame lost), windows with nothing seen."""
        self._drop_rng = np.random.default_rng(None if seed is None else [seed, DROP_STREAM])
        self._gray = np.empty((intr.height, intr.width), np.uint8)
        self.pattern: str | None = None
        self.marker: int | None = None
        self.face = _check_face(face)
        """Which face is the target: "side" or "top" (module docstring)."""
        self.cube_size = float(cube_size)
        self.near: Array | None = None
        """The base-frame point whose nearest cube of the pattern is followed (or None)."""
        self._next_frame = 0  # k of the next capture
        self._pending: list[Measurement] = []
        self.latest: Measurement | None = None
        """The last delivered measurement (seen or not)."""
        self.last_seen: Measurement | None = None
        """The last delivered measurement in which the pattern was seen."""
        self.delivered = 0
        """Measurements delivered since the pattern was selected."""
        self._face: _Face | None = None
        self._face_corners = square_object_points(detector.marker_length)
        self.stats = TrackerStats()

    # --- selection -------------------------------------------------------------------

    def select(self, pattern: str | None, now: float, near: Array | None = None) -> None:
        """Track `pattern` (a letter) from the next frame on; None stops the camera.
        `near` (base frame, m): follow the cube of that letter nearest this point."""
        marker = None if pattern is None else self._pattern_id(pattern)
        self.pattern = pattern
        self.marker = marker
        self.near = None if near is None else np.array(near, dtype=float).reshape(3)
        self._pending.clear()
        self.latest = self.last_seen = None
        self.delivered = 0
        self._face = None
        # The camera free-runs on the clock: the next frame is the next multiple of 1/f.
        self._next_frame = math.ceil(now * self.rate - 1e-9)

    def set_face(self, face: str) -> None:
        """Target the side faces or the top face from the next frame on (a new lock)."""
        self.face = _check_face(face)
        self._face = None

    # --- the clock -------------------------------------------------------------------

    def tick(self, now: float, moving: bool = False) -> Measurement | None:
        """Call every control tick. Returns the measurement delivered now, if any.

        `moving`: the program is blocked in a motion (MOVE, TDEPART, ...) and so cannot
        look; with `skip_while_moving` no frame is rendered then (frames already taken
        are still delivered)."""
        if self.marker is None:
            return None
        delivered = None
        pending = self._pending
        if pending and now >= pending[0].t_capture + self.latency - 1e-9:
            delivered = pending.pop(0)
            self._deliver(delivered)
        if moving and self.skip_while_moving:
            self._next_frame = math.floor(now * self.rate + 1e-9) + 1
            return delivered
        if now >= self._next_frame * self.period - 1e-9:
            m = self._capture(self._next_frame, now)
            self._next_frame = math.floor(now * self.rate + 1e-9) + 1
            if m is None:  # lost
                return delivered
            if self.latency <= 0.0:
                self._deliver(m)
                delivered = m
            else:
                pending.append(m)
        return delivered

    def _deliver(self, m: Measurement) -> None:
        self.latest = m
        self.delivered += 1
        if m.seen:
            self.last_seen = m

    # --- one frame -------------------------------------------------------------------

    def occluded(self, t: float) -> bool:
        """Whether `t` (simulated s) is inside an occlusion window."""
        return any(t0 <= t <= t1 for t0, t1 in self.occlude)

    def _capture(self, k: int, now: float) -> Measurement | None:
        """Frame k taken now: its measurement, None when it is lost (--camera-drop)."""
        import time

        from matrol.motion.pose import pose_to_matrix

        if self.drop > 0.0 and self._drop_rng.random() < self.drop:
            self.stats.dropped += 1
            return None
        T_r = pose_to_matrix(self._tcp_pose())
        if self.occlude and self.occluded(now):
            self.stats.occluded += 1
            return Measurement(k, now, T_r, False)
        image = self.camera.capture()
        t0 = time.perf_counter()
        m = self._measure(self._noisy_gray(image), k, now, T_r)
        m.detect_s = time.perf_counter() - t0
        self.stats.frames += 1
        self.stats.detect_s.append(m.detect_s)
        return m

    def _noisy_gray(self, image: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """The grey image with the camera noise applied (buffers reused by the next call)."""
        gray = image
        if image.ndim == 3:
            self._cv2.cvtColor(image, self._cv2.COLOR_RGB2GRAY, dst=self._gray)
            gray = self._gray
        return self.noise.apply(gray)

    def snapshot(self, now: float | None = None) -> tuple[NDArray[np.uint8], Array]:
        """One frame now, outside the clock (atk_scan): the noisy grey image and the TCP
        pose T_r (4x4) it was taken at. The tracked pattern's state is not touched. It is
        never dropped; taken at a time `now` inside an occlusion window it is a
        featureless grey image."""
        from matrol.motion.pose import pose_to_matrix

        T_r = pose_to_matrix(self._tcp_pose())
        image = self._noisy_gray(self.camera.capture())
        if now is not None and self.occlude and self.occluded(now):
            image = np.full_like(image, 128)
        return image, T_r

    def _measure(self, gray: NDArray[np.uint8], k: int, now: float, T_r: Array) -> Measurement:
        T_cam = T_r @ self.camera.mount
        R_cam = T_cam[:3, :3]
        up = R_cam.T @ _UP  # world up in the camera frame
        predicted = None
        if self._face is not None:
            predicted = transform_inverse(T_cam) @ self._face.T_world
        detections = self._detect(gray, predicted)
        m = Measurement(k, now, T_r, False, faces=len(detections))
        if not detections:
            return m
        if predicted is not None:
            R_pred = predicted[:3, :3]

            def cost(R: Array) -> float:
                return _quarter_turn_distance(R, R_pred)

        else:
            cost = table_face_cost(up)
        detector = self.detector
        top = self.face == "top"
        sin_side = math.sin(SIDE_FACE_MAX_TILT)
        pool = []
        for corners in detections:
            p = detector.pose(self.marker, corners, cost)
            if p is None:
                continue
            # Targets: the side faces (normal within 45 deg of horizontal), or the top.
            n_up = float(p.R[:, 2] @ up)
            if (n_up > sin_side) if top else (abs(n_up) < sin_side):
                pool.append((p, corners))
        target = self._cube_target(T_r)
        if target is not None and pool:
            pool = self._one_cube(pool, T_cam, target, gated=self._face is not None)
        if not pool:
            return m
        tool_z = self._tool_z

        def grasp_angle(p) -> float:
            return math.acos(max(-1.0, min(1.0, -float(p.R[:, 2] @ tool_z))))

        best = min(pool, key=lambda x: grasp_angle(x[0]))
        if predicted is not None:
            for x in pool:
                if np.linalg.norm(x[0].t - predicted[:3, 3]) < SAME_FACE_M:
                    if grasp_angle(x[0]) <= grasp_angle(best[0]) + HYSTERESIS_RAD:
                        best = x
                    break
        p, corners = best
        refined = refine_edges(gray, corners)
        if refined is not None:
            p = detector.pose(self.marker, refined, cost) or p
        T_c = np.eye(4)
        T_c[:3, :3] = self._top_quarter(p.R, predicted) if top else _upright(p.R, up)
        T_c[:3, 3] = p.t
        T_w = T_cam @ T_c
        self._face = _Face(T_w, T_w[:3, 3] - (0.5 * self.cube_size) * T_w[:3, 2])
        m.seen = True
        m.T_c = T_c
        m.error_px = p.error_px
        m.ambiguous = p.ambiguous
        m.refined = refined is not None
        return m

    def _cube_target(self, T_r: Array) -> Array | None:
        """The base-frame point the followed cube is nearest to, or None (any cube): the
        tracked cube's centre once one is locked, else `near`, else, for the top face,
        the TCP (the cube below the tool). Side faces without `near` are chosen by their
        grasp direction alone, as before `near` existed."""
        if self.near is None and self.face != "top":
            return None
        if self._face is not None:
            return self._face.centre
        return self.near if self.near is not None else T_r[:3, 3]

    def _one_cube(self, pool: list, T_cam: Array, target: Array, gated: bool) -> list:
        """The detections (pose, corners) of the one cube nearest `target`: each implies a
        cube centre cube_size / 2 in from its marker; those within SAME_CUBE_EDGES of the
        nearest one's are its faces. `gated`: [] unless that cube is within SAME_CUBE_EDGES
        of the target (the tracked cube itself, not another of the same letter)."""
        R_cam, p_cam = T_cam[:3, :3], T_cam[:3, 3]
        half = 0.5 * self.cube_size
        centres = [R_cam @ (p.t - half * p.R[:, 2]) + p_cam for p, _ in pool]
        dist = [float(np.linalg.norm(c - target)) for c in centres]
        i = int(np.argmin(dist))
        radius = SAME_CUBE_EDGES * self.cube_size
        if gated and dist[i] > radius:
            return []
        c0 = centres[i]
        return [x for x, c in zip(pool, centres, strict=True) if np.linalg.norm(c - c0) < radius]

    def _top_quarter(self, R: Array, predicted: Array | None) -> Array:
        """A top face's marker rotation R (camera frame) turned by the in-plane quarter turn
        whose x is nearest the tool's x: the top grasp (tool x = marker x) then turns the
        tool by at most 45 deg about the vertical. The tracked quarter turn is kept unless
        another is nearer by HYSTERESIS_RAD."""
        turned = [R @ Q for Q in _QUARTER]
        angle = [math.acos(max(-1.0, min(1.0, float(Rq[:, 0] @ self._tool_x)))) for Rq in turned]
        i = int(np.argmin(angle))
        if predicted is not None:
            R_pred = predicted[:3, :3]
            j = min(range(4), key=lambda j: matrix_angle(turned[j], R_pred))
            if angle[j] <= angle[i] + HYSTERESIS_RAD:
                i = j
        return turned[i]

    def _detect(self, gray: NDArray[np.uint8], predicted: Array | None) -> list[Array]:
        """The pattern's detections: first in a window around where the tracked face is
        predicted to be (the camera's motion is known), then, failing that, everywhere."""
        marker = self.marker
        if predicted is not None:
            window = self._window(predicted, gray.shape)
            if window is not None:
                x0, y0, x1, y1 = window
                found = [
                    c + (x0, y0)
                    for i, c in self.detector.detect_list(gray[y0:y1, x0:x1])
                    if i == marker
                ]
                if found:
                    return found
        return [c for i, c in self.detector.detect_list(gray) if i == marker]

    def _window(self, predicted: Array, shape: tuple[int, ...]) -> tuple[int, int, int, int] | None:
        """Pixel box around the predicted face, grown by its size on every side (room for
        the neighbouring faces and for prediction error); None if it is not in front."""
        pts = self._face_corners @ predicted[:3, :3].T + predicted[:3, 3]
        if np.any(pts[:, 2] <= 0.01):
            return None
        uv = self.camera.intrinsics.project(pts)
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        grow = float(max(hi - lo)) * WINDOW_GROWTH + WINDOW_MIN_PX
        h, w = shape[:2]
        x0, y0 = int(max(0.0, lo[0] - grow)), int(max(0.0, lo[1] - grow))
        x1, y1 = int(min(w, hi[0] + grow)), int(min(h, hi[1] + grow))
        if x1 - x0 < 16 or y1 - y0 < 16:
            return None
        return x0, y0, x1, y1


def _check_face(face: object) -> str:
    if face not in FACES:
        raise ValueError(f"the target face is 'side' or 'top', got {face!r}")
    return str(face)


def _upright(R: Array, up: Array) -> Array:
    """R turned about its own z by the quarter turn that brings its y nearest `up`."""
    best, score = R, -2.0
    for Q in _QUARTER:
        Rq = R @ Q
        s = float(Rq[:, 1] @ up)
        if s > score:
            best, score = Rq, s
    return best


def _quarter_turn_distance(R: Array, R_ref: Array) -> float:
    """Rotation angle from R_ref to R, minimised over R's in-plane quarter turns (a square
    marker's pose is defined up to them before `_upright` fixes one)."""
    return min(matrix_angle(R @ Q, R_ref) for Q in _QUARTER)
