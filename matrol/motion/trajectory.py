r"""Trajectories: desired pose x_d and twist xd_d = [v; omega] (base frame), per tick.

Straight line (MOVE): with one timing law s(t) for translation and rotation,

    p(s) = p0 + s (p1 - p0),
    q(s) = exp(s theta u / 2) (x) q0,   theta u = log(q1 (x) conj(q0)), theta in [0, pi],

which is slerp from q0 to q1 along the shortest arc with the axis u fixed in the base
frame, so the twist is exactly

    v = s_dot (p1 - p0),   omega = s_dot theta u.

s(t) is the common law (matrol.motion.timing) of the path length |p1 - p0| under the
robot's v_max, a_max and of the angle theta under w_max, alpha_max, scaled by MatRoL's
SPEED and ACC fractions; the slower of the two sets the duration.

Brake: from a desired pose and twist, decelerate at a constant rate along the current
velocity, v(t) = v0 (1 - t/T), omega(t) = omega0 (1 - t/T), with T the smallest time
that keeps |v0|/T <= a_max and |omega0|/T <= alpha_max, then hold. Position and
orientation integrate that twist exactly (omega keeps its direction).

Samplers write into the caller's preallocated buffers (x_d: 7, xd_d: 6) and compute
in plain floats: they run every control tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from matrol.geometry.pose import as_pose
from matrol.geometry.rotations import quat_conj, quat_mul, quat_to_axis_angle
from matrol.motion.timing import TimingLaw, make_common_timing

Array = NDArray[np.float64]


INTERPOLATIONS = ("cartesian", "joint")
"""TRAJECTORY's path modes: a straight line in Cartesian space (CartesianLine) or in joint
space (JointLine)."""


class CartesianTrajectory(Protocol):
    """What the runtime samples once per tick for a Cartesian motion."""

    duration: float

    def sample(self, t: float, x_d: Array, xd_d: Array) -> None:
        """Write the desired pose (7) and twist [v; omega] (6) at time t into the buffers."""
        ...


@dataclass(frozen=True)
class CartesianLimits:
    """A robot's Cartesian limits: what SPEED 1 and ACC 1 mean.

    v_max m/s, w_max rad/s, a_max m/s^2, alpha_max rad/s^2, j_max m/s^3.
    """

    v_max: float
    w_max: float
    a_max: float
    alpha_max: float
    j_max: float

    def __post_init__(self) -> None:
        for name in ("v_max", "w_max", "a_max", "alpha_max", "j_max"):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f"CartesianLimits.{name} must be finite and > 0, got {value}")

    @property
    def jw_max(self) -> float:
        """Angular jerk limit, rad/s^3: the same acceleration rise time a/j as translation."""
        return self.j_max * self.alpha_max / self.a_max


def _check_fractions(speed_frac: float, acc_frac: float) -> None:
    if not (0.0 < speed_frac <= 1.0 and 0.0 < acc_frac <= 1.0):
        raise ValueError(f"SPEED and ACC are fractions in (0, 1], got {speed_frac}, {acc_frac}")


def _turn(c: float, sx: float, sy: float, sz: float, q0: tuple[float, ...]) -> tuple[float, ...]:
    """[c, s] (x) q0: the rotation [c, s] applied to q0 in the base frame."""
    w, x, y, z = q0
    return (
        c * w - sx * x - sy * y - sz * z,
        c * x + sx * w + sy * z - sz * y,
        c * y - sx * z + sy * w + sz * x,
        c * z + sx * y - sy * x + sz * w,
    )


def _line_state(
    x_d: Array,
    xd_d: Array,
    p0: tuple[float, ...],
    d: tuple[float, ...],
    q0: tuple[float, ...],
    u: tuple[float, ...],
    a: float,
    a_dot: float,
    angle: float,
    angle_dot: float,
) -> None:
    """Write p0 + a d, exp(angle u / 2) (x) q0 and the twist [a_dot d; angle_dot u]: the
    state of a motion along a line with a fixed rotation axis (MOVE, and a brake)."""
    (px, py, pz), (dx, dy, dz), (ux, uy, uz) = p0, d, u
    half = 0.5 * angle
    sn = math.sin(half)
    x_d[:] = (px + a * dx, py + a * dy, pz + a * dz) + _turn(
        math.cos(half), sn * ux, sn * uy, sn * uz, q0
    )
    xd_d[:] = (a_dot * dx, a_dot * dy, a_dot * dz, angle_dot * ux, angle_dot * uy, angle_dot * uz)


HALF_TURN_TOL_RAD = math.radians(0.5)
"""A turn this near half a turn has two arcs of (nearly) the same length, one each way
about its axis; `CartesianLine(..., other_way=True)` takes the second."""


class CartesianLine:
    """MOVE: straight line in position, shortest-arc slerp in orientation, one s(t).

    A half turn (tool up to tool down, tool along -x to +x, as frames written with 0.707
    are) has two shortest arcs: about u by pi and about -u by pi. other_way takes the
    arc about -u (2 pi - theta), allowed within HALF_TURN_TOL_RAD of a half turn only,
    where it is as short as the first."""

    __slots__ = ("start", "goal", "timing", "duration", "half_turn", "other_way", "_p0", "_dp",
                 "_q0", "_u", "_theta")  # fmt: skip

    def __init__(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        kind: str,
        speed_frac: float,
        acc_frac: float,
        limits: CartesianLimits,
        other_way: bool = False,
    ) -> None:
        _check_fractions(speed_frac, acc_frac)
        self.start = as_pose(start)
        self.goal = as_pose(goal)
        self._p0 = tuple(self.start[:3].tolist())
        self._dp = tuple((self.goal[:3] - self.start[:3]).tolist())
        self._q0 = tuple(self.start[3:].tolist())
        axis, self._theta = quat_to_axis_angle(quat_mul(self.goal[3:], quat_conj(self.start[3:])))
        self.half_turn = is_half_turn(self._theta)
        self.other_way = other_way
        if other_way:
            if not self.half_turn:
                turn = math.degrees(self._theta)
                raise ValueError(f"a turn of {turn:.1f} deg has one shortest arc")
            axis, self._theta = -axis, 2.0 * math.pi - self._theta
        self._u = tuple(axis.tolist())
        axes = (
            (math.hypot(*self._dp), limits.v_max, limits.a_max, limits.j_max),
            (self._theta, limits.w_max, limits.alpha_max, limits.jw_max),
        )
        self.timing: TimingLaw = make_common_timing(
            kind, [(d, v * speed_frac, a * acc_frac, j * acc_frac) for d, v, a, j in axes]
        )
        self.duration = self.timing.duration

    def sample(self, t: float, x_d: Array, xd_d: Array) -> None:
        s, sd, _ = self.timing.sample(t)
        theta = self._theta
        _line_state(x_d, xd_d, self._p0, self._dp, self._q0, self._u, s, sd, s * theta, sd * theta)


def is_half_turn(theta: float) -> bool:
    """Whether a turn of theta (rad, in [0, pi]) has two arcs as short (HALF_TURN_TOL_RAD)."""
    return theta > math.pi - HALF_TURN_TOL_RAD


class JointLine:
    """Joint interpolation: every joint on one s(t), the slowest joint sets the duration.

    qddd_max (jerk, rad/s^3) is needed only for kind "minjerk".
    """

    __slots__ = ("start", "goal", "timing", "duration", "_dq")

    def __init__(
        self,
        q0: ArrayLike,
        q1: ArrayLike,
        kind: str,
        speed_frac: float,
        acc_frac: float,
        qd_max: ArrayLike,
        qdd_max: ArrayLike,
        qddd_max: ArrayLike | None = None,
    ) -> None:
        _check_fractions(speed_frac, acc_frac)
        self.start = np.array(q0, dtype=float)
        self.goal = np.array(q1, dtype=float)
        if self.goal.shape != self.start.shape or self.start.ndim != 1:
            raise ValueError(f"joint vectors differ: {self.start.shape} vs {self.goal.shape}")
        self._dq = self.goal - self.start
        shape = self.start.shape
        v, a, j = (
            np.broadcast_to(np.asarray(x, dtype=float), shape).tolist()
            for x in (qd_max, qdd_max, math.inf if qddd_max is None else qddd_max)
        )
        self.timing: TimingLaw = make_common_timing(
            kind,
            [
                (abs(d), vi * speed_frac, ai * acc_frac, ji * acc_frac)
                for d, vi, ai, ji in zip(self._dq.tolist(), v, a, j, strict=True)
            ],
        )
        self.duration = self.timing.duration

    def sample_joint(self, t: float, q_d: Array, qd_d: Array) -> None:
        """Write the desired joint positions and velocities at time t into the buffers."""
        s, sd, _ = self.timing.sample(t)
        np.multiply(self._dq, s, out=q_d)
        q_d += self.start
        np.multiply(self._dq, sd, out=qd_d)


class Brake:
    """Smooth stop: constant deceleration along the current twist, within the limits."""

    __slots__ = ("duration", "_p0", "_v0", "_q0", "_u", "_w0")

    def __init__(self, x_d: ArrayLike, xd_d: ArrayLike, a_max: float, alpha_max: float) -> None:
        if not (a_max > 0.0 and alpha_max > 0.0):
            raise ValueError(f"braking limits must be > 0, got {a_max=}, {alpha_max=}")
        pose = as_pose(x_d)
        twist = np.asarray(xd_d, dtype=float)
        if twist.shape != (6,) or not np.all(np.isfinite(twist)):
            raise ValueError(f"a twist is a finite [vx vy vz wx wy wz], got {twist}")
        self._p0 = tuple(pose[:3].tolist())
        self._v0 = tuple(twist[:3].tolist())
        self._q0 = tuple(pose[3:].tolist())
        self._w0 = float(np.linalg.norm(twist[3:]))
        self._u = tuple((twist[3:] / self._w0).tolist()) if self._w0 > 0.0 else (1.0, 0.0, 0.0)
        self.duration = max(math.hypot(*self._v0) / a_max, self._w0 / alpha_max)

    def sample(self, t: float, x_d: Array, xd_d: Array) -> None:
        T = self.duration
        tau = min(max(t, 0.0), T)
        # Fraction of the initial twist still left, and its integral g(tau).
        k = 1.0 - tau / T if T > 0.0 else 0.0
        g = tau - 0.5 * tau * tau / T if T > 0.0 else 0.0
        w0 = self._w0
        _line_state(x_d, xd_d, self._p0, self._v0, self._q0, self._u, g, k, g * w0, k * w0)
