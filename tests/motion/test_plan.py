"""The plan check of a straight line (matrol.motion.arm.Arm.move): before it refuses a line
that takes a joint past its limit it tries the arm's redundancy (a self-motion, the TCP
fixed) and, for a half turn, the other arc about the opposite axis, which is as short."""

from __future__ import annotations

import math

import numpy as np
import pytest

from matrol.geometry.pose import frame_to_pose, pose_error
from matrol.geometry.rotations import quat_angle
from matrol.motion import arm as arm_module
from matrol.motion.arm import Arm, MotionError, SelfMotionThenLine
from matrol.motion.trajectory import CartesianLimits, CartesianLine
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel
from matrol.robots.scene import READY_Q

TOOL_PLUS_X = frame_to_pose([0.4, 0.0, 0.8, 0.707, 0.0, -0.707, 0.0])
"""A frame as the tutorial writes them (tool along +x): half a turn from the listing's
FRAME 1 (tool along -x), where the arm starts in scene "default"."""


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.load()


def _arm(model: RobotModel, q0) -> Arm:
    return Arm(KinematicBackend(model, q0=np.array(q0, dtype=float)))


def _run(arm: Arm) -> None:
    for _ in range(60000):
        if not arm.busy:
            return
        arm.tick()
    raise AssertionError("the motion did not end")


def _arrived(arm: Arm, goal) -> None:
    dp, angle = pose_error(arm.here(), goal)
    assert arm.failure is None and arm.joint_limit_violations == 0
    assert dp < 1e-3 and angle < math.radians(0.5), (dp, math.degrees(angle))


@pytest.fixture
def only(monkeypatch):
    """Turn the plan check's rescues on or off for one test."""

    def set_(self_motion: bool, other_arc: bool) -> None:
        monkeypatch.setattr(arm_module, "SELF_MOTION", self_motion)
        monkeypatch.setattr(arm_module, "HALF_TURN_OTHER_ARC", other_arc)

    return set_


def test_the_other_arc_of_a_half_turn_ends_at_the_same_goal_turning_the_other_way():
    limits = CartesianLimits(1.0, 1.0, 2.0, 2.0, 10.0)
    start = frame_to_pose([0.0, 0.0, 1.1, 0.707, 0.0, 0.707, 0.0])
    one, other = (CartesianLine(start, TOOL_PLUS_X, "trapezoid", 0.5, 0.5, limits, other_way=w)
                  for w in (False, True))  # fmt: skip
    assert one.half_turn and other.half_turn and other.other_way
    x, xd = np.zeros(7), np.zeros(6)
    ends, middles, spins = [], [], []
    for line in (one, other):
        line.sample(line.duration, x, xd)
        ends.append(x.copy())
        line.sample(line.duration / 2, x, xd)
        middles.append(x.copy())
        spins.append(xd[3:].copy())
    for end in ends:
        assert np.allclose(end[:3], TOOL_PLUS_X[:3]) and quat_angle(end[3:], TOOL_PLUS_X[3:]) < 1e-9
    assert np.allclose(middles[0][:3], middles[1][:3])  # the same straight line in position
    assert quat_angle(middles[0][3:], middles[1][3:]) == pytest.approx(math.pi, abs=1e-6)
    assert spins[0] @ spins[1] < 0  # turning about opposite axes


def test_only_a_half_turn_has_another_arc():
    limits = CartesianLimits(1.0, 1.0, 2.0, 2.0, 10.0)
    start = frame_to_pose([0.5, 0.0, 0.8, 1.0, 0.0, 0.0, 0.0])
    quarter = frame_to_pose([0.5, 0.0, 0.8, 0.707, 0.0, 0.707, 0.0])
    assert not CartesianLine(start, quarter, "trapezoid", 0.5, 0.5, limits).half_turn
    with pytest.raises(ValueError, match="one shortest arc"):
        CartesianLine(start, quarter, "trapezoid", 0.5, 0.5, limits, other_way=True)


def test_a_half_turn_refused_one_way_round_runs_the_other(model, only):
    only(self_motion=False, other_arc=False)
    with pytest.raises(MotionError, match=r"past its limit .* and no self-motion"):
        _arm(model, READY_Q).move(TOOL_PLUS_X)
    only(self_motion=False, other_arc=True)
    arm = _arm(model, READY_Q)
    arm.move(TOOL_PLUS_X)
    assert isinstance(arm._cart, CartesianLine) and arm._cart.other_way
    _run(arm)
    _arrived(arm, TOOL_PLUS_X)


def test_a_line_refused_from_this_posture_starts_after_a_self_motion(model, only):
    """bench_plan's pair 3 (seed 0): refused from where the arm stands, run from a posture
    along its self-motion, the TCP held meanwhile."""
    rng = np.random.default_rng(0)
    for _ in range(4):
        q_a, q_b = model.random_q(rng, 0.2), model.random_q(rng, 0.2)
    goal = model.tcp_pose(q_b)
    only(self_motion=False, other_arc=True)
    with pytest.raises(MotionError, match="past its limit"):
        _arm(model, q_a).move(goal)
    only(self_motion=True, other_arc=True)
    arm = _arm(model, q_a)
    start = arm.here()
    arm.move(goal)
    plan = arm._cart
    assert isinstance(plan, SelfMotionThenLine)
    drift = 0.0
    while arm.backend.time < plan.t_line:
        arm.tick()
        drift = max(drift, pose_error(arm.here(), start)[0])
    assert drift < 1e-3  # the self-motion keeps the TCP where it was
    _run(arm)
    _arrived(arm, goal)


def test_a_refused_half_turn_says_neither_way_round_helped(model):
    """From FRAME 1 (tool along -x), a frame low on the left with the tool along +x is
    reachable, half a turn away, but no line gets there: the message says both arcs were
    tried."""
    arm = _arm(model, READY_Q)
    goal = frame_to_pose([0.3, 0.3, 0.5, 0.0, 0.707, 0.0, 0.707])
    assert model.ik(goal, q0=arm.backend.q).ok
    with pytest.raises(MotionError, match="neither way round the half turn nor self-motion"):
        arm.move(goal)
