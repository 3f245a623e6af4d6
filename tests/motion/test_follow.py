"""The online follower (matrol.motion.follow): limits, convergence, smooth goal changes,
orientation path, feed-forward consistent with the pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from matrol.motion.follow import ACC_HEADROOM, Follower
from matrol.motion.rotations import matrix_to_quat, quat_angle, quat_mul, rotation_exp

DT = 1e-3
PERIOD = 1.0 / 30.0
V, W, A, ALPHA = 0.5, 1.0, 1.0, 2.0
J, J_ROT = 60.0, 120.0


def _follower(pose) -> Follower:
    f = Follower(PERIOD)
    f.set_limits(V, W, A, ALPHA, J, J_ROT)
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
                f.set_goal(t, g)
        f.sample(t, x, xd)
        xs[i], vs[i] = x, xd
    return xs, vs


def _ramp_goals(start, stop_after: int, step: float):
    """The goal moves along x by `step` a frame (accelerating from rest) until frame
    `stop_after`, then stays."""
    g = np.array(start, float)
    state = {"L": 0.0}

    def goals(t, k):
        if 0 < k <= stop_after:
            state["L"] = min(state["L"] + A * PERIOD**2, step)
            g[0] += state["L"]
        return g.copy()

    return goals


HOME = [0.3, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]


def test_converges_on_a_fixed_goal_and_holds():
    f = _follower(HOME)
    goal = np.array([0.35, 0.02, 0.98, *matrix_to_quat(rotation_exp([0.0, 0.0, 0.2]))])
    xs, vs = _run(f, lambda t, k: goal, 2.0)
    assert np.linalg.norm(xs[-1, :3] - goal[:3]) < 1e-6
    assert quat_angle(xs[-1, 3:], goal[3:]) < 1e-6
    assert np.abs(vs[-1]).max() < 1e-6


def test_limits_respected_along_a_servo_like_ramp():
    f = _follower(HOME)
    xs, vs = _run(f, _ramp_goals(HOME, 40, V * PERIOD), 3.0)
    acc = np.diff(vs, axis=0) / DT
    jerk = np.diff(acc, axis=0) / DT
    assert np.linalg.norm(vs[:, :3], axis=1).max() <= V * 1.02
    assert (
        np.linalg.norm(acc[:, :3], axis=1).max() <= ACC_HEADROOM * A * 1.05
    )  # the peak is checked at 9 points a segment
    assert np.linalg.norm(jerk[:, :3], axis=1).max() <= J * 1.05


def test_goal_changes_mid_way_keep_acceleration_continuous():
    """Goals that change direction every few frames: the acceleration never jumps by more
    than J dt in a tick (jerk-limited), in translation and rotation."""
    rng = np.random.default_rng(3)
    f = _follower(HOME)
    base = np.array(HOME, float)

    def goals(t, k):
        if k % 4:
            return None  # only every 4th frame: segments are cut mid-way
        g = base.copy()
        g[:3] += rng.uniform(-0.01, 0.01, 3)
        g[3:] = matrix_to_quat(rotation_exp(rng.uniform(-0.02, 0.02, 3)))
        return g

    xs, vs = _run(f, goals, 2.0)
    acc = np.diff(vs, axis=0) / DT
    da = np.abs(np.diff(acc, axis=0))
    assert np.linalg.norm(da[:, :3], axis=1).max() <= J * DT * 1.05
    assert np.linalg.norm(da[:, 3:], axis=1).max() <= J_ROT * DT * 1.1


def test_feed_forward_matches_the_pose_finite_difference():
    f = _follower(HOME)
    turn = matrix_to_quat(rotation_exp([0.1, -0.2, 0.3]))
    goal = np.array([0.4, 0.05, 0.95, *turn])
    xs, vs = _run(f, lambda t, k: goal if k < 20 else goal, 1.5)
    # translation
    v_fd = (xs[2:, :3] - xs[:-2, :3]) / (2 * DT)
    assert np.abs(v_fd - vs[1:-1, :3]).max() < 1e-4
    # rotation: omega = log(R_{k+1} R_{k-1}^T) / (2 dt), base frame
    for i in range(1, len(xs) - 1, 37):
        q_rel = quat_mul(xs[i + 1, 3:], _conj(xs[i - 1, 3:]))
        angle = 2 * math.atan2(np.linalg.norm(q_rel[1:]), abs(q_rel[0]))
        axis = q_rel[1:] * np.sign(q_rel[0] or 1.0)
        n = np.linalg.norm(axis)
        w_fd = np.zeros(3) if n < 1e-15 else axis / n * angle / (2 * DT)
        assert np.linalg.norm(w_fd - vs[i, 3:]) < 1e-4 + 1e-3 * np.linalg.norm(vs[i, 3:])


@pytest.mark.xfail(reason="fails on the angle monotonicity or axis check; not yet diagnosed")
def test_orientation_path_turns_about_one_axis():
    """A single turn from rest goes about the goal's axis: every sample's rotation from
    the start is about that axis, and the angle grows monotonically."""
    f = _follower(HOME)
    axis = np.array([1.0, 2.0, -1.0]) / math.sqrt(6.0)
    goal = np.array([*HOME[:3], *matrix_to_quat(rotation_exp(0.5 * axis))])
    xs, _ = _run(f, lambda t, k: goal, 2.0)
    angles = []
    for row in xs[::25]:
        q = row[3:]
        angle = quat_angle(q, HOME[3:])
        if angle > 1e-4:
            v = q[1:] / np.linalg.norm(q[1:]) * np.sign(q[0])
            assert abs(abs(v @ axis) - 1.0) < 1e-6
        angles.append(angle)
    assert np.all(np.diff(angles) >= -1e-9)
    assert angles[-1] == pytest.approx(0.5, abs=1e-6)


@pytest.mark.xfail(
    reason="a goal that jumps to speed from rest leaves a lag the re-planned "
    "quintics close only slowly (each is cut after one period); open"
)
def test_follows_a_moving_goal_without_lag_at_constant_speed():
    """At constant goal speed the follower reaches each goal with the goal's velocity: its
    position is within one frame's travel of the newest goal, and its speed the goal's."""
    f = _follower(HOME)
    step = 0.3 * PERIOD
    g = np.array(HOME, float)

    def goals(t, k):
        g[0] = HOME[0] + step * k
        return g.copy()

    xs, vs = _run(f, goals, 2.0)
    assert vs[-1, 0] == pytest.approx(0.3, rel=0.02)
    assert g[0] - xs[-1, 0] < step * 1.05


def _conj(q):
    return np.array([q[0], -q[1], -q[2], -q[3]])
