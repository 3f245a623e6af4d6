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

What the frame shows. The tracker is the clock and the faults around two parts: a
measurement source, `CameraSource` (the wrist camera's image, its noise, the ArUco
detection of the selected marker and each detection's planar-pose solutions), and the
selection path, matrol.vision.selection.Selector (which solution, which face, which
cube), which the tracker link (matrol.links.remote_vision) feeds the same way. The
source looks first in a window around where the selector predicts the tracked face
(the camera's motion is known), then everywhere; the chosen detection's corners are
refined from the marker's edges (detect.refine_edges) before its pose is final.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from matrol.vision.detect import (
    CameraIntrinsics,
    MarkerDetector,
    refine_edges,
    square_object_points,
)
from matrol.vision.selection import Candidate, Measurement, Selector, Sighting

Array = NDArray[np.float64]

DEFAULT_RATE_HZ = 30.0
DEFAULT_LATENCY_FRAMES = 1
DROP_STREAM = 0x64726F70
"""Second word of the drop stream's seed, so that drops and image noise are independent."""
WINDOW_GROWTH = 1.0
WINDOW_MIN_PX = 24.0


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


class CameraSource:
    """The measurement source of the simulated wrist camera: a grey frame's sightings of
    one marker (module docstring, "What the frame shows")."""

    def __init__(self, camera: Camera, detector: MarkerDetector) -> None:
        self.camera = camera
        self.detector = detector
        self._face_corners = square_object_points(detector.marker_length)
        self._gray: NDArray[np.uint8] | None = None

    def sightings(
        self, gray: NDArray[np.uint8], marker: int, predicted: Array | None
    ) -> list[Sighting]:
        """The detections of `marker`, with their solutions; first in the window around
        the `predicted` face (camera frame, or None), failing that everywhere. The image
        is kept for `refine`."""
        self._gray = gray
        out = []
        for corners in self._detect(gray, marker, predicted):
            cands, method = self.detector.candidates(corners)
            out.append(Sighting(cands, method, corners))
        return out

    def refine(self, s: Sighting) -> list[Candidate] | None:
        """The chosen sighting's solutions from its corners refined on the marker's edges
        in the last frame; None when the refinement fails."""
        refined = refine_edges(self._gray, s.corners)
        if refined is None:
            return None
        return self.detector.candidates(refined)[0]

    def _detect(self, gray: NDArray[np.uint8], marker: int, predicted: Array | None) -> list[Array]:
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
        self.detector = detector
        self.source = CameraSource(camera, detector)
        self.selector = Selector(camera.mount, face, cube_size)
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
        self._next_frame = 0  # k of the next capture
        self._pending: list[Measurement] = []
        self.latest: Measurement | None = None
        """The last delivered measurement (seen or not)."""
        self.last_seen: Measurement | None = None
        """The last delivered measurement in which the pattern was seen."""
        self.delivered = 0
        """Measurements delivered since the pattern was selected."""
        self.stats = TrackerStats()

    @property
    def marker(self) -> int | None:
        """The selected pattern's marker id (None: nothing is tracked)."""
        return self.selector.marker

    @property
    def face(self) -> str:
        """Which face is the target: "side" or "top" (matrol.vision.selection)."""
        return self.selector.face

    # --- selection -------------------------------------------------------------------

    def select(self, pattern: str | None, now: float, near: Array | None = None) -> None:
        """Track `pattern` (a letter) from the next frame on; None stops the camera.
        `near` (base frame, m): follow the cube of that letter nearest this point."""
        self.selector.select(None if pattern is None else self._pattern_id(pattern), near)
        self.pattern = pattern
        self._pending.clear()
        self.latest = self.last_seen = None
        self.delivered = 0
        # The camera free-runs on the clock: the next frame is the next multiple of 1/f.
        self._next_frame = math.ceil(now * self.rate - 1e-9)

    def set_face(self, face: str) -> None:
        """Target the side faces or the top face from the next frame on (a new lock)."""
        self.selector.set_face(face)

    # --- the clock -------------------------------------------------------------------

    def tick(self, now: float, moving: bool = False) -> Measurement | None:
        """Call every control tick. Returns the measurement delivered now, if any.

        `moving`: the program is blocked in a motion (MOVE, TDEPART, ...) and so cannot
        look; with `skip_while_moving` no frame is rendered then (frames already taken
        are still delivered)."""
        if self.selector.marker is None:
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

        from matrol.geometry.pose import pose_to_matrix

        if self.drop > 0.0 and self._drop_rng.random() < self.drop:
            self.stats.dropped += 1
            return None
        T_r = pose_to_matrix(self._tcp_pose())
        if self.occlude and self.occluded(now):
            self.stats.occluded += 1
            return Measurement(k, now, T_r, False)
        image = self.camera.capture()
        t0 = time.perf_counter()
        gray = self._noisy_gray(image)
        selector = self.selector
        predicted = selector.predicted(T_r)
        sightings = self.source.sightings(gray, selector.marker, predicted)
        m = selector.choose(Measurement(k, now, T_r, False), sightings, predicted,
                            self.source.refine)  # fmt: skip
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
        from matrol.geometry.pose import pose_to_matrix

        T_r = pose_to_matrix(self._tcp_pose())
        image = self._noisy_gray(self.camera.capture())
        if now is not None and self.occlude and self.occluded(now):
            image = np.full_like(image, 128)
        return image, T_r
