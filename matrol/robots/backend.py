"""The Backend protocol: what the runtime needs from a robot, simulated or real.

A backend is advanced once per control tick with the commanded joint velocities
(the PA10 is velocity controlled by its own servo, so this is the whole interface
to the arm). State arrays are owned by the backend and updated in place every
step: callers may keep references to them but must not write into them.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from matrol.robots.model import RobotModel


class SafetyStop(Exception):
    """Raised by Backend.step when the robot must stop at once (e.g. the wrist force
    passed its limit). The runtime ends the program with a safety error at its line."""


@runtime_checkable
class Backend(Protocol):
    name: str
    """Short name for reports: "kinematic", "mujoco", ..."""

    model: RobotModel
    """The kinematic model the controller uses (one source of truth with the backend)."""

    dt: float
    """Control period in seconds (1 / rate)."""

    time: float
    """Simulated (or wall) time in seconds since reset."""

    q: np.ndarray
    """Measured joint positions, shape (n,), radians."""

    qd: np.ndarray
    """Measured joint velocities, shape (n,), rad/s."""

    wrench: np.ndarray
    """Wrist force/torque, shape (6,) [fx fy fz tx ty tz] in the base frame, N and Nm;
    the force the environment exerts on the tool. Zeros where there is no sensor."""

    gripper: float
    """Gripper opening command last applied: 1 open, 0 closed (values between allowed)."""

    def reset(self, q: np.ndarray) -> None:
        """Put the arm at joint positions `q` at rest, time 0."""

    def step(self, qd_cmd: np.ndarray) -> None:
        """Track the commanded joint velocities for one control period and advance time."""

    def set_gripper(self, opening: float) -> None:
        """Command the gripper: 1 opens, 0 closes."""

    def close(self) -> None:
        """Release resources (renderers, viewers, connections)."""

    def report_fields(self) -> dict:
        """Backend-specific entries for the run report (scene, objects, sensor peaks...)."""
