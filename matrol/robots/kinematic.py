r"""The kinematic backend: an ideal velocity-controlled arm, no physics.

Each step tracks the commanded joint velocities exactly for one period,

    qd_k = qd_cmd,   q_{k+1} = q_k + dt qd_k,

(explicit Euler, exact for a velocity held over the period). There is no force sensor
(wrench = 0) and the gripper is just a remembered opening. The integrator does not clamp
at the joint limits: keeping q inside them is the controller's job, and a backend that
silently clamped would hide a controller that fails at it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from matrol.robots.model import RobotModel

Array = NDArray[np.float64]


class KinematicBackend:
    """Implements matrol.robots.backend.Backend by integrating the command."""

    name = "kinematic"

    def __init__(
        self, model: RobotModel, rate_hz: float = 1000.0, q0: ArrayLike | None = None
    ) -> None:
        if not rate_hz > 0.0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        self.model = model
        self.dt = 1.0 / rate_hz
        self.q: Array = np.zeros(model.nq)
        self.qd: Array = np.zeros(model.nq)
        self._dq: Array = np.zeros(model.nq)
        self.wrench: Array = np.zeros(6)
        self.gripper = 1.0
        self.time = 0.0
        self._steps = 0
        self.reset(model.q_home if q0 is None else q0)

    def reset(self, q: ArrayLike) -> None:
        q = np.asarray(q, dtype=float)
        if q.shape != self.q.shape:
            raise ValueError(f"expected {self.q.shape[0]} joint positions, got shape {q.shape}")
        self.q[:] = q
        self.qd[:] = 0.0
        self.time = 0.0
        self._steps = 0

    def step(self, qd_cmd: Array) -> None:
        self.qd[:] = qd_cmd
        np.multiply(self.qd, self.dt, out=self._dq)
        self.q += self._dq
        self._steps += 1
        # From the step count, so time does not drift by accumulated rounding.
        self.time = self._steps * self.dt

    def set_gripper(self, opening: float) -> None:
        self.gripper = min(max(float(opening), 0.0), 1.0)

    def close(self) -> None:
        """Nothing to release."""

    def report_fields(self) -> dict:
        return {}
