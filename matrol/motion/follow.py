r"""An online follower: a stream of goal poses (a servo's references, 30 Hz) in, a smooth
desired motion x_d, xdot_d out, every control tick.

A visual servo computes a new reference pose every camera frame. Stepping x_d there
at once (zero feed-forward) makes the controller's P term turn every frame into a
velocity step: a 30 Hz sawtooth of joint speeds, joint accelerations ten times a MOVE's.
The follower instead re-plans, at every new goal, one C2 segment from its own current
state and samples it at every tick.

State and coordinates. Six axes: the position p (base frame) and the orientation as a
rotation vector phi in the tangent space of the segment's base rotation R_b (the desired
rotation when the segment started): R(phi) = exp(phi) R_b, so phi = 0, phi' = omega at the
start. Each new goal re-bases, so phi stays a few degrees at most.

The segment. Goals g_k arrive at t_k (period T_k, measured; nominal 1/rate). The goal's
own velocity and acceleration are estimated from the stream,

    u_k = (g_k - g_{k-1}) / T_k,      b_k = (u_k - u_{k-1}) / T_k,

(rotations: u_k = log(R_k R_{k-1}^T) / T_k, in the base frame), u_k clamped to the speed
limit and b_k to half the acceleration limit. The segment is the quintic x(tau), tau in
[0, T], from the current (x, x', x'') to the end state (g_k, u_k, b_k):

    x(tau) = c0 + c1 tau + ... + c5 tau^5,    c0, c1, 2 c2 = x, x', x''(start),
    c3 = (20 h - (8 v1 + 12 v0) T - (3 a0 - a1) T^2) / (2 T^3),
    c4 = (-30 h + (14 v1 + 16 v0) T + (3 a0 - 2 a1) T^2) / (2 T^4),
    c5 = (12 h - 6 (v1 + v0) T - (a0 - a1) T^2) / (2 T^5),     h = g_k - x(start).

T starts at the goal period and is stretched (T <- T min(2, max(1.05, r^(1/3))), r the
worst of peak jerk / J and peak acceleration / A over the segment, per group: position and
rotation) until the segment keeps within the jerk limit J and the acceleration limit A.
A is ACC_HEADROOM times the arm's ACC limit (the servo's reference brakes that hard) and
J = JERK_RATE times ACC's: the acceleration reaches its limit in a fraction of a goal
period, or every segment would stretch and the follower lag the servo by frames.
Position, velocity and acceleration are continuous at every re-plan (the new segment
starts from the old one's state), so the acceleration changes by at most J dt a tick.
Reaching the goal with the goal's own velocity is what removes the lag of a plain
second-order filter on a ramp. When a segment ends with no newer goal, one more segment
comes to rest on the last goal (end state (g_k, 0, 0)); then it holds.

Sampling. One (6x6) @ (6x3) product of the coefficients with the powers of tau gives
position, velocity and acceleration of the six axes; the orientation is
R = exp(phi) R_b, and the angular velocity omega = J_l(phi) phi' with
J_l(phi) = I + (1 - cos t)/t^2 [phi]x + (t - sin t)/t^3 [phi]x^2, t = |phi|.
Per tick: a few float operations, one matrix product into preallocated arrays; re-plans
(one per goal) allocate.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from matrol.motion.rotations import matrix_to_quat, quat_to_matrix, rotation_log

Array = NDArray[np.float64]

MIN_PERIOD_S = 1e-3
MAX_PERIOD_S = 0.1
"""A goal period outside these bounds (the first goal, a pause) is read as the nominal one."""
JERK_RATE = 60.0
"""1/s: the jerk limit is this times the acceleration limit (an acceleration rises to its
limit in 1/60 s, half a camera period). The model's j_max (20 m/s^3 at a_max) would
take 50 ms, longer than a goal period: every goal would stretch its segment, and the
follower would lag the servo by several frames."""
ACC_HEADROOM = 1.5
"""The follower's acceleration limits are this times the ones it is given (SPEED/ACC's):
a servo's reference brakes at up to 1.5 ACC (matrol.vision.servo.BRAKE_FACTOR), and a
follower held to ACC itself would fall behind it and stretch every segment."""
END_ACC_FRACTION = 0.5
"""The goal's estimated acceleration b_k is clamped to this fraction of the limit: the
segment must end with it, so at the limit itself no stretch of T could satisfy the check."""
_PEAK_SAMPLES = 9
_STRETCH_ITERATIONS = 12


class Follower:
    """Follows goal poses [x y z qw qx qy qz] (Hamilton) as one smooth motion.

    Limits: `v`, `w` (m/s, rad/s), `a`, `alpha` (m/s^2, rad/s^2), `j`, `j_rot` (m/s^3,
    rad/s^3). `period` is the nominal goal period (s). See the module docstring."""

    def __init__(self, period: float = 1.0 / 30.0) -> None:
        self.period = float(period)
        self.v = 0.5
        self.w = 1.0
        self.a = 1.0
        self.alpha = 2.0
        self.j = 20.0
        self.j_rot = 40.0
        self._coef: Array = np.zeros((6, 6))  # rows: x y z phi_x phi_y phi_z; cols: powers
        self._powers: Array = np.zeros((6, 3))  # [tau^k, d/dtau, d2/dtau2] per power k
        self._powers[0, 0] = 1.0
        self._out: Array = np.zeros((6, 3))  # position, velocity, acceleration per axis
        self._R_b: Array = np.eye(3)
        self._q_b: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
        self._t0 = 0.0
        self._T = self.period
        self._goal: Array = np.zeros(7)
        self._goal_R: Array = np.eye(3)
        self._u: Array = np.zeros(6)  # goal velocity estimate
        self._t_goal = -math.inf
        self._resting = True  # the current segment ends at rest on the goal
        self.active = False

    # --- set-up ---------------------------------------------------------------------

    def set_limits(self, v: float, w: float, a: float, alpha: float, j: float,
                   j_rot: float) -> None:  # fmt: skip
        self.v, self.w, self.j, self.j_rot = v, w, j, j_rot
        self.a, self.alpha = ACC_HEADROOM * a, ACC_HEADROOM * alpha

    def start(self, t: float, pose: Array, twist: Array) -> None:
        """Begin at `pose` moving with `twist` [v; omega] (base frame), at time t."""
        pose = np.asarray(pose, float)
        self._rebase(quat_to_matrix(pose[3:] / np.linalg.norm(pose[3:])))
        self._coef[:] = 0.0
        self._coef[:3, 0] = pose[:3]
        self._coef[:, 1] = twist
        self._goal[:3] = pose[:3]
        self._goal[3:] = matrix_to_quat(self._R_b)
        self._goal_R = self._R_b.copy()
        self._u[:] = 0.0
        self._t0 = t
        self._T = 0.0
        self._t_goal = -math.inf
        self._resting = False  # the first sample plans the stop on `pose`, unless a goal comes
        self.active = True

    # --- goals ------------------------------------------------------------------------

    def set_goal(self, t: float, pose: Array) -> None:
        """A new goal at time t: re-plan from the state at t toward it."""
        pose = np.asarray(pose, float)
        R_g = quat_to_matrix(pose[3:] / np.linalg.norm(pose[3:]))
        period = t - self._t_goal
        fresh = MIN_PERIOD_S <= period <= MAX_PERIOD_S
        if not fresh:
            period = self.period
        u = np.zeros(6)
        if fresh:
            u[:3] = (pose[:3] - self._goal[:3]) / period
            u[3:] = rotation_log(R_g @ self._goal_R.T) / period
            _clamp_norm(u[:3], self.v)
            _clamp_norm(u[3:], self.w)
        b = (u - self._u) / period if fresh else np.zeros(6)
        _clamp_norm(b[:3], END_ACC_FRACTION * self.a)
        _clamp_norm(b[3:], END_ACC_FRACTION * self.alpha)
        self._goal[:3] = pose[:3]
        self._goal[3:] = matrix_to_quat(R_g)
        self._goal_R = R_g
        self._u[:] = u
        self._t_goal = t
        self._plan(t, u, b, self.period)
        self._resting = False

    def _plan(self, t: float, u: Array, b: Array, period: float) -> None:
        """The quintic from the state at t to (goal, u, b), within the limits."""
        x0 = np.zeros((6, 3))
        self._state_at(t, x0)  # position (phi in the old base), velocity, acceleration
        # Re-base the rotation at the current desired rotation: phi = 0 there.
        R_now = _exp(x0[3:, 0]) @ self._R_b
        jl = _jl(x0[3:, 0])
        x0[3:, 1] = jl @ x0[3:, 1]  # the angular velocity, base frame: phi' at phi = 0
        x0[3:, 2] = jl @ x0[3:, 2]  # (dropping the J_l' phi' term, |phi| |phi'|^2 small)
        x0[3:, 0] = 0.0
        self._rebase(R_now)
        h = np.empty(6)
        h[:3] = self._goal[:3] - x0[:3, 0]
        h[3:] = rotation_log(self._goal_R @ R_now.T)
        v0, a0 = x0[:, 1], x0[:, 2]
        T = max(period, MIN_PERIOD_S)
        for _ in range(_STRETCH_ITERATIONS):
            c = _quintic(x0[:, 0], v0, a0, h, u, b, T)
            ratio = self._peak_ratio(c, T)
            if ratio <= 1.0:
                break
            T *= min(2.0, max(1.05, ratio ** (1.0 / 3.0)))
        self._coef[:] = c
        self._t0 = t
        self._T = T

    def _peak_ratio(self, c: Array, T: float) -> float:
        """Worst of peak |jerk| / J and peak |acceleration| / A over [0, T], per group."""
        tau = np.linspace(0.0, T, _PEAK_SAMPLES)
        t2 = tau * tau
        acc = 2 * c[:, 2:3] + 6 * c[:, 3:4] * tau + 12 * c[:, 4:5] * t2 + 20 * c[:, 5:6] * t2 * tau
        jerk = 6 * c[:, 3:4] + 24 * c[:, 4:5] * tau + 60 * c[:, 5:6] * t2
        return max(
            float(np.max(np.linalg.norm(jerk[:3], axis=0))) / self.j,
            float(np.max(np.linalg.norm(jerk[3:], axis=0))) / self.j_rot,
            float(np.max(np.linalg.norm(acc[:3], axis=0))) / self.a,
            float(np.max(np.linalg.norm(acc[3:], axis=0))) / self.alpha,
        )

    def _state_at(self, t: float, out: Array) -> None:
        """Position, velocity, acceleration of the six axes at t (phi in the base R_b)."""
        tau = min(max(t - self._t0, 0.0), self._T)
        P = self._powers
        t2 = tau * tau
        t3 = t2 * tau
        P[1, 0] = tau
        P[2, 0] = t2
        P[3, 0] = t3
        P[4, 0] = t3 * tau
        P[5, 0] = t3 * t2
        P[1, 1] = 1.0
        P[2, 1] = 2.0 * tau
        P[3, 1] = 3.0 * t2
        P[4, 1] = 4.0 * t3
        P[5, 1] = 5.0 * t3 * tau
        P[2, 2] = 2.0
        P[3, 2] = 6.0 * tau
        P[4, 2] = 12.0 * t2
        P[5, 2] = 20.0 * t3
        np.dot(self._coef, P, out=out)

    # --- the tick -----------------------------------------------------------------------

    def sample(self, t: float, x_d: Array, xd_d: Array) -> None:
        """The desired pose and twist at t, into x_d (7,) and xd_d (6,)."""
        if t - self._t0 >= self._T and not self._resting:
            # The segment is over and no newer goal came: come to rest on the last goal.
            self._resting = True
            zero = np.zeros(6)
            self._u[:] = 0.0
            self._plan(self._t0 + self._T, zero, zero, self.period)
        out = self._out
        self._state_at(t, out)
        x_d[0] = out[0, 0]
        x_d[1] = out[1, 0]
        x_d[2] = out[2, 0]
        xd_d[0] = out[0, 1]
        xd_d[1] = out[1, 1]
        xd_d[2] = out[2, 1]
        # Orientation: R = exp(phi) R_b; omega = J_l(phi) phi'.
        px, py, pz = out[3, 0], out[4, 0], out[5, 0]
        vx, vy, vz = out[3, 1], out[4, 1], out[5, 1]
        th2 = px * px + py * py + pz * pz
        if th2 < 1e-12:
            c1, c2 = 0.5, 1.0 / 6.0
            s, cq = 0.5, 1.0  # quaternion of exp(phi): [cos(th/2), sin(th/2)/th phi]
        else:
            th = math.sqrt(th2)
            c1 = (1.0 - math.cos(th)) / th2
            c2 = (th - math.sin(th)) / (th2 * th)
            s = math.sin(0.5 * th) / th
            cq = math.cos(0.5 * th)
        # phi x v, phi x (phi x v)
        cx, cy, cz = py * vz - pz * vy, pz * vx - px * vz, px * vy - py * vx
        xd_d[3] = vx + c1 * cx + c2 * (py * cz - pz * cy)
        xd_d[4] = vy + c1 * cy + c2 * (pz * cx - px * cz)
        xd_d[5] = vz + c1 * cz + c2 * (px * cy - py * cx)
        # q = q(exp(phi)) * q_b
        aw, ax, ay, az = cq, s * px, s * py, s * pz
        bw, bx, by, bz = self._q_b
        x_d[3] = aw * bw - ax * bx - ay * by - az * bz
        x_d[4] = aw * bx + ax * bw + ay * bz - az * by
        x_d[5] = aw * by - ax * bz + ay * bw + az * bx
        x_d[6] = aw * bz + ax * by - ay * bx + az * bw

    def _rebase(self, R: Array) -> None:
        self._R_b = R
        self._q_b = tuple(matrix_to_quat(R).tolist())


def _clamp_norm(v: Array, limit: float) -> None:
    n = float(np.linalg.norm(v))
    if n > limit > 0.0:
        v *= limit / n


def _quintic(x0: Array, v0: Array, a0: Array, h: Array, v1: Array, a1: Array, T: float) -> Array:
    """Coefficients (6 axes x 6 powers) of the quintic from (x0, v0, a0) to (x0 + h, v1, a1)
    in time T (module docstring)."""
    c = np.empty((6, 6))
    c[:, 0] = x0
    c[:, 1] = v0
    c[:, 2] = 0.5 * a0
    T2 = T * T
    c[:, 3] = (20 * h - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T2) / (2 * T2 * T)
    c[:, 4] = (-30 * h + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T2) / (2 * T2 * T2)
    c[:, 5] = (12 * h - 6 * (v1 + v0) * T - (a0 - a1) * T2) / (2 * T2 * T2 * T)
    return c


def _exp(phi: Array) -> Array:
    from matrol.motion.rotations import rotation_exp

    return rotation_exp(phi)


def _jl(phi: Array) -> Array:
    """The left Jacobian of SO(3): omega = J_l(phi) phi'."""
    th2 = float(phi @ phi)
    K = np.array([[0.0, -phi[2], phi[1]], [phi[2], 0.0, -phi[0]], [-phi[1], phi[0], 0.0]])
    if th2 < 1e-12:
        return np.eye(3) + 0.5 * K + K @ K / 6.0
    th = math.sqrt(th2)
    return np.eye(3) + (1 - math.cos(th)) / th2 * K + (th - math.sin(th)) / (th2 * th) * K @ K
