r"""An online follower: a goal pose D (a servo's, updated at 30 Hz) in, a smooth desired
motion x_d, xdot_d out, every control tick.

A visual servo measures, every camera frame, where the TCP should end: the goal D, in
base coordinates (matrol.vision.servo). For a resting target D is nearly constant; it
changes with the camera's noise and as the estimate improves. Writing a new reference
every frame (the discrete law x <- x (x^-1 D)^{K_g}) makes the reference a 30 Hz
staircase: the controller's P term turns every step into a velocity step, and the joints
jerk at the camera rate. The follower instead moves x_d toward the latest D continuously,
one control tick at a time, with the discrete law's rate and within the arm's limits.

The law. e = [D_p - p_d ; theta u] (6,), theta u the rotation vector of D_R R_d^T (base
frame). The first-order command

    v_cmd = s lambda e,    lambda = -ln(1 - K_g) f    (f the camera rate),

decays e as exp(-lambda t), i.e. by (1 - K_g) per camera period, as the discrete law did.
The factor s <= 1, one for position and rotation so that the two stay in step (the TCP
keeps a straight line toward D), caps each group's speed |v_cmd| at

    min(v_lim, b(|e|)),    b(e) = lambda e                     for e <= a_b / lambda^2,
                           b(e) = sqrt(2 a_b e - (a_b / lambda)^2)   above,

with a_b = BRAKE_FRACTION a_lim. b is the braking curve: along it the deceleration it asks
for, b b', is a_b on the upper branch and lambda^2 e <= a_b on the lower one, and b is C1
where they meet. Without it, at full speed the command would drop from v_lim to zero over
the last v_lim / lambda (24 mm at 0.5 m/s), a deceleration of lambda v_lim (10 m/s^2), which
no motion within ACC can follow: it would overshoot by v_lim^2 / (2 a_lim).

The desired twist v_d follows v_cmd through a second-order, acceleration- and
speed-limited filter, integrated every tick dt:

    a     = k_v (v_cmd - v_d),   |a| <= a_lim,     k_v = KV_FACTOR lambda,
    v_d  += a dt,                |v_d| <= v_lim,
    x_d   <- x_d (+) v_d dt                   (position p += v dt; R <- exp(omega dt) R),

the clips on the norms of each group (position, rotation), with one factor for both. With
k_v = 2 lambda the linear part, s^2 + k_v s + k_v lambda, has its poles at -lambda (1 +- i):
the error decays as exp(-lambda t), by (1 - K_g) a camera period, with a 4 % overshoot.
The arm gets x_d and xdot_d = v_d as feed-forward; v_d is exactly the forward difference
of x_d (x_d(t + dt) = x_d(t) (+) v_d(t) dt), so an arm that tracks its
reference moves as v_d and its tracking error stays near zero. a_lim, v_lim are SPEED's
and ACC's (matrol.motion.arm.Arm.follow).

No jerk limit. Rate-limiting the acceleration inside this loop (a += clip(a_want - a,
j dt)) adds a lag the loop cannot see: near the goal, with j = 15 a_lim, it made a limit
cycle of 5 to 7 mm at 4 Hz (the linear loop's natural frequency is sqrt(2) lambda = 29
rad/s, so any swing over about j / 29^3 saturates the jerk), and it lowered the listing's
peak joint acceleration by less than it cost (docs/vision.md).

Per tick: about a hundred float operations on Python floats, no allocation.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

KV_FACTOR = 2.0
"""k_v = KV_FACTOR lambda. 2: the linear part's poles are -lambda (1 +- i), so its error
decays as exp(-lambda t), the discrete law's rate, with 4 % overshoot (damping 0.71). The
critically damped 4 lambda answers a jump of the goal (camera noise, a refined estimate)
with twice the acceleration: on the listing it took the servo's peak joint acceleration
to 1.77 times APPRO 2's, against 1.37 at 2 (docs/vision.md)."""
BRAKE_FRACTION = 0.7
"""The braking curve decelerates at this fraction of the acceleration limit. The margin up
to the limit absorbs a goal that jumps nearer while braking; at 0.9 such jumps braked at
the limit in translation and rotation at once (peak joint acceleration 1.77 times APPRO
2's on the listing, 1.16 at 0.7, for 0.04 s more from FRAME 1)."""
JOINT_SPEED_FRACTION = 0.9
"""Arm.follow keeps the joint speeds the move toward the goal needs under this fraction of
their limits, as a MOVE does (matrol.motion.arm.JOINT_SPEED_MARGIN): near a singularity a
TCP speed within SPEED can need more than a joint has, and the controller's speed clamp
then slows every joint by one factor, a step the TCP cannot track (44 mm behind its
reference on seed 8 of the listing)."""
JOINT_ACC_FRACTION = 1.2
"""... and the joint accelerations under this fraction of ACC times the arm's joint
acceleration limits (Arm.qdd_max): the joint acceleration a Cartesian one needs grows as
the joint speed per unit TCP speed does. Seed 11 of the listing braked near the goal with
5.6 times APPRO 2's peak joint acceleration with the speed capped alone, 1.15 with both
(1.2 is 0.6 of the joint speed share at the listing's SPEED 0.5)."""
JOINT_CHECK_TICKS = 10
"""Arm.follow measures those joint loads every this many ticks (one solve)."""
LAMBDA_MAX = 100.0
"""1/s: K_g = 1 (the whole correction in one frame) would make lambda infinite; this caps
it (k_v dt = 0.4 at 1 kHz, well inside the explicit integration's stability)."""


def servo_rate(gain: float, camera_rate: float) -> float:
    """lambda = -ln(1 - K_g) f, the continuous rate of a discrete fraction K_g per frame
    (capped at LAMBDA_MAX)."""
    if gain >= 1.0:
        return LAMBDA_MAX
    return min(LAMBDA_MAX, -math.log(1.0 - gain) * camera_rate)


class Follower:
    """x_d, xdot_d following a goal pose [x y z qw qx qy qz] (Hamilton, base frame); see
    the module docstring. Limits: `v`, `w` (m/s, rad/s), `a`, `alpha` (m/s^2, rad/s^2),
    `rate` is lambda (1/s)."""

    def __init__(self, rate: float = servo_rate(0.5, 30.0)) -> None:
        self.v, self.w, self.a, self.alpha = 0.5, 1.0, 1.0, 2.0
        self._sigma = 1.0  # the speed limits' share the joints allow (joint_load)
        self._sigma_a = 1.0  # the acceleration limits' share
        self.rate = 0.0
        self.k_v = 0.0
        self.set_rate(rate)
        # State: position, orientation (quaternion), twist, acceleration; Python floats.
        self._p = [0.0, 0.0, 0.0]
        self._q = [1.0, 0.0, 0.0, 0.0]
        self._v = [0.0] * 6
        self._gp = [0.0, 0.0, 0.0]  # goal
        self._gq = [1.0, 0.0, 0.0, 0.0]
        self._t = 0.0
        self.active = False

    # --- set-up -----------------------------------------------------------------------

    def set_limits(self, v: float, w: float, a: float, alpha: float) -> None:
        self.v, self.w, self.a, self.alpha = float(v), float(w), float(a), float(alpha)

    def set_rate(self, rate: float, kv_factor: float = KV_FACTOR) -> None:
        """lambda (1/s) and k_v = kv_factor lambda."""
        if not rate > 0.0:
            raise ValueError(f"the follower's rate must be positive, got {rate}")
        self.rate = float(rate)
        self.k_v = kv_factor * self.rate

    def start(self, t: float, pose: Array, twist: Array) -> None:
        """Begin at `pose` moving with `twist` [v; omega] (base frame) at time t, with the
        goal there (no motion until set_goal)."""
        p = [float(x) for x in pose[:3]]
        q = _unit([float(x) for x in pose[3:7]])
        self._p, self._q = p, q
        self._gp, self._gq = list(p), list(q)
        self._v = [float(x) for x in twist[:6]]
        self._sigma = self._sigma_a = 1.0
        self._t = float(t)
        self.active = True

    def set_goal(self, pose: Array) -> None:
        """The goal D from now on."""
        self._gp = [float(pose[0]), float(pose[1]), float(pose[2])]
        self._gq = _unit([float(pose[3]), float(pose[4]), float(pose[5]), float(pose[6])])

    def toward_goal(self, out: Array) -> bool:
        """The twist [v; omega] toward the goal at the speed limits (the group that binds at
        its limit, the other in proportion), into out (6,); False, and zeros, at the goal."""
        p, q, gp, gq = self._p, self._q, self._gp, self._gq
        e = _rotvec(gq[0], gq[1], gq[2], gq[3], q[0], -q[1], -q[2], -q[3])
        ex, ey, ez = gp[0] - p[0], gp[1] - p[1], gp[2] - p[2]
        k = max(math.sqrt(ex * ex + ey * ey + ez * ez) / self.v,
                math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) / self.w)  # fmt: skip
        if k <= 0.0:
            out[:] = 0.0
            return False
        out[0], out[1], out[2] = ex / k, ey / k, ez / k
        out[3], out[4], out[5] = e[0] / k, e[1] / k, e[2] / k
        return True

    def joint_load(self, speed: float, acc: float) -> None:
        """Moving toward the goal at the speed limits needs `speed` times the most loaded
        joint's speed limit; accelerating at the acceleration limits, `acc` times its
        acceleration limit (both as ACC and SPEED scale them). From now on the speed
        limits are scaled by min(1, JOINT_SPEED_FRACTION / speed) and the acceleration
        limits by min(1, JOINT_ACC_FRACTION / acc); the filter slows down within them."""
        self._sigma = 1.0 if speed <= 0.0 else min(1.0, JOINT_SPEED_FRACTION / speed)
        self._sigma_a = 1.0 if acc <= 0.0 else min(1.0, JOINT_ACC_FRACTION / acc)

    # --- the tick ------------------------------------------------------------------------

    def sample(self, t: float, x_d: Array, xd_d: Array) -> None:
        """Advance to time t (one step of t - previous t) and write x_d (7,), xd_d (6,)."""
        h = t - self._t
        if h > 0.0:
            self._t = t
            self._advance(h)
        x_d[:3] = self._p
        x_d[3:] = self._q
        xd_d[:] = self._v

    def _advance(self, h: float) -> None:
        p, q, v = self._p, self._q, self._v
        # x_d(t) = x_d(t - h) (+) v_d(t - h) h: the feed-forward is the forward difference.
        p[0] += v[0] * h
        p[1] += v[1] * h
        p[2] += v[2] * h
        wx, wy, wz = v[3], v[4], v[5]
        wn = math.sqrt(wx * wx + wy * wy + wz * wz)
        if wn > 0.0:
            half = 0.5 * wn * h
            s = math.sin(half) / wn
            aw, ax, ay, az = math.cos(half), s * wx, s * wy, s * wz
            bw, bx, by, bz = q
            qw = aw * bw - ax * bx - ay * by - az * bz
            qx = aw * bx + ax * bw + ay * bz - az * by
            qy = aw * by - ax * bz + ay * bw + az * bx
            qz = aw * bz + ax * by - ay * bx + az * bw
            n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            q[0], q[1], q[2], q[3] = qw * n, qx * n, qy * n, qz * n
        # The error e: position, and the rotation vector of q_D q^-1 (w >= 0).
        gp, gq = self._gp, self._gq
        ex, ey, ez = gp[0] - p[0], gp[1] - p[1], gp[2] - p[2]
        rx, ry, rz = _rotvec(gq[0], gq[1], gq[2], gq[3], q[0], -q[1], -q[2], -q[3])
        ep = math.sqrt(ex * ex + ey * ey + ez * ez)
        er = math.sqrt(rx * rx + ry * ry + rz * rz)
        # v_cmd = s lambda e, s the one factor that keeps both groups under their speed
        # limit and braking curve.
        lam, sigma = self.rate, self._sigma
        a_lim, alpha_lim = self._sigma_a * self.a, self._sigma_a * self.alpha
        s = 1.0
        if ep > 0.0:
            s = min(s, _allowed(ep, lam, sigma * self.v, BRAKE_FRACTION * a_lim) / (lam * ep))
        if er > 0.0:
            s = min(s, _allowed(er, lam, sigma * self.w, BRAKE_FRACTION * alpha_lim) / (lam * er))
        c = s * lam
        kv = self.k_v
        # a_want = k_v (v_cmd - v_d), within the acceleration limits (one factor).
        a0 = kv * (c * ex - v[0])
        a1 = kv * (c * ey - v[1])
        a2 = kv * (c * ez - v[2])
        a3 = kv * (c * rx - v[3])
        a4 = kv * (c * ry - v[4])
        a5 = kv * (c * rz - v[5])
        f = _scale(a0, a1, a2, a_lim, _scale(a3, a4, a5, alpha_lim, 1.0))
        f *= h
        v[0] += a0 * f
        v[1] += a1 * f
        v[2] += a2 * f
        v[3] += a3 * f
        v[4] += a4 * f
        v[5] += a5 * f
        f = _scale(v[0], v[1], v[2], self.v, 1.0)
        if f < 1.0:
            v[0], v[1], v[2] = v[0] * f, v[1] * f, v[2] * f
        f = _scale(v[3], v[4], v[5], self.w, 1.0)
        if f < 1.0:
            v[3], v[4], v[5] = v[3] * f, v[4] * f, v[5] * f


def _rotvec(aw: float, ax: float, ay: float, az: float, bw: float, bx: float, by: float,
            bz: float) -> tuple[float, float, float]:  # fmt: skip
    """The rotation vector of the quaternion product a b (w >= 0)."""
    rw = aw * bw - ax * bx - ay * by - az * bz
    rx = aw * bx + ax * bw + ay * bz - az * by
    ry = aw * by - ax * bz + ay * bw + az * bx
    rz = aw * bz + ax * by - ay * bx + az * bw
    if rw < 0.0:
        rw, rx, ry, rz = -rw, -rx, -ry, -rz
    sn = math.sqrt(rx * rx + ry * ry + rz * rz)
    if sn > 0.0:
        k = 2.0 * math.atan2(sn, rw) / sn
        return k * rx, k * ry, k * rz
    return rx, ry, rz


def _allowed(e: float, lam: float, v_lim: float, a_b: float) -> float:
    """The speed allowed at distance e: min(v_lim, b(e)), b the braking curve."""
    knee = a_b / (lam * lam)
    b = lam * e if e <= knee else math.sqrt(2.0 * a_b * e - (a_b / lam) ** 2)
    return b if b < v_lim else v_lim


def _scale(x: float, y: float, z: float, limit: float, f: float) -> float:
    """min(f, limit / |(x, y, z)|)."""
    n2 = x * x + y * y + z * z
    if n2 * f * f > limit * limit:
        return limit / math.sqrt(n2)
    return f


def _unit(q: list[float]) -> list[float]:
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
