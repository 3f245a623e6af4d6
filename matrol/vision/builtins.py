r"""The vision builtins a MatRoL program and its `!` escapes call: atks, atk_scan, vsm_Rot,
vsm_config.

    ! atks('A')                               % track the cube with letter A
    ! atks('O', near=[0.6, 0.1, 0.33])        % the O cube nearest that point
    ! [xc,ex,ey] = vsm_Rot(atk_pos,atk_rot)   % the servo's goal from a frame (Eq. 6)
    ! vsm_config(Kg=0.4, timeout=3)           % change the servo's parameters
    ! vsm_config(face='top')                  % servo onto the top face, grasp from above
    ! cubes = atk_scan()                      % every cube in view, with its base pose

atks(pattern, near=None) selects the tracked pattern, a letter (atks() or atks('') stops
the camera). `near`, a point [x y z], a frame [x y z qw qx qy qz], a 4x4 or an atk_scan
entry, in base coordinates: of the cubes with that letter, follow the one nearest it, and
keep to that one (matrol.vision.tracker, "Which cube").

atk_scan() renders the wrist camera once, now, and returns the cubes it sees as a list of
SeenCube (matrol.vision.scan), sorted by letter then x then y, one entry per cube (its
faces merged, repeated letters as separate entries), each with `letter`, `pos` (centre,
base frame, m), `yaw` (rad, in (-pi/4, pi/4]), `upright`, `tilt`, `faces` and `frame`
(the cube as a MatRoL frame: pos and the yaw-only orientation). It sets atk_seen_letters
to their letters, sorted, one per cube ('ABOO'). It does not change what atks tracks.

Namespace variables, updated at every delivered camera frame while a pattern is tracked:

    atk_pos    marker centre in the camera frame, m (3,)          } of the tracked face,
    atk_rot    marker rotation, camera <- marker (3, 3)           } last time it was seen
    atk_seen   whether the pattern was seen in the latest frame
    atk_time   capture time of the last frame that saw it, s (nan before)

and, by atk_scan, atk_seen_letters (the letters of the cubes it found, sorted).

vsm_Rot(atk_pos, atk_rot) returns [xc, ex, ey]: xc the goal D of the latest measurement,
the TCP pose the correction leads to (base frame), as a MatRoL frame [x y z qw qx qy qz]
(matrol.geometry.pose.pose_to_frame); ex the remaining position error (m) and ey the
remaining orientation error (rad), as the camera saw them (matrol.vision.servo). The arm
follows D smoothly, every tick, at the rate lambda = -ln(1 - K_g) f (Arm.follow,
matrol.motion.follow). vsm_Rot is meant to be called every tick in a loop, as the listing
does; it gives the arm a new goal only when a new measurement has arrived since its last
call and otherwise returns its previous answer. While the pattern is not seen (a lost or
blind frame) no goal is given: the arm goes on to the last one and rests there. After
`timeout` seconds without a sighting (counted from the later of the last sighting and the
start of the servo episode) it raises VisionError naming the pattern, which the
interpreter reports as a runtime error at the escape's line.

Servo parameters (vsm_config; docs/vision.md):

    Kg        K_g, the fraction of the correction applied per camera frame      0.5
    standoff  distance from the grasp pose back along tool z, m                 0.15
    face      'side' (the listing's) or 'top': the face the tracker follows and the
              default grasp comes through                                      'side'
    grip      the grasp pose of the TCP in the tracked face's marker frame (4x4, or a
              frame); default: at the cube centre, tool z into the face; on a side
              face tool x up the face (+marker y, the camera's side), so the fingers
              close horizontally; on the top, tool x along marker x in the quarter
              turn the tracker gives it (nearest the tool's x when tracking starts),
              so the fingers close on the side faces nearest the tool's y
    incline   tilt of the approach, rad, the grasp pose turned through the cube centre
              by this angle: on a side face about the marker's x axis, so that tool z
              points down into the cube; on the top about the grasp's tool y (the
              fingers' axis), tool z leaning toward -tool x. None: the face's default,
              15 deg on a side face, 0 on the top
    T_d       the desired marker pose in the camera frame (4x4); by default it
              follows from grip, standoff and the nominal camera mount:
              T_d = (G T_m)^-1 with G = grip Trans(0, 0, -standoff)
    timeout   seconds without a sighting before vsm_Rot gives up               2.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from matrol.vision.selection import FACES

Array = NDArray[np.float64]

DEFAULT_GAIN = 0.5
DEFAULT_STANDOFF = 0.15
DEFAULT_TIMEOUT = 2.0
DEFAULT_INCLINE = math.radians(15.0)
"""Approach tilt. The listing departs from the grasp along the tool axis (TDEPART
[0 0 -0.1]): level, that would drag the cube along the table; at 15 deg it lifts it 26 mm,
which keeps it clear of the table's near edge on the way to FRAME 2. The cube then hangs
tilted by the incline at FRAME 2, and lands 9 mm beyond it (docs/vision.md)."""
VISION_NAMES = ("atks", "atk_scan", "vsm_Rot", "vsm_config")


class VisionError(RuntimeError):
    """A vision failure the program sees as a runtime error (pattern lost, no camera)."""


def _default_grip(cube_size: float, face: str = "side") -> Array:
    """TCP at the cube centre, tool z = -marker z (into the face). A side face: tool x =
    +marker y (up the face, where the camera sits), tool y = +marker x, so the fingers
    close horizontally. The top face: tool x = +marker x, tool y = -marker y (the
    tracker turns the marker frame so that its x is the quarter turn nearest tool x)."""
    G = np.eye(4)
    if face == "top":
        G[:3, :3] = np.diag([1.0, -1.0, -1.0])
    else:
        G[:3, :3] = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    G[:3, 3] = [0.0, 0.0, -cube_size / 2]
    return G


@dataclass
class ServoConfig:
    """The settable servo parameters (module docstring)."""

    Kg: float = DEFAULT_GAIN
    standoff: float = DEFAULT_STANDOFF
    timeout: float = DEFAULT_TIMEOUT
    incline: float | None = None
    """As set; None: DEFAULT_INCLINE for a side face, 0 for the top (`incline_in_effect`)."""
    face: str = "side"
    cube_size: float = 0.05
    marker_length: float = 0.0375
    grip: Array | None = None
    T_d: Array | None = None

    @property
    def incline_in_effect(self) -> float:
        if self.incline is not None:
            return self.incline
        return 0.0 if self.face == "top" else DEFAULT_INCLINE

    def grasp_in_marker(self) -> Array:
        """The grasp TCP pose in the marker frame (incline applied)."""
        if self.grip is None:
            G = _default_grip(self.cube_size, self.face)
        else:
            G = np.array(self.grip, float)
        incline = self.incline_in_effect
        if incline:
            # A side face: turn about the marker's x axis through the cube centre, so tool
            # z points down into the cube by `incline` (marker y is up on a side face).
            # The top face: about the grasp's tool y (the fingers' closing axis) through
            # the centre, tool z leaning toward -tool x, as on a side face.
            from matrol.geometry.rotations import rotation_exp

            axis = G[:3, 1] if self.face == "top" else np.array([1.0, 0.0, 0.0])
            turn = np.eye(4)
            turn[:3, :3] = rotation_exp(-incline * axis)
            centre = np.eye(4)
            centre[2, 3] = -self.cube_size / 2
            G = centre @ turn @ np.linalg.inv(centre) @ G
        return G

    def grip_in_marker(self, mount: Array | None = None) -> Array:
        """The servo's goal: the TCP pose in the marker frame, standoff back from the grasp
        (or, when T_d is set, the pose T_d implies through `mount`)."""
        if self.T_d is not None and mount is not None:
            from matrol.geometry.pose import transform_inverse

            return transform_inverse(np.asarray(self.T_d, float)) @ transform_inverse(mount)
        back = np.eye(4)
        back[2, 3] = -self.standoff
        return self.grasp_in_marker() @ back

    def as_dict(self) -> dict:
        return {
            "Kg": self.Kg,
            "standoff": self.standoff,
            "timeout": self.timeout,
            "incline": self.incline_in_effect,
            "face": self.face,
            "grip": None if self.grip is None else np.asarray(self.grip).tolist(),
            "T_d": None if self.T_d is None else np.asarray(self.T_d).tolist(),
        }


def _transform(value, what: str) -> Array | None:
    """vsm_config's grip or T_d as a 4x4 transform, from a frame value or a matrix."""
    if value is None:
        return None
    from matrol.geometry.pose import frame_to_pose, pose_to_matrix

    try:
        return pose_to_matrix(frame_to_pose(value))
    except ValueError as exc:
        raise ValueError(f"vsm_config: {what}: {exc}") from None


class _Servo:
    """vsm_Rot's state across calls within a run: each new measurement's goal D goes to
    the arm's follower (Arm.follow), which moves the reference toward it every tick."""

    def __init__(self, session) -> None:
        self.session = session
        self.pbvs = None
        self.used_frame = -1
        self.result: list | None = None

    def start(self) -> None:
        """A new episode (or new parameters): the goal is the TCP until a measurement."""
        from matrol.geometry.pose import pose_to_frame
        from matrol.vision.servo import PBVS, desired_marker_in_camera

        s = self.session
        mount = s.camera.mount
        T_d = desired_marker_in_camera(s.config.grip_in_marker(mount), mount)
        self.pbvs = PBVS(T_d, mount, s.config.Kg, s.rate)
        self.used_frame = -1
        self.result = [pose_to_frame(s.arm.here()), math.inf, math.inf]

    def __call__(self, atk_pos=None, atk_rot=None) -> list:
        from matrol.geometry.pose import matrix_to_pose, pose_to_frame

        s = self.session
        tr = s.tracker
        if tr is None or tr.marker is None:
            raise VisionError("vsm_Rot: no pattern is tracked; call atks('A') first")
        arm = s.arm
        now = arm.time
        ep = s.episode
        if ep is None:
            ep = s.open_episode(tr.pattern)
            self.start()
        ep.t_end = now
        seen = tr.last_seen
        since = ep.t_start if seen is None else max(seen.t_capture, ep.t_start)
        if now - since > s.config.timeout:
            raise VisionError(
                f"pattern {tr.pattern!r} not seen for {now - since:.1f} s: vsm_Rot gave up "
                f"after its {s.config.timeout:g} s timeout"
            )
        if seen is None or seen.frame == self.used_frame:
            # No new measurement (none yet, a lost frame, or blind): no new goal. The arm
            # goes on to the last one (in base coordinates, still where the cube is),
            # smoothly, and comes to rest there.
            return self.result
        self.used_frame = seen.frame
        T_c = _measured(atk_pos, atk_rot, seen.T_c)
        step = self.pbvs.step(T_c, seen.T_r)
        goal = matrix_to_pose(step.goal)
        arm.follow(goal, self.pbvs.rate)
        s.note_step(step, seen.t_capture)
        self.result = [pose_to_frame(goal), step.ex, step.ey]
        return self.result


def _measured(pos, rot, fallback: Array) -> Array:
    """T_c from the program's atk_pos / atk_rot (what it passed), else the tracker's."""
    try:
        p = np.asarray(pos, dtype=float).reshape(3)
        R = np.asarray(rot, dtype=float).reshape(3, 3)
    except (TypeError, ValueError):
        return fallback
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(R))):
        return fallback
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _near_point(near) -> Array | None:
    """atks' `near` as a base-frame point: a 3-vector, a frame [x y z qw qx qy qz] or a
    4x4 (their position), or an atk_scan entry (its centre)."""
    from matrol.vision.scan import SeenCube

    if near is None:
        return None
    if isinstance(near, SeenCube):
        return near.pos
    try:
        v = np.asarray(near, dtype=float)
    except (TypeError, ValueError):
        v = np.empty(0)
    if v.shape == (4, 4):
        v = v[:3, 3]
    elif v.size in (3, 7):
        v = v.ravel()[:3]
    else:
        v = np.empty(0)
    if v.size != 3 or not np.all(np.isfinite(v)):
        raise VisionError(
            f"atks: near is a point [x y z] or a frame in base coordinates, got {near!r}"
        )
    return v


def install(ns: dict, session) -> None:
    """Bind the vision builtins of `session` into a program namespace."""
    from matrol.robots import markers

    servo = _Servo(session)
    session.servo = servo

    def atks(pattern=None, near=None) -> None:
        """Select the tracked pattern (a cube letter), with `near` (a point or a frame in
        base coordinates, or an atk_scan entry) the cube of that letter nearest it;
        atks() or atks('') stops tracking."""
        if pattern is None or (isinstance(pattern, str) and pattern == ""):
            if session.tracker is not None:
                session.tracker.select(None, session.arm.time)
            session.close_episode()
            return
        if not isinstance(pattern, str):
            raise VisionError(f"atks: a pattern is a letter such as 'A', got {pattern!r}")
        markers.marker_id(pattern)  # ValueError naming it when there is no such marker
        point = _near_point(near)
        tracker = session.ensure_tracker()
        tracker.select(pattern.upper(), session.arm.time, point)
        session.close_episode()
        ns["atk_seen"] = False

    def vsm_config(**changes) -> dict:
        """Read (no arguments) or set the servo parameters; returns them all."""
        cfg = session.config
        for key, value in changes.items():
            if key == "Kg":
                value = float(value)
                if not 0.0 < value <= 1.0:
                    raise ValueError(f"vsm_config: Kg must be in (0, 1], got {value}")
                cfg.Kg = value
            elif key == "incline" and value is None:
                cfg.incline = None  # back to the face's default
            elif key == "face":
                if value not in FACES:
                    raise ValueError(f"vsm_config: face is 'side' or 'top', got {value!r}")
                cfg.face = value
                if session.tracker is not None:
                    session.tracker.set_face(value)
            elif key in ("standoff", "timeout", "incline"):
                value = float(value)
                if key == "timeout" and not value > 0.0:
                    raise ValueError("vsm_config: timeout must be positive")
                setattr(cfg, key, value)
            elif key in ("grip", "T_d"):
                setattr(cfg, key, _transform(value, key))
            else:
                raise ValueError(
                    f"vsm_config: no parameter {key!r}; the parameters are Kg, standoff, "
                    "timeout, incline, face, grip, T_d"
                )
        if changes and session.episode is not None:
            servo.start()  # new parameters take effect from the current pose
        return cfg.as_dict()

    ns["atks"] = atks
    ns["atk_scan"] = session.scan
    ns["vsm_Rot"] = servo
    ns["vsm_config"] = vsm_config
    ns.setdefault("atk_seen", False)
    ns.setdefault("atk_time", math.nan)


def install_unavailable(ns: dict, backend_name: str) -> None:
    """Vision builtins for a backend without a camera: each explains and fails."""

    def unavailable(*_args, **_kwargs):
        raise VisionError(
            f"the {backend_name} backend has no camera: vision needs the simulator "
            "(matrol run --sim)"
        )

    for name in VISION_NAMES:
        ns[name] = unavailable
