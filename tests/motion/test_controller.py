"""TaskController: Eq. 2-7 on the kinematic backend, null space, limits, singularities."""

from __future__ import annotations

import numpy as np
import pytest

from matrol.geometry.rotations import quat_angle, quat_from_axis_angle, quat_mul
from matrol.motion.controller import TaskController
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel

ZERO6 = np.zeros(6)


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.load("pa10")


def regular_configurations(model: RobotModel, count: int, seed: int) -> list[np.ndarray]:
    """Random q well inside the limits and well away from singularities (no damping)."""
    rng = np.random.default_rng(seed)
    out: list[np.ndarray] = []
    while len(out) < count:
        q = model.random_q(rng, margin=0.3)
        if model.manipulability(q) > 0.05:
            out.append(q)
    return out


def run(
    backend: KinematicBackend, ctl: TaskController, x_d: np.ndarray, seconds: float
) -> list[np.ndarray]:
    """Hold the target x_d; returns the commanded velocities, tick by tick."""
    commands = []
    for _ in range(round(seconds / backend.dt)):
        qd = ctl.compute(backend.q, x_d, ZERO6)
        commands.append(qd.copy())
        backend.step(qd)
    return commands


def test_converges_to_a_static_target(model: RobotModel) -> None:
    backend = KinematicBackend(model)
    ctl = TaskController(model, backend.dt)
    start = model.tcp_pose(backend.q)
    x_d = start.copy()
    x_d[:3] += [0.08, -0.1, 0.05]
    x_d[3:] = quat_mul(quat_from_axis_angle([1, 1, 0], np.radians(25)), start[3:])
    commands = run(backend, ctl, x_d, 1.5)
    reached = model.tcp_pose(backend.q)
    assert np.linalg.norm(reached[:3] - x_d[:3]) < 0.5e-3
    assert np.degrees(quat_angle(reached[3:], x_d[3:])) < 0.2
    assert np.all(np.abs(commands) <= model.qd_max + 1e-12)


def test_error_quaternion_hemisphere(model: RobotModel) -> None:
    ctl = TaskController(model, 1e-3)
    q = model.q_home
    x_d = model.tcp_pose(q)
    x_d[3:] = quat_mul(quat_from_axis_angle([0, 0, 1], 0.1), x_d[3:])
    qd = ctl.compute(q, x_d, ZERO6).copy()
    x_d[3:] *= -1.0  # the same orientation
    np.testing.assert_allclose(ctl.compute(q, x_d, ZERO6), qd, atol=1e-12)


def test_jbar_is_a_right_inverse(model: RobotModel) -> None:
    # With xi = 0 and a zero pose error, qd = Jbar xdot_d, so J qd = xdot_d (Eq. 3).
    ctl = TaskController(model, 1e-3, kn1=0.0)
    rng = np.random.default_rng(5)
    for q in regular_configurations(model, 20, seed=6):
        xd = rng.uniform(-0.1, 0.1, 6)
        qd = ctl.compute(q, model.tcp_pose(q), xd)
        assert ctl.damping == 0.0
        np.testing.assert_allclose(model.tcp_jacobian(q) @ qd, xd, atol=1e-9)


def test_null_space_motion_leaves_the_tcp_still(model: RobotModel) -> None:
    # With a zero task command, qd = N xi: J N xi = 0 (Eq. 2), for any posture target.
    ctl = TaskController(model, 1e-3)
    rng = np.random.default_rng(7)
    for q in regular_configurations(model, 20, seed=8):
        ctl.set_null_target(None, model.random_q(rng), gain=0.5)
        qd = ctl.compute(q, model.tcp_pose(q), ZERO6)
        assert np.linalg.norm(qd) > 1e-6
        np.testing.assert_allclose(model.tcp_jacobian(q) @ qd, 0.0, atol=1e-9)


def test_weighted_generalised_inverse_matches_eq_3(model: RobotModel) -> None:
    weights = np.array([4.0, 3.0, 1.0, 2.0, 0.5, 1.0, 0.25])
    ctl = TaskController(model, 1e-3, weights=weights)
    target = np.array([0.5, -0.2, 0.1, 0.3, -0.4, 0.2, 0.0])
    ctl.set_null_target(None, target, gain=0.2)
    rng = np.random.default_rng(9)
    w_inv = np.diag(1.0 / weights)
    for q in regular_configurations(model, 10, seed=10):
        xd = rng.uniform(-0.05, 0.05, 6)
        J = model.tcp_jacobian(q)
        jbar = w_inv @ J.T @ np.linalg.inv(J @ w_inv @ J.T)
        expected = jbar @ xd + (np.eye(model.nq) - jbar @ J) @ (-0.2 * (q - target))
        assert np.all(np.abs(expected) < model.qd_max)  # no speed scaling
        np.testing.assert_allclose(ctl.compute(q, model.tcp_pose(q), xd), expected, atol=1e-9)


def test_nullmove_turns_joint_1_with_the_tcp_fixed(model: RobotModel) -> None:
    backend = KinematicBackend(model, q0=model.postures["bench"])  # the elbow well bent
    ctl = TaskController(model, backend.dt)
    x_d = model.tcp_pose(backend.q)
    target = backend.q[0] + 0.5
    ctl.set_null_target(0, target, gain=4.0)
    worst = 0.0
    for _ in range(4000):
        backend.step(ctl.compute(backend.q, x_d, ZERO6))
        worst = max(worst, float(np.linalg.norm(model.tcp_pose(backend.q)[:3] - x_d[:3])))
    assert abs(backend.q[0] - target) < 1e-3
    assert worst < 1e-3
    assert quat_angle(model.tcp_pose(backend.q)[3:], x_d[3:]) < 1e-3


def test_reset_null_is_the_papers_law(model: RobotModel) -> None:
    ctl = TaskController(model, 1e-3, kn1=1.5)
    ctl.set_null_target(None, np.ones(model.nq))
    ctl.reset_null()
    np.testing.assert_array_equal(ctl.kn, [1.5, 0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(ctl.q_null, 0.0)


def test_speed_scaling_keeps_the_direction(model: RobotModel) -> None:
    ctl = TaskController(model, 1e-3, kn1=0.0)
    q = model.q_home
    x_d = model.tcp_pose(q)
    xd = np.array([0.02, 0.01, -0.01, 0.0, 0.02, 0.01])
    slow = ctl.compute(q, x_d, xd).copy()
    fast = ctl.compute(q, x_d, 1000.0 * xd)
    assert np.max(np.abs(fast) / model.qd_max) == pytest.approx(1.0)
    np.testing.assert_allclose(fast / np.linalg.norm(fast), slow / np.linalg.norm(slow))


def test_limits_hold_when_the_target_is_unreachable(model: RobotModel) -> None:
    backend = KinematicBackend(model)
    ctl = TaskController(model, backend.dt)
    x_d = model.tcp_pose(backend.q)
    x_d[:3] = [-2.0, 1.0, 2.5]
    x_d[3:] = quat_from_axis_angle([0, 1, 0], 3.0)
    for _ in range(4000):
        qd = ctl.compute(backend.q, x_d, ZERO6)
        assert np.all(np.abs(qd) <= model.qd_max + 1e-12)
        backend.step(qd)
        assert np.all(backend.q >= model.q_min) and np.all(backend.q <= model.q_max)


def test_joint_mode_converges_and_stops_at_the_limits(model: RobotModel) -> None:
    bench = model.postures["bench"]
    backend = KinematicBackend(model, q0=bench)
    ctl = TaskController(model, backend.dt)
    q_d = 0.5 * bench + 0.2
    for _ in range(1000):
        qd = ctl.compute_joint(backend.q, q_d, np.zeros(model.nq))
        assert np.all(np.abs(qd) <= model.qd_max + 1e-12)
        backend.step(qd)
    np.testing.assert_allclose(backend.q, q_d, atol=1e-6)

    beyond = model.q_max + 1.0
    for _ in range(8000):
        backend.step(ctl.compute_joint(backend.q, beyond, np.zeros(model.nq)))
        assert np.all(backend.q <= model.q_max)
    np.testing.assert_allclose(backend.q, model.q_max - 0.005, atol=1e-9)


def test_a_joint_outside_the_margin_is_not_pushed(model: RobotModel) -> None:
    ctl = TaskController(model, 1e-3)
    q = model.q_max.copy()  # on the hard limit, outside the margin band
    zero = np.zeros(model.nq)
    np.testing.assert_array_equal(ctl.compute_joint(q, q + 0.1, zero), 0.0)
    assert np.all(ctl.compute_joint(q, q - 0.1, zero) < 0.0)


def test_damping_keeps_qd_finite_stretched_up(model: RobotModel) -> None:
    ctl = TaskController(model, 1e-3)
    q = np.zeros(model.nq)  # straight up: every axis on one line or parallel
    for offset in ([0.0, 0.1, 0.0], [0.0, 0.0, -0.1], [0.1, 0.1, 0.0]):
        x_d = model.tcp_pose(q)
        x_d[:3] += offset
        qd = ctl.compute(q, x_d, ZERO6)
        assert ctl.manipulability < 1e-9 and ctl.damping == pytest.approx(ctl.lambda_max)
        assert np.all(np.isfinite(qd)) and np.all(np.abs(qd) <= model.qd_max + 1e-12)


def test_damping_is_off_away_from_singularities(model: RobotModel) -> None:
    ctl = TaskController(model, 1e-3)
    ctl.compute(model.q_home, model.tcp_pose(model.q_home), ZERO6)
    assert ctl.manipulability > ctl.w_threshold and ctl.damping == 0.0


def test_force_term(model: RobotModel) -> None:
    # Target = current pose, no null motion: J qd = Kf (f - f_d).
    kf = np.array([0.01, 0.02, 0.03, 0.0, 0.0, 0.0])
    ctl = TaskController(model, 1e-3, kn1=0.0, kf=kf)
    q = model.q_home
    x_d = model.tcp_pose(q)
    wrench = np.array([1.0, -2.0, 3.0, 0.1, 0.2, 0.3])
    f_d = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    qd = ctl.compute(q, x_d, ZERO6, wrench, f_d)
    np.testing.assert_allclose(model.tcp_jacobian(q) @ qd, kf * (wrench - f_d), atol=1e-12)
    # Without a desired wrench the term is off.
    np.testing.assert_allclose(ctl.compute(q, x_d, ZERO6, wrench), 0.0, atol=1e-12)
