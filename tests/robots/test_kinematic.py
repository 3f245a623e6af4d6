"""KinematicBackend: ideal integration of the commanded joint velocities."""

from __future__ import annotations

import numpy as np
import pytest

from matrol.robots.backend import Backend
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.load("pa10")


def test_implements_the_backend_protocol(model: RobotModel) -> None:
    backend = KinematicBackend(model)
    assert isinstance(backend, Backend)
    assert backend.name == "kinematic" and backend.model is model
    assert backend.dt == pytest.approx(1e-3)
    np.testing.assert_array_equal(backend.q, model.q_home)
    np.testing.assert_array_equal(backend.qd, 0.0)
    np.testing.assert_array_equal(backend.wrench, np.zeros(6))
    assert backend.time == 0.0 and backend.gripper == 1.0


def test_step_integrates_the_command_in_place(model: RobotModel) -> None:
    backend = KinematicBackend(model, rate_hz=500.0, q0=np.zeros(model.nq))
    q, qd = backend.q, backend.qd
    cmd = np.linspace(-0.7, 0.7, model.nq)
    for _ in range(250):
        backend.step(cmd)
    assert backend.q is q and backend.qd is qd
    np.testing.assert_allclose(q, 0.5 * cmd, atol=1e-12)
    np.testing.assert_array_equal(qd, cmd)
    assert backend.time == 0.5  # exact: counted in steps, not summed


def test_reset_puts_the_arm_at_rest(model: RobotModel) -> None:
    backend = KinematicBackend(model)
    backend.step(np.ones(model.nq))
    target = np.full(model.nq, 0.1)
    backend.reset(target)
    np.testing.assert_array_equal(backend.q, target)
    np.testing.assert_array_equal(backend.qd, 0.0)
    assert backend.time == 0.0
    with pytest.raises(ValueError):
        backend.reset(np.zeros(3))


def test_gripper_opening_is_kept_within_0_and_1(model: RobotModel) -> None:
    backend = KinematicBackend(model)
    backend.set_gripper(0.0)
    assert backend.gripper == 0.0
    backend.set_gripper(0.3)
    assert backend.gripper == 0.3
    backend.set_gripper(2.0)
    assert backend.gripper == 1.0
    backend.close()


def test_rejects_a_bad_rate(model: RobotModel) -> None:
    with pytest.raises(ValueError):
        KinematicBackend(model, rate_hz=0.0)
