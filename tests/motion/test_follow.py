"""The online follower (matrol.motion.follow): limits, the rate lambda, smooth goal
changes, the orientation path, the feed-forward, holding."""

from __future__ import annotations

import math

import numpy as np
import pytest

from matrol.geometry.rotations import (
    matrix_to_quat,
    quat_angle,
    quat_mul,
    quat_to_matrix,
    rotation_exp,
    rotation_log,
)
from matrol.motion.follow import (
    BRAKE_FRACTION,
    JOINT_ACC_FRACTION,
    JOINT_SPEED_FRACTION,
    LAMBDA_MAX,
    Follower,
    servo_rate,
)

DT = 1e-3
PERIOD = 1.0 / 30.0
V, W, A, ALPHA = 0.5, 1.0, 1.0, 2.0
LAM = servo_rate(0.5, 30.0)
HOME = np.array([0.3, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0])


def _follower(pose=HOME, limits=(V, W, A, ALPHA), rate=LAM) -> Follower:
    f = Follower(rate)
    f.set_limits(*limits)
    f.start(0.0, np.asarray(pose, float), np.zeros(6))
    return f


def _run(f: Follower, goals, seconds: float):
    """Sample every tick; goals(t, k) -> pose or None, asked at every camera frame k."""
    n = int(round(seconds / DT))
    xs, vs = np.zeros((n, 7)), np.zeros((n, 6))
    x, xd = np.zeros(7), np.zeros(6)
    frame = 0
    for i in range(n):
        t = i * DT
        if t >= frame * PERIOD - 1e-12:
            g = goals(t, frame)
            frame += 1
            if g is not None:
                f.set_goal(g)
        f.sample(t, x, xd)
        xs[i], vs[i] = x, xd
    return xs, vs


def _pose(p, rotvec) -> np.ndarray:
    return np.array([*p, *matrix_to_quat(rotation_exp(rotvec))])


def _errors(xs, goal):
    pos = np.linalg.norm(xs[:, :3] - goal[:3], axis=1)
    ori = np.array([quat_angle(q, goal[3:]) for q in xs[:, 3:]])
    return pos, ori


def test_the_rate_matches_the_discrete_gain():
    assert servo_rate(0.5, 30.0) == pytest.approx(math.log(2.0) * 30.0)
    assert servo_rate(1.0, 30.0) == LAMBDA_MAX
    with pytest.raises(ValueError, match="positive"):
        Follower(0.0)


def test_a_far_goal_within_speed_and_acceleration_and_straight_in():
    f = _follower()
    goal = _pose([0.8, 0.1, 0.9], [0.0, 0.3, 0.4])  # 0.51 m, 0.5 rad
    xs, vs = _run(f, lambda t, k: goal, 3.0)
    acc = np.diff(vs, axis=0) / DT
    assert np.linalg.norm(vs[:, :3], axis=1).max() <= V * (1 + 1e-9)
    assert np.linalg.norm(vs[:, 3:], axis=1).max() <= W * (1 + 1e-9)
    assert np.linalg.norm(acc[:, :3], axis=1).max() <= A * (1 + 1e-6)
    assert np.linalg.norm(acc[:, 3:], axis=1).max() <= ALPHA * (1 + 1e-6)
    pos, ori = _errors(xs, goal)
    # Straight in, then the linear tail (below the knee, 1.6 mm) overshoots by 0.2 mm.
    near = np.argmax(pos < 1e-3)
    assert np.all(np.diff(pos[:near]) <= 1e-12) and np.all(np.diff(ori[:near]) <= 1e-12)
    d = goal[:3] - HOME[:3]
    assert ((xs[:, :3] - goal[:3]) @ d).max() / np.linalg.norm(d) < 0.5e-3
    assert pos[-1] < 1e-6 and ori[-1] < 1e-6
    # Near the minimum time at the limits: 0.51 m at 0.5 m/s, accelerating at A and
    # braking at BRAKE_FRACTION A, is about 1.02 + 0.25 + 0.28 s.
    t_5mm = DT * np.argmax(pos < 5e-3)
    assert t_5mm < 0.51 / V + V / (2 * A) + V / (2 * BRAKE_FRACTION * A) + 0.1


def test_position_and_rotation_move_in_step_on_a_straight_line():
    f = _follower()
    goal = _pose([0.6, 0.2, 0.8], [0.2, -0.5, 0.1])
    xs, _ = _run(f, lambda t, k: goal, 3.0)
    d = goal[:3] - HOME[:3]
    u = (xs[:, :3] - HOME[:3]) @ d / (d @ d)  # fraction of the way, position
    off_line = np.linalg.norm(xs[:, :3] - HOME[:3] - np.outer(u, d), axis=1)
    assert off_line.max() < 1e-9
    angle = quat_angle(goal[3:], HOME[3:])
    frac_rot = np.array([quat_angle(q, HOME[3:]) for q in xs[:, 3:]]) / angle
    assert np.abs(frac_rot - u).max() < 1e-6


def test_converges_exponentially_at_the_discrete_rate():
    """Unsaturated (a 2 mm goal, generous limits): the error is at most (1 - K_g)^(k-1) of
    the first after k camera periods, and its envelope decays at lambda."""
    f = _follower(limits=(10.0, 10.0, 1e3, 1e3))
    goal = _pose([0.302, 0.0, 1.0], [0.0, 0.0, 0.002])
    xs, _ = _run(f, lambda t, k: goal, 0.6)
    pos, ori = _errors(xs, goal)
    for k in range(1, 15):
        i = int(round(k * PERIOD / DT))
        assert pos[i] <= 2e-3 * 0.5 ** (k - 1)
        assert ori[i] <= 2e-3 * 0.5 ** (k - 1)
    # The poles are -lambda (1 +- i): over a period of the oscillation, 2 pi / lambda,
    # the envelope falls by exp(-2 pi) (the one-tick integration delay slows it a little).
    assert np.abs(pos[int(0.2 / DT) :]).max() < 2e-3 * math.exp(-0.9 * LAM * 0.2)


def test_a_goal_jump_mid_motion_keeps_velocity_continuous_and_acceleration_bounded():
    f = _follower()
    g1 = _pose([0.6, 0.0, 1.0], [0.0, 0.0, 0.3])
    g2 = _pose([0.2, 0.2, 0.9], [0.3, 0.0, -0.2])
    xs, vs = _run(f, lambda t, k: g1 if k < 15 else g2, 3.0)
    dv = np.diff(vs, axis=0)
    acc = dv / DT
    assert np.linalg.norm(dv[:, :3], axis=1).max() <= A * DT * (1 + 1e-6)
    assert np.linalg.norm(acc[:, 3:], axis=1).max() <= ALPHA * (1 + 1e-6)
    pos, ori = _errors(xs, g2)
    assert pos[-1] < 1e-6 and ori[-1] < 1e-6


def test_a_near_goal_at_speed_1_acc_1_settles_without_a_limit_cycle():
    """bench_servo's near episode: 5 cm and 10 deg off, SPEED 1 and ACC 1 (1 m/s, 2 m/s^2,
    2 rad/s, 4 rad/s^2): in the goal's 5 mm and 6 deg within 0.35 s, and at rest on it
    within 1 um after 1 s (a jerk limit in this loop made a 5 to 7 mm limit cycle)."""
    f = _follower(limits=(1.0, 2.0, 2.0, 4.0))
    goal = _pose([0.33, 0.03, 1.03], [0.1, 0.1, -0.1])  # 5.2 cm, 9.9 deg
    xs, vs = _run(f, lambda t, k: goal, 1.5)
    pos, ori = _errors(xs, goal)
    inside = (pos < 5e-3) & (ori < math.radians(6.0))
    assert inside[350:].all()
    assert pos[1000:].max() < 1e-6 and ori[1000:].max() < 1e-6
    assert np.abs(vs[1000:]).max() < 1e-4


def test_noisy_goals_keep_the_acceleration_within_its_limit():
    """A goal jittering by 1 mm / 0.1 deg each frame (camera noise): bounded acceleration,
    and the reference's own jitter is much smaller than the goal's."""
    rng = np.random.default_rng(4)
    f = _follower()
    base = _pose([0.4, 0.0, 1.0], [0.0, 0.0, 0.0])

    def goals(t, k):
        g = base.copy()
        g[:3] += rng.normal(0.0, 1e-3, 3)
        g[3:] = matrix_to_quat(rotation_exp(rng.normal(0.0, math.radians(0.1), 3)))
        return g

    xs, vs = _run(f, goals, 2.0)
    acc = np.diff(vs, axis=0) / DT
    assert np.linalg.norm(acc[:, :3], axis=1).max() <= A * (1 + 1e-6)
    tail = xs[1000:, :3] - base[:3]
    assert np.std(tail, axis=0).max() < 0.7e-3


def test_orientation_path_turns_about_one_axis():
    """A single turn from rest goes about the goal's axis, monotonically (up to the tail's
    overshoot), to the goal."""
    f = _follower()
    axis = np.array([1.0, 2.0, -1.0]) / math.sqrt(6.0)
    start = quat_to_matrix(HOME[3:])
    goal = np.array([*HOME[:3], *matrix_to_quat(rotation_exp(0.5 * axis) @ start)])
    xs, _ = _run(f, lambda t, k: goal, 2.0)
    angles = []
    for row in xs[::25]:
        rel = rotation_log(quat_to_matrix(row[3:]) @ start.T)  # base frame
        angle = float(np.linalg.norm(rel))
        if angle > 1e-6:
            assert abs(rel @ axis / angle - 1.0) < 1e-9
        angles.append(angle)
    angles = np.array(angles)
    near = np.argmax(angles > 0.5 - 1e-3)  # then the linear tail's small overshoot
    assert np.all(np.diff(angles[:near]) >= -1e-12) and angles.max() < 0.5 + 0.5e-3
    assert angles[-1] == pytest.approx(0.5, abs=1e-6)
    assert np.all(np.linalg.norm(xs[:, :3] - HOME[:3], axis=1) < 1e-12)


def test_feed_forward_is_the_forward_difference_of_the_pose():
    f = _follower()
    goal = _pose([0.4, 0.05, 0.95], [0.1, -0.2, 0.3])
    xs, vs = _run(f, lambda t, k: goal, 1.5)
    v_fd = (xs[1:, :3] - xs[:-1, :3]) / DT
    assert np.abs(v_fd - vs[:-1, :3]).max() < 1e-9
    for i in range(0, len(xs) - 1, 37):
        q_rel = quat_mul(xs[i + 1, 3:], xs[i, 3:] * [1, -1, -1, -1])
        w_fd = rotation_log(quat_to_matrix(q_rel)) / DT
        assert np.linalg.norm(w_fd - vs[i, 3:]) < 1e-7


def test_joint_load_scales_the_speed_and_acceleration_limits():
    """Told that moving toward the goal at the speed limits needs twice the most loaded
    joint's speed limit (and three times its acceleration limit), the follower slows to
    JOINT_SPEED_FRACTION / 2 of its speed limit, decelerating within JOINT_ACC_FRACTION / 3
    of ACC, and keeps its direction; unloaded, it goes back to full speed."""
    f = _follower()
    goal = _pose([5.3, 0.0, 1.0], [0.0, 0.0, 0.0])  # 5 m along x: cruising at V
    x, xd = np.zeros(7), np.zeros(6)
    f.set_goal(goal)
    for i in range(800):
        f.sample(i * DT, x, xd)
    assert xd[0] == pytest.approx(V)
    twist = np.zeros(6)
    assert f.toward_goal(twist)
    assert twist == pytest.approx([V, 0, 0, 0, 0, 0])
    f.joint_load(2.0, 3.0)
    vs = []
    for i in range(800, 3000):
        f.sample(i * DT, x, xd)
        vs.append(xd.copy())
    vs = np.array(vs)
    assert vs[-1, 0] == pytest.approx(JOINT_SPEED_FRACTION * V / 2.0, rel=1e-2)
    assert np.abs(np.diff(vs[:, 0])).max() <= JOINT_ACC_FRACTION / 3.0 * A * DT * (1 + 1e-6)
    assert np.abs(vs[:, 1:]).max() < 1e-12
    f.joint_load(0.0, 0.0)
    for i in range(3000, 3800):
        f.sample(i * DT, x, xd)
    assert xd[0] == pytest.approx(V)
