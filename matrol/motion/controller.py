r"""The task-space controller of Nemec 2010, Eq. 2-7: joint velocities from a desired pose.

Redundancy resolution at the velocity level (Eq. 2, 3):

    qdot = Jbar xdot + N xi,
    Jbar = W^-1 J^T (J W^-1 J^T + lambda^2 I)^-1,     N = I - Jbar J,

with W a diagonal joint weighting and J the TCP Jacobian (rows [v; w], base frame).
lambda is the damped-least-squares term: zero while the (weighted) manipulability
w = sqrt(det(J W^-1 J^T)) is above a threshold w_0, and growing as it falls,

    lambda^2 = lambda_max^2 (1 - w / w_0)^2   for w < w_0,

so qdot stays finite at singularities (where N is then no longer an exact projector).
The inverse is never formed: since Jbar xdot + (I - Jbar J) xi = xi + Jbar (xdot - J xi),
one linear solve with the 6x6 matrix per tick gives qdot.

Task-space command (Eq. 4 with the quaternion error of Eq. 7):

    xdot = Kp [p_d - p ; vec(Q_d Q^-1)] + xdot_d + Kf (f - f_d),

where vec(Q_d Q^-1) is taken with w >= 0 (matrol.geometry.rotations.quat_error). It is
sin(theta/2) u, half the rotation vector for small errors, so kp_rot = 2 kp_pos gives
position and orientation errors the same time constant 1/kp_pos. f is the wrench the
environment exerts on the tool (base frame, as the backends report it); the force term
is skipped unless a desired wrench f_d is given and Kf is set.

Force control is hybrid. Along the base axes where a force is asked (f_d,i != 0, the
constrained directions) the pose term is dropped, xdot_i = Kf_i (f_i - f_d,i): the tool
moves until the sensed force equals f_d,i and then stays at the surface, however far
x_d lies beyond it. Along the others (f_d,i = 0) Eq. 4 is kept whole: x_d is followed,
and the force term makes the arm yield to contact, by Kf f / Kp at equilibrium (the
listing's FORCE 1, [0 0 0 0 0] is compliance everywhere). A purely parallel law cannot
press with a set force: a pose error e held by a surface would add Kp e / Kf to it, and
with Kp = 20 1/s and e = 5 cm that is 500 N for a Kf that keeps the contact stable.

Null-space motion (Eq. 5): xi = -Kn (q - q_null). The paper keeps joint 1 near 0:
Kn = diag(kn1, 0, ..., 0), q_null = 0. A NULLMOVE retargets it, to one joint's angle or
to a whole posture (the PA10 has one degree of redundancy: one self-motion, so one
joint target at a time; a posture target is followed as far as that self-motion allows).

With xi = c e_j on one joint, joint j moves at N_jj c, and N_jj (between 0 and 1) can be
small: a plain gain then crawls. An exact single-joint target divides by it,

    c = (qd_ff - k (q_j - q_null_j)) / max(N_jj, n_min),   N_jj = 1 - w_j^-1 J_j^T A^-1 J_j,

so the joint follows q_null_j (moving at qd_ff, the NULLMOVE's own timing law) and
converges at the rate k asks for (until the speed limits cap it). The same
6x6 solve serves both: A [y, z] = [xdot, J_j], qdot = c e_j + W^-1 J^T (y - c z).

Joint-space mode: qdot = qdot_d + Kq (q_d - q).

Limits, every tick and in both modes: qdot is scaled uniformly (direction kept) so that
|qdot_i| <= qd_max_i, then each qdot_i is clipped so that q_i + dt qdot_i stays inside
[q_min + margin, q_max - margin] (a joint already outside that band may only return).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg.lapack import dposv as _dposv

from matrol.geometry.rotations import matrix_to_quat, quat_error
from matrol.robots.model import RobotModel

Array = NDArray[np.float64]


def _diag(value: float | ArrayLike, n: int, what: str) -> Array:
    """A diagonal gain as its (n,) diagonal, from a scalar or a vector."""
    d = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    if np.any(d < 0.0) or not np.all(np.isfinite(d)):
        raise ValueError(f"{what} must be finite and non-negative, got {value}")
    return d


class TaskController:
    """Eq. 2-7 for one arm; `compute` runs every control tick and allocates little.

    The returned velocity array is a buffer reused by the next call: copy it to keep it.
    """

    def __init__(
        self,
        model: RobotModel,
        dt: float,
        *,
        kp_pos: float = 20.0,
        kp_rot: float = 40.0,
        kn1: float = 1.0,
        kq: float | ArrayLike = 20.0,
        weights: ArrayLike | None = None,
        kf: float | ArrayLike | None = None,
        w_threshold: float = 0.02,
        lambda_max: float = 0.1,
        limit_margin: float = 0.005,
        n_min: float = 0.05,
    ) -> None:
        n = model.nq
        self.model = model
        self.dt = float(dt)
        self.kn1 = float(kn1)
        self.kp: Array = np.array([kp_pos] * 3 + [kp_rot] * 3, dtype=float)
        self.kq: Array = _diag(kq, n, "kq")
        self.kf: Array | None = None if kf is None else _diag(kf, 6, "kf")
        w = np.ones(n) if weights is None else _diag(weights, n, "weights")
        if np.any(w == 0.0):
            raise ValueError("joint weights must be positive")
        self._w_inv: Array = 1.0 / w
        self.w_threshold = float(w_threshold)
        self.lambda_max = float(lambda_max)
        self._lo_dt: Array = (model.q_min + limit_margin) / self.dt
        self._hi_dt: Array = (model.q_max - limit_margin) / self.dt
        self._inv_qd_max: Array = 1.0 / model.qd_max

        self.kn: Array = np.zeros(n)
        self.q_null: Array = np.zeros(n)
        self.n_min = float(n_min)
        self._exact_joint: int | None = None
        self.null_ff = 0.0
        """Feed-forward rate (rad/s) of an exact single-joint null target that moves."""
        self.reset_null()

        self.manipulability = 0.0
        """Weighted manipulability sqrt(det(J W^-1 J^T)) at the last task-space tick."""
        self.damping = 0.0
        """lambda at the last task-space tick (0 away from singularities)."""

        # Per-tick buffers.
        self._xdot = np.zeros(6)
        self._f6 = np.zeros(6)
        self._xi = np.zeros(n)
        self._a = np.zeros(n)
        self._b = np.zeros(n)
        self._jw = np.zeros((6, n))
        self._A = np.zeros((6, 6))
        self._A_diag = self._A.reshape(-1)[::7]  # view of the diagonal, for + lambda^2
        self._rhs = np.zeros((6, 2), order="F")
        self.qd: Array = np.zeros(n)

    # --- null space ---------------------------------------------------------------

    def set_null_target(
        self,
        joint: int | None,
        target: float | ArrayLike,
        gain: float | None = None,
        exact: bool = False,
    ) -> None:
        """NULLMOVE: drive joint `joint` (0-based) to angle `target` through self-motion,
        or with joint=None every joint toward the posture `target` (shape (n,)).
        `gain` (1/s) defaults to kn1; `exact` (one joint only) makes it the joint's own
        convergence rate (see the module docstring). Replaces the previous target."""
        k = self.kn1 if gain is None else float(gain)
        self._exact_joint = joint if exact else None
        self.null_ff = 0.0
        self.kn[:] = 0.0
        if joint is None:
            self.q_null[:] = np.broadcast_to(np.asarray(target, dtype=float), self.q_null.shape)
            self.kn[:] = k
        else:
            self.q_null[:] = 0.0
            self.q_null[joint] = float(target)
            self.kn[joint] = k

    def reset_null(self) -> None:
        """The paper's null-space law: joint 1 kept near 0 with gain kn1."""
        self.set_null_target(0, 0.0, self.kn1)

    # --- task space: Eq. 2-7 ---------------------------------------------------------

    def compute(
        self,
        q: Array,
        x_d: Array,
        xd_d: Array,
        wrench: Array | None = None,
        f_d: Array | None = None,
    ) -> Array:
        """Joint velocities (n,) that move the TCP toward the pose x_d [x y z qw qx qy qz]
        with feed-forward velocity xd_d [v; w] (base frame); f_d switches force control on."""
        m = self.model
        m.update(q)
        J = m.jacobian
        xdot = self._xdot

        # Eq. 7: xdot = Kp [p_d - p; vec(Q_d Q^-1)] + xdot_d (+ Kf (f - f_d)).
        np.subtract(x_d[:3], m.tcp_pos, out=xdot[:3])
        xdot[3:] = quat_error(x_d[3:], matrix_to_quat(m.tcp_rot))
        xdot *= self.kp
        xdot += xd_d
        if f_d is not None and self.kf is not None:
            # Hybrid: along the axes where a force is asked (f_d_i != 0) the force error
            # alone sets the rate; the others keep the pose and yield to contact.
            np.copyto(xdot, 0.0, where=f_d != 0.0)
            np.subtract(wrench, f_d, out=self._f6)
            self._f6 *= self.kf
            xdot += self._f6

        # Eq. 5: xi = -Kn (q - q_null).
        xi = self._xi
        np.subtract(self.q_null, q, out=xi)
        xi *= self.kn

        # Eq. 3, damped: A = J W^-1 J^T + lambda^2 I. A is symmetric positive definite
        # away from singularities: one Cholesky solve (LAPACK dposv) gives the solution
        # and, from the factor's diagonal, w = sqrt(det A) = prod(diag L).
        jw = self._jw
        np.multiply(J, self._w_inv, out=jw)  # J W^-1
        np.dot(jw, J.T, out=self._A)
        j = self._exact_joint
        rhs = self._rhs
        if j is None:  # Eq. 2 as qdot = xi + Jbar (xdot - J xi)
            r = rhs[:, 0]
            np.dot(J, xi, out=r)
            np.subtract(xdot, r, out=r)
        else:  # exact single-joint null motion: A [y, z] = [xdot, J_j]
            rhs[:, 0] = xdot
            rhs[:, 1] = J[:, j]
        factor, sol, info = _dposv(self._A, rhs)
        w = math.prod(factor.diagonal().tolist()) if info == 0 else 0.0
        self.manipulability = w
        if w < self.w_threshold:
            lam = self.lambda_max * (1.0 - w / self.w_threshold)
            self._A_diag += lam * lam
            factor, sol, info = _dposv(self._A, rhs)
        else:
            lam = 0.0
        self.damping = lam

        if j is not None:
            return self._exact_null_step(q, j, sol)
        # Jbar y = W^-1 J^T A^-1 y.
        np.dot(jw.T, sol[:, 0], out=self.qd)
        self.qd += xi
        return self._limit(q)

    def _exact_null_step(self, q: Array, j: int, yz: Array) -> Array:
        """Eq. 2 with xi = c e_j scaled by 1 / N_jj (module docstring)."""
        n_jj = 1.0 - float(self._jw[:, j] @ yz[:, 1])
        c = (self.null_ff + self.kn[j] * (self.q_null[j] - q[j])) / max(n_jj, self.n_min)
        y = yz[:, 0]
        y -= c * yz[:, 1]
        np.dot(self._jw.T, y, out=self.qd)
        self.qd[j] += c
        return self._limit(q)

    def joint_rates(self, jacobian: Array, twist: Array) -> Array:
        """Jbar twist (Eq. 3, undamped) at a given Jacobian: what the task term asks of the
        joints. For planning, not the tick."""
        jw = jacobian * self._w_inv
        return jw.T @ np.linalg.solve(jw @ jacobian.T, twist)

    # --- joint space -------------------------------------------------------------------

    def compute_joint(self, q: Array, q_d: Array, qd_d: Array) -> Array:
        """Joint velocities (n,) tracking q_d with feed-forward qd_d: qd_d + Kq (q_d - q)."""
        np.subtract(q_d, q, out=self.qd)
        self.qd *= self.kq
        self.qd += qd_d
        return self._limit(q)

    # --- limits ------------------------------------------------------------------------

    def _limit(self, q: Array) -> Array:
        qd, a, b = self.qd, self._a, self._b
        # Speed: one factor for all joints keeps the TCP direction.
        np.abs(qd, out=a)
        a *= self._inv_qd_max
        s = max(a.tolist())
        if s > 1.0:
            qd *= 1.0 / s
        # Position: q + dt qd within [lo, hi], i.e. lo/dt - q/dt <= qd <= hi/dt - q/dt.
        # Both bounds are made to bracket 0 (a joint already outside the band may stay or
        # return, never be pushed), so this only shrinks components: speeds stay limited.
        np.multiply(q, 1.0 / self.dt, out=b)
        np.subtract(self._lo_dt, b, out=a)
        np.subtract(self._hi_dt, b, out=b)
        np.minimum(a, 0.0, out=a)
        np.maximum(b, 0.0, out=b)
        np.maximum(qd, a, out=qd)
        np.minimum(qd, b, out=qd)
        return qd
