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

The law is applied in continuous time (matrol.motion.follow): each camera frame gives the
goal D, in base coordinates, and every control tick the arm's desired pose x_d moves
toward the latest D at the rate

    lambda = -ln(1 - K_g) f,

so the error decays by (1 - K_g) per camera period, as the discrete law
T_x = T_r (T_r^-1 D)^{K_g} would make it. For a resting marker D is nearly constant (it
changes with the camera noise and the estimate), so the reference has no 30 Hz staircase;
the follower's speed, braking curve, acceleration and jerk limits come from the program's
SPEED and ACC times the robot's. D uses T_r at capture, so the frame of latency does not
bias it, and it does not depend on how far the arm lags its reference.

Errors reported to the program: ex = |p_E| (m) and ey = angle(R_E) (rad), the TCP's
remaining move as the camera saw it at capture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from matrol.geometry.pose import transform_inverse
from matrol.geometry.rotations import rotation_angle, rotation_exp, rotation_log
from matrol.motion.follow import servo_rate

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
class ServoStep:
    """One measurement through the law."""

    goal: Array
    """D = T_r E, where the camera says the TCP should end (4x4)."""
    ex: float
    """|p_E|, m."""
    ey: float
    """angle(R_E), rad."""


class PBVS:
    """Eq. 6: the goal D of each new camera measurement (`step`), and the rate lambda at
    which the arm follows it.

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
        self.rate = servo_rate(self.gain, float(rate))
        """lambda, 1/s (matrol.motion.follow.servo_rate)."""

    def correction(self, T_c: Array) -> Array:
        """E = T_m T_c T_d^-1 T_m^-1: the TCP move (TCP frame) that brings T_c to T_d."""
        return self.mount @ T_c @ self._T_d_inv @ self._mount_inv

    def step(self, T_c: Array, T_r: Array) -> ServoStep:
        """The goal D = T_r E from a measurement T_c taken with the TCP at T_r."""
        E = self.correction(T_c)
        ex, ey = pose_errors(E)
        return ServoStep(T_r @ E, ex, ey)
