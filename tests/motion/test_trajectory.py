"""Trajectories: straight lines, twist consistency, SPEED/ACC durations, brake."""

import math

import numpy as np
import pytest

from matrol.geometry.pose import as_pose
from matrol.geometry.rotations import quat_angle, quat_conj, quat_mul, rpy_to_quat
from matrol.motion.timing import Trapezoid
from matrol.motion.trajectory import Brake, CartesianLimits, CartesianLine, JointLine

LIMITS = CartesianLimits(v_max=1.0, w_max=2.0, a_max=2.0, alpha_max=4.0, j_max=20.0)
START = as_pose([0.5, 0.0, 0.3, 0.707, 0.0, 0.707, 0.0])
GOAL = np.r_[0.3, 0.4, 0.5, rpy_to_quat(0.3, -1.0, 2.0)]
KINDS = ["trapezoid", "quintic", "minjerk"]


def buffers():
    return np.zeros(7), np.zeros(6)


def twist_by_finite_difference(traj, t, h=1e-6):
    (x0, v0), (x1, v1) = buffers(), buffers()
    traj.sample(t - h, x0, v0)
    traj.sample(t + h, x1, v1)
    dq = quat_mul(x1[3:], quat_conj(x0[3:]))  # base-frame increment: omega = 2 vec(dq) / dt
    return np.r_[(x1[:3] - x0[:3]) / (2 * h), 2 * dq[1:] / (2 * h)]


@pytest.mark.parametrize("kind", KINDS)
def test_line_stays_on_segment_and_hits_both_ends(kind):
    line = CartesianLine(START, GOAL, kind, 0.5, 0.3, LIMITS)
    x, xd = buffers()
    line.sample(0.0, x, xd)
    assert np.array_equal(x, START) and not xd.any()
    d = GOAL[:3] - START[:3]
    for t in np.linspace(0, line.duration, 41):
        line.sample(t, x, xd)
        off = x[:3] - START[:3]
        s = off @ d / (d @ d)
        assert 0.0 <= s <= 1.0
        assert np.linalg.norm(off - s * d) < 1e-12
        assert np.isclose(np.linalg.norm(x[3:]), 1.0)
    line.sample(line.duration, x, xd)
    assert np.allclose(x[:3], GOAL[:3], atol=1e-15)
    assert quat_angle(x[3:], GOAL[3:]) < 1e-7 and not xd.any()


@pytest.mark.parametrize("kind", KINDS)
def test_orientation_is_shortest_arc_slerp_with_common_timing(kind):
    line = CartesianLine(START, GOAL, kind, 1.0, 1.0, LIMITS)
    total = quat_angle(START[3:], GOAL[3:])
    x, xd = buffers()
    for t in np.linspace(0, line.duration, 17):
        line.sample(t, x, xd)
        s = line.timing.sample(t)[0]
        assert quat_angle(START[3:], x[3:]) == pytest.approx(s * total, abs=1e-7)
        assert quat_angle(x[3:], GOAL[3:]) == pytest.approx((1 - s) * total, abs=1e-7)


def test_far_hemisphere_goal_turns_the_short_way():
    goal = np.r_[START[:3], -rpy_to_quat(0.0, 0.0, 0.5)]
    start = np.r_[START[:3], 1.0, 0.0, 0.0, 0.0]
    line = CartesianLine(start, goal, "trapezoid", 1.0, 1.0, LIMITS)
    x, xd = buffers()
    line.sample(0.5 * line.duration, x, xd)
    assert quat_angle(start[3:], x[3:]) == pytest.approx(0.25)


@pytest.mark.parametrize("kind", KINDS)
def test_twist_matches_finite_differences_of_pose(kind):
    line = CartesianLine(START, GOAL, kind, 0.7, 0.4, LIMITS)
    x, xd = buffers()
    for t in np.linspace(0.01, line.duration - 0.01, 29):
        line.sample(t, x, xd)
        assert np.allclose(twist_by_finite_difference(line, t), xd, atol=1e-6)


@pytest.mark.parametrize(("speed", "acc"), [(1.0, 1.0), (0.2, 0.5), (0.05, 0.1), (0.5, 0.02)])
def test_translation_duration_is_the_speed_acc_trapezoid(speed, acc):
    # issue acceptance criterion: within 2% of the trapezoid from SPEED and ACC
    goal = np.r_[START[:3] + [0.1, -0.3, 0.2], START[3:]]
    line = CartesianLine(START, goal, "trapezoid", speed, acc, LIMITS)
    dist = math.dist(START[:3], goal[:3])
    v, a = speed * LIMITS.v_max, acc * LIMITS.a_max
    expected = 2 * math.sqrt(dist / a) if dist < v * v / a else dist / v + v / a
    assert line.duration == pytest.approx(expected, rel=0.02)
    assert line.duration == pytest.approx(Trapezoid.fit(dist, v, a).duration, rel=1e-12)


def test_rotation_can_set_the_duration_and_limits_hold():
    goal = np.r_[START[:3] + [0.01, 0, 0], rpy_to_quat(0.0, 0.0, 2.5)]
    line = CartesianLine(START, goal, "trapezoid", 0.5, 0.5, LIMITS)
    angle = quat_angle(START[3:], goal[3:])
    assert line.duration == pytest.approx(
        Trapezoid.fit(angle, 0.5 * LIMITS.w_max, 0.5 * LIMITS.alpha_max).duration
    )
    x, xd = buffers()
    speeds = []
    for t in np.linspace(0, line.duration, 401):
        line.sample(t, x, xd)
        speeds.append((np.linalg.norm(xd[:3]), np.linalg.norm(xd[3:])))
    lin, ang = np.max(speeds, axis=0)
    assert lin <= 0.5 * LIMITS.v_max and ang <= 0.5 * LIMITS.w_max * (1 + 1e-12)


def test_zero_move_and_bad_arguments():
    line = CartesianLine(START, START, "minjerk", 1.0, 1.0, LIMITS)
    assert line.duration == 0.0
    x, xd = buffers()
    line.sample(0.0, x, xd)
    assert np.allclose(x, START) and not xd.any()
    with pytest.raises(ValueError, match="SPEED"):
        CartesianLine(START, GOAL, "trapezoid", 1.5, 1.0, LIMITS)
    with pytest.raises(ValueError, match="a_max"):
        CartesianLimits(1.0, 1.0, 0.0, 1.0, 1.0)


@pytest.mark.parametrize("kind", KINDS)
def test_joint_line(kind):
    q0 = np.zeros(7)
    q1 = np.array([0.5, -1.0, 0.2, 1.5, 0.0, -0.3, 2.0])
    qd_max = np.full(7, 1.0)
    qdd_max = np.full(7, 2.0)
    line = JointLine(q0, q1, kind, 0.5, 0.5, qd_max, qdd_max, qddd_max=20.0)
    slowest = np.argmax(np.abs(q1 - q0))
    single = JointLine(
        q0[slowest : slowest + 1], q1[slowest : slowest + 1], kind, 0.5, 0.5, 1.0, 2.0, 20.0
    )
    assert line.duration == pytest.approx(single.duration)  # equal limits: largest move rules
    q, qd = np.zeros(7), np.zeros(7)
    line.sample_joint(line.duration, q, qd)
    assert np.allclose(q, q1) and not qd.any()
    h = 1e-6
    qa, qb, tmp = np.zeros(7), np.zeros(7), np.zeros(7)
    for t in np.linspace(0.01, line.duration - 0.01, 13):
        line.sample_joint(t, q, qd)
        assert np.all(np.abs(qd) <= 0.5 * qd_max + 1e-12)
        line.sample_joint(t - h, qa, tmp)
        line.sample_joint(t + h, qb, tmp)
        assert np.allclose((qb - qa) / (2 * h), qd, atol=1e-6)
        # every joint is at the same fraction of its move
        moving = q1 != q0
        assert np.allclose(
            (q - q0)[moving] / (q1 - q0)[moving], (q - q0)[slowest] / (q1 - q0)[slowest]
        )


def test_joint_line_minjerk_needs_jerk_limits():
    with pytest.raises(ValueError, match="jerk"):
        JointLine(np.zeros(2), np.ones(2), "minjerk", 1.0, 1.0, 1.0, 1.0)


@pytest.mark.parametrize(
    "twist",
    [[0.3, 0.0, 0.1, 0.5, 0.2, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 3.0], [0.5, -0.5, 0, 0, 0, 0]],
)
def test_brake_stops_within_deceleration_limits(twist):
    a_max, alpha_max = 2.0, 4.0
    twist = np.array(twist)
    brake = Brake(START, twist, a_max, alpha_max)
    x, xd = buffers()
    brake.sample(0.0, x, xd)
    assert np.allclose(x, START) and np.allclose(xd, twist)  # continuous with the motion
    dt = brake.duration / 200
    prev = xd.copy()
    for k in range(1, 201):
        brake.sample(k * dt, x, xd)
        dv = (xd - prev) / dt
        assert np.linalg.norm(dv[:3]) <= a_max * (1 + 1e-9)
        assert np.linalg.norm(dv[3:]) <= alpha_max * (1 + 1e-9)
        # decelerating along the current velocity: direction unchanged
        if np.linalg.norm(xd) > 1e-9:
            assert np.allclose(np.cross(xd[:3], twist[:3]), 0, atol=1e-12)
        prev = xd.copy()
    assert not xd.any()
    # one of the two decelerations is at its limit (minimum-time stop)
    assert max(np.linalg.norm(twist[:3]) / a_max, np.linalg.norm(twist[3:]) / alpha_max) == (
        pytest.approx(brake.duration)
    )
    stop = x.copy()
    brake.sample(brake.duration + 5.0, x, xd)
    assert np.array_equal(x, stop) and not xd.any()
    assert np.allclose(stop[:3], START[:3] + 0.5 * brake.duration * twist[:3])
    for t in np.linspace(0.01, brake.duration - 0.01, 7):
        brake.sample(t, x, xd)
        assert np.allclose(twist_by_finite_difference(brake, t), xd, atol=1e-6)


def test_brake_from_rest_is_a_hold():
    brake = Brake(START, np.zeros(6), 1.0, 1.0)
    x, xd = buffers()
    brake.sample(0.3, x, xd)
    assert brake.duration == 0.0 and np.allclose(x, START) and not xd.any()
