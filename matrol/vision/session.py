r"""Vision in one run: the tracker on the run's clock, the vision builtins, the servo report.

`attach(run)` is the composition root's one entry point (matrol.session.build_run). A
backend without a wrist camera (the kinematic one) gets no session, so a run without
vision pays nothing; the vision builtins are still defined there and fail with a message
saying why. With a camera (matrol.robots.backend.WristCamera), `attach` installs the
builtins (matrol.vision.builtins) into the program's namespace and adds
`VisionSession.tick` as the scheduler's first tick hook, where it also writes the servo's
last errors into the tick state for the hooks after it; nothing heavy (cv2, the renderer)
is loaded until the program calls atks.

Servo episodes (the report's "servo" list). An episode starts at the first vsm_Rot call
after atks and ends when the program commands another motion (a MOVE, TDEPART, ... : the
arm is busy with something other than the servo's setpoint), when atks selects again, or
when the run ends; its t_end is the time of its last vsm_Rot call. While it is open the
ground truth is sampled every control tick: the true TCP against the desired TCP on the
true cube, i.e. the pose the grip parameters ask for relative to the tracked face of the
cube where the simulator has it. t_5mm_6deg and t_1mm_1deg are the times (from t_start)
after which that error stayed within 5 mm and 6 deg (1 mm and 1 deg) until t_end; null
when it never did.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from matrol.geometry.pose import pose_to_matrix, transform_inverse
from matrol.robots.backend import ObjectPoses, WristCamera
from matrol.runtime.watchdog import exempt
from matrol.vision.servo import ServoStep, pose_errors

Array = NDArray[np.float64]

THRESHOLDS = {"t_5mm_6deg": (0.005, math.radians(6.0)), "t_1mm_1deg": (0.001, math.radians(1.0))}


@dataclass
class Episode:
    """One servo episode, with its ground-truth and camera error series (Fig. 7)."""

    pattern: str
    t_start: float
    t_end: float
    t: list[float] = field(default_factory=list)
    pos_err: list[float] = field(default_factory=list)
    ori_err: list[float] = field(default_factory=list)
    cam_t: list[float] = field(default_factory=list)
    cam_ex: list[float] = field(default_factory=list)
    cam_ey: list[float] = field(default_factory=list)
    desired: Array | None = None
    """Desired TCP (4x4) on the true cube; None until the face is known."""

    def settle_time(self, pos: float, ori: float) -> float | None:
        """Time from t_start after which the error stayed within (pos, ori) until t_end."""
        t_in = None
        for t, p, o in zip(self.t, self.pos_err, self.ori_err, strict=True):
            if t > self.t_end + 1e-9:
                break
            if p <= pos and o <= ori:
                if t_in is None:
                    t_in = t
            else:
                t_in = None
        return None if t_in is None else t_in - self.t_start

    def summary(self) -> dict:
        last = None
        for i in range(len(self.t) - 1, -1, -1):
            if self.t[i] <= self.t_end + 1e-9:
                last = i
                break
        out = {"pattern": self.pattern, "t_start": self.t_start, "t_end": self.t_end}
        for key, (p, o) in THRESHOLDS.items():
            out[key] = self.settle_time(p, o)
        out["final_pos_err_m"] = None if last is None else self.pos_err[last]
        out["final_ori_err_rad"] = None if last is None else self.ori_err[last]
        return out


class VisionSession:
    """The per-run vision state; see the module docstring."""

    def __init__(
        self,
        arm,
        namespace: dict,
        camera_factory: Callable[[], object],
        *,
        rate: float = 30.0,
        noise: float = 1.0,
        seed: int | None = 0,
        truth: Callable[[str], list[Array]] | None = None,
        latency_frames: int = 1,
        drop: float = 0.0,
        occlude: Sequence[Sequence[float]] = (),
        tracker=None,
    ) -> None:
        from matrol.vision.builtins import ServoConfig, install
        from matrol.vision.tracker import check_faults

        if not rate > 0.0:
            raise ValueError(f"--camera-rate must be positive, got {rate:g}")
        if noise < 0.0:
            raise ValueError(f"--camera-noise must be >= 0, got {noise:g}")
        self.drop, self.occlude = check_faults(drop, occlude)
        """Camera faults for the tracker: P(frame lost), windows [t0, t1] with nothing seen."""
        self.arm = arm
        self.ns = namespace
        self._camera_factory = camera_factory
        self.rate = float(rate)
        self.noise = float(noise)
        self.seed = seed
        self.latency_frames = latency_frames
        self.truth = truth
        self.tracker = tracker
        """The measurement source with its selection path: the simulated camera's
        Tracker, built on first use, or the tracker link's LinkTracker, given."""
        self.camera = None if tracker is None else tracker.camera
        if tracker is not None:
            self.rate = tracker.rate
        self.config = ServoConfig()
        self.episodes: list[Episode] = []
        self.episode: Episode | None = None
        self.servo = None  # matrol.vision.builtins.Servo, made with the tracker
        install(namespace, self)

    # --- lazily built -------------------------------------------------------------------

    def ensure_tracker(self):
        """The tracker, built on first use (imports cv2, creates the renderer)."""
        if self.tracker is None:
            with exempt():  # cv2's import and the renderer: matrol's set-up, not the program's
                self._build_tracker()
        return self.tracker

    def _build_tracker(self) -> None:
        from matrol.robots import markers
        from matrol.vision.detect import MarkerDetector
        from matrol.vision.tracker import Tracker

        cam = self.camera = self._camera_factory()
        cam.capture()  # the renderer's creation (EGL) is set-up too: not in a later tick
        side = getattr(cam, "marker_length", None) or self.config.marker_length
        detector = MarkerDetector(markers.DICTIONARY, cam.intrinsics, side)
        self.tracker = Tracker(
            cam, detector, markers.marker_id, self.arm.here, rate=self.rate,
            latency_frames=self.latency_frames, noise=self.noise, seed=self.seed,
            face=self.config.face, cube_size=self.config.cube_size, drop=self.drop,
            occlude=self.occlude,
        )  # fmt: skip

    def scan(self) -> list:
        """atk_scan: the cubes in one frame taken now (matrol.vision.scan), sorted by
        letter; sets the namespace's atk_seen_letters to their letters, sorted."""
        from matrol.robots import markers
        from matrol.vision.scan import scan_cubes

        tracker = self.ensure_tracker()
        gray, T_r = tracker.snapshot(self.arm.time)
        cubes = scan_cubes(gray, tracker.detector, T_r @ self.camera.mount,
                           self.config.cube_size, markers.letter_of)  # fmt: skip
        self.ns["atk_seen_letters"] = "".join(c.letter for c in cubes)
        return cubes

    # --- per tick -----------------------------------------------------------------------

    def tick(self, state=None) -> None:
        """After every control tick: camera frames, namespace updates, episode watch; the
        servo's last errors into `state` (a matrol.runtime.scheduler.TickState)."""
        if state is not None:
            errors = self.last_errors()
            state.servo_pos_err, state.servo_ori_err = errors or (math.nan, math.nan)
        tracker = self.tracker
        if tracker is None or tracker.marker is None:
            return
        now = self.arm.time
        m = tracker.tick(now, self.arm.busy)
        if m is not None:
            ns = self.ns
            ns["atk_seen"] = m.seen
            if m.seen:
                T = m.T_c
                ns["atk_pos"] = T[:3, 3].copy()
                ns["atk_rot"] = T[:3, :3].copy()
                ns["atk_time"] = m.t_capture
        ep = self.episode
        if ep is not None:
            if self.arm.busy:  # another motion took over: the servo loop was left
                self.close_episode()
            else:
                self._record_truth(ep, now, m)

    def _record_truth(self, ep: Episode, now: float, m) -> None:
        if self.truth is None:
            return
        if ep.desired is None or (m is not None and m.seen):
            ep.desired = self._desired_on_truth(ep.pattern)
            if ep.desired is None:
                return
        tcp = pose_to_matrix(self.arm.here())
        p, o = pose_errors(transform_inverse(ep.desired) @ tcp)
        ep.t.append(now)
        ep.pos_err.append(p)
        ep.ori_err.append(o)

    def _desired_on_truth(self, pattern: str) -> Array | None:
        """The desired TCP on the true cube: of the pattern's cubes the one nearest the
        tracked cube, its face nearest the tracked one, in the tracked quarter turn."""
        from matrol.geometry.rotations import matrix_angle
        from matrol.robots import markers
        from matrol.vision.selection import QUARTER, upright

        cubes = self.truth(pattern)
        face = self.tracker.selector.lock if self.tracker is not None else None
        if not cubes or face is None:
            return None
        cube = min(cubes, key=lambda C: float(np.linalg.norm(C[:3, 3] - face.centre)))
        side = self.config.cube_size
        n_est = face.T_world[:3, 2]
        best = max(
            (cube @ markers.marker_in_cube(f, side) for f in markers.FACES),
            key=lambda M: float(M[:3, 2] @ n_est),
        )
        M = best.copy()
        if self.config.face == "top":
            R_est = face.T_world[:3, :3]
            M[:3, :3] = min((best[:3, :3] @ Q for Q in QUARTER),
                            key=lambda R: matrix_angle(R, R_est))  # fmt: skip
        else:
            M[:3, :3] = upright(best[:3, :3], np.array([0.0, 0.0, 1.0]))
        return M @ self.config.grip_in_marker(self.camera.mount)

    # --- episodes -----------------------------------------------------------------------

    def open_episode(self, pattern: str) -> Episode:
        now = self.arm.time
        ep = Episode(pattern, now, now)
        self.episode = ep
        self.episodes.append(ep)
        return ep

    def close_episode(self) -> None:
        self.episode = None

    def note_step(self, step: ServoStep, t_capture: float) -> None:
        ep = self.episode
        if ep is not None:
            ep.cam_t.append(t_capture)
            ep.cam_ex.append(step.ex)
            ep.cam_ey.append(step.ey)

    def last_errors(self) -> tuple[float, float] | None:
        """The open episode's last camera errors (ex m, ey rad), None while none."""
        ep = self.episode
        return (ep.cam_ex[-1], ep.cam_ey[-1]) if ep is not None and ep.cam_ex else None

    def close(self) -> None:
        """Free the tracker link's socket (the simulated camera is the backend's)."""
        close = getattr(self.tracker, "close", None)
        if close is not None:
            close()

    def report(self) -> list[dict]:
        return [ep.summary() for ep in self.episodes]

    def camera_stats(self) -> dict:
        """The report's "camera": frames processed, and with any, their detection times;
        the frames lost (--camera-drop) and those seen blind (--camera-occlude)."""
        tr = self.tracker
        if tr is None:
            return {"frames": 0, "dropped": 0, "occluded": 0}
        stats = tr.stats
        out: dict = {"frames": stats.frames}
        if stats.detect_s:
            d = np.array(stats.detect_s) * 1e3
            out["detect_ms_median"] = float(np.median(d))
            out["detect_ms_p95"] = float(np.percentile(d, 95))
        out["dropped"] = stats.dropped
        out["occluded"] = stats.occluded
        link = getattr(tr, "report_fields", None)
        if link is not None:
            out["link"] = link()
        return out


class BackendCamera:
    """A backend's wrist camera (matrol.robots.backend.WristCamera) as the tracker's camera."""

    def __init__(self, backend: WristCamera) -> None:
        from matrol.vision.detect import CameraIntrinsics

        K = backend.camera_matrix()
        w, h = backend.camera_size
        self.intrinsics = CameraIntrinsics(w, h, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        self.mount = backend.camera_in_tool()
        self._backend = backend
        self._buf = np.empty((h, w, 3), np.uint8)

    def capture(self) -> NDArray[np.uint8]:
        return self._backend.render_wrist_camera(out=self._buf)


def _backend_truth(backend) -> Callable[[str], list[Array]] | None:
    if not isinstance(backend, ObjectPoses):
        return None

    def truth(pattern: str) -> list[Array]:
        letter = pattern.upper()  # keys are the letter, then O_2, O_3, ... for repeats
        poses = backend.object_poses()
        return [pose_to_matrix(p) for k, p in poses.items() if k.split("_")[0] == letter]

    return truth


def attach(
    run,
    rate: float = 30.0,
    noise: float = 1.0,
    seed: int | None = 0,
    *,
    drop: float = 0.0,
    occlude: Sequence[Sequence[float]] = (),
    link=None,
) -> VisionSession | None:
    """Give `run` its vision session if its backend has a wrist camera or `link` is a
    connected tracker link (matrol.links.remote_vision.LinkTracker); else None, and the
    vision builtins explain that there is no camera. The session's tick becomes the
    scheduler's first hook, so the hooks after it see this tick's servo errors. `drop` and
    `occlude` are the camera faults (matrol.vision.tracker)."""
    backend = run.backend
    if link is not None:
        session = VisionSession(run.arm, run.namespace, lambda: None, rate=link.rate,
                                truth=_backend_truth(backend), tracker=link)  # fmt: skip
        run.scheduler.hooks.insert(0, session.tick)
        return session
    if not isinstance(backend, WristCamera):
        from matrol.vision.builtins import install_unavailable

        install_unavailable(run.namespace, backend.name)
        return None
    session = VisionSession(
        run.arm, run.namespace, lambda: BackendCamera(backend), rate=rate, noise=noise,
        seed=seed, truth=_backend_truth(backend), drop=drop, occlude=occlude,
    )  # fmt: skip
    run.scheduler.hooks.insert(0, session.tick)
    return session
