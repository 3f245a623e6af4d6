r"""The visual servo law of Nemec 2010, Eq. 6, as position-based visual servoing (PBVS).

Frames (4x4 homogeneous transforms):

    T_r   the TCP in the base frame, when the image was captured;
    T_m   the camera in the TCP frame (the mount; the scene's nominal value);
    T_c   the marker in the camera frame, measured (atk_pos, atk_rot);
    T_d   the marker in the camera frame wanted at the end of servoing.

The marker is fixed in the world, at T_r T_m T_c. The camera sees it as T_d from the
camera pose T_r T_m T_c T_d^-1, i.e. after the camera moves by E_c = T_c T_d^-1 in its
own frame. For the TCP that is the move

    E = T_m T_c T_d^-1 T_m^-1          (TCP frame),

and the goal is D = T_r E. With the camera at the TCP (T_m = I) this is the paper's
Eq. 6, T_x = T_r K_g T_c T_d^-1, once K_g is read as Corke's PBVS gain: the fraction of
the correction applied per camera frame,

    E^{K_g} = (R_E^{K_g}, K_g p_E)  (rotation angle and translation both scaled),

so the error decays as (1 - K_g)^k over frames k. The fixed point, T_c = T_d, does not
depend on T_m: a mount error only rotates the direction of each correction a little, which
is why the method needs no precise hand-eye calibration (the grasp is then off by the
mount error itself, not by the robot's or the cell's calibration errors).

The correction is applied to the reference the controller tracks, T_ref (the previous
T_x, or the TCP on the first step):

    T_x = T_ref (T_ref^-1 D)^{K_g}.

For an arm that tracks its reference (the paper's 700 Hz loop) T_ref = T_r and this is
Eq. 6 exactly. For a real arm lagging its reference it keeps the loop's decay at
(1 - K_g) per frame: correcting from the lagging T_r would re-apply, every frame, the part
of the previous correction the arm has not executed yet, and slow the loop (at K_g = 0.5
with a 50 ms controller the slowest pole goes from 0.5 to 0.81 per frame). D uses T_r at
capture, so the arm's motion during the frame of latency does not bias it.

The step T_ref -> T_x is rate limited: its translation by v_max / f and its rotation by
w_max / f (f the camera rate), and it grows by at most a_max / f^2 (alpha_max / f^2) per
frame, the two scaled together so the TCP keeps a straight line. The limits are the
program's SPEED and ACC times the robot's, so a large first correction (from the
observation pose, tens of centimetres) moves like a MOVE would, not as a step.

Errors reported to the program: ex = |p_E| (m) and ey = angle(R_E) (rad), the TCP's
remaining move as the camera saw it at capture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from matrol.motion.pose import transform_inverse
from matrol.motion.rotations import rotation_angle, rotation_exp, rotation_log

Array = NDArray[np.float64]


def fraction(E: Array, s: float) -> Array:
    """E^s: the translation scaled by s, the rotation angle scaled by s (same axis)."""
    out = np.eye(4)
    out[:3, :3] = rotation_exp(s * rotation_log(E[:3, :3]))
    out[:3, 3] = s * E[:3, 3]
    return out


def pose_errors(E: Array) -> tuple[float, float]:
    """(|p_E| m, angle(R_E) rad) of a relative transform E."""
    x, y, z = E[:3, 3].tolist()
    return math.hypot(x, y, z), rotation_angle(E[:3, :3])


def desired_marker_in_camera(grip_in_marker: Array, mount: Array) -> Array:
    """T_d from the wanted TCP pose in the marker frame and the camera mount:
    camera in marker = G T_m, so T_d = (G T_m)^-1."""
    return transform_inverse(grip_in_marker @ mount)


@dataclass
class ServoLimits:
    """Per-second limits of the reference's motion (the program's SPEED/ACC applied)."""

    v: float = 0.5
    """m/s."""
    w: float = 1.0
    """rad/s."""
    a: float = 1.0
    """m/s^2."""
    alpha: float = 2.0
    """rad/s^2."""


@dataclass
class ServoStep:
    """One application of the law."""

    target: Array
    """T_x, the new reference (4x4, base frame)."""
    goal: Array
    """D = T_r E, where the camera says the TCP should end (4x4)."""
    ex: float
    """|p_E|, m."""
    ey: float
    """angle(R_E), rad."""


class PBVS:
    """Eq. 6 with a fraction gain and rate limits; one `step` per new camera measurement.

    `gain` is K_g in (0, 1]; `T_d` the desired marker pose in the camera frame; `mount`
    the nominal camera pose in the TCP frame; `rate` the camera rate, Hz.
    """

    def __init__(self, T_d: Array, mount: Array, gain: float, rate: float) -> None:
        self.T_d = np.asarray(T_d, dtype=float)
        self.mount = np.asarray(mount, dtype=float)
        self._mount_inv = transform_inverse(self.mount)
        self._T_d_inv = transform_inverse(self.T_d)
        if not 0.0 < gain <= 1.0:
            raise ValueError(f"the servo gain K_g must be in (0, 1], got {gain}")
        self.gain = float(gain)
        self.period = 1.0 / float(rate)
        self._last_trans = 0.0  # the previous step's length, m and rad
        self._last_rot = 0.0

    def reset(self) -> None:
        """A new episode: the reference starts at rest."""
        self._last_trans = self._last_rot = 0.0

    def correction(self, T_c: Array) -> Array:
        """E = T_m T_c T_d^-1 T_m^-1: the TCP move (TCP frame) that brings T_c to T_d."""
        return self.mount @ T_c @ self._T_d_inv @ self._mount_inv

    def step(self, T_c: Array, T_r: Array, T_ref: Array, limits: ServoLimits) -> ServoStep:
        """The new reference from a measurement T_c taken with the TCP at T_r."""
        E = self.correction(T_c)
        ex, ey = pose_errors(E)
        goal = T_r @ E
        # T_ref^-1 D, the reference's remaining move, in the reference's frame.
        rel = transform_inverse(T_ref) @ goal
        d_trans, d_rot = pose_errors(rel)
        s = self.gain
        trans, rot = s * d_trans, s * d_rot
        T = self.period
        # Speed, then growth (acceleration) of the per-frame step; one factor for both
        # keeps the translation and the rotation in step (a straight line).
        cap = 1.0
        for want, vmax, amax, last in (
            (trans, limits.v, limits.a, self._last_trans),
            (rot, limits.w, limits.alpha, self._last_rot),
        ):
            allowed = min(vmax * T, last + amax * T * T)
            if want > allowed > 0.0:
                cap = min(cap, allowed / want)
            elif allowed <= 0.0 and want > 0.0:
                cap = 0.0
        s *= cap
        self._last_trans, self._last_rot = s * d_trans, s * d_rot
        target = T_ref @ fraction(rel, s)
        return ServoStep(target, goal, ex, ey)
