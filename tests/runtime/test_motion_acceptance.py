"""Acceptance of issue 2's motion criteria, on the kinematic backend (an ideal arm).

- MOVE reaches its frame within 0.5 mm and 0.2 deg;
- a Cartesian MOVE stays within 1 mm of the straight line (the TCP sampled every tick);
- its duration is the trapezoid that SPEED and ACC ask for, within 2%;
- NULLMOVE takes its joint to the target while the TCP moves less than 1 mm;
- TRAJECTORY JOINT moves reach their frames too;
- a runtime error in the middle of a motion brakes within the Cartesian limits.

The moves are chosen where the PA10's joint speed limits do not bind: where they do
(SPEED 0.5 sideways at FRAME 1 drives joint 1 to its 1 rad/s), the arm keeps the
line but falls behind the trajectory and arrives late (test_joint_limits_slow_...).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pytest

from matrol.geometry.pose import frame_to_pose, pose_error
from matrol.language.diagnostics import error
from matrol.language.parser import parse
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel
from matrol.runtime.interpreter import ProgramError
from matrol.runtime.runner import Run, RunOptions
from matrol.session.report import of_run

POS_TOL = 5e-4  # m
ANGLE_TOL = math.radians(0.2)
LINE_TOL = 1e-3  # m
DURATION_TOL = 0.02  # of the planned duration
NULL_TCP_TOL = 1e-3  # m
BRAKE_MARGIN = 1.05
"""The brake decelerates at the limit; finite differences of J(q) qd add about 1%."""

F1 = (0.5, 0.0, 0.8, 0.7071, 0.0, -0.7071, 0.0)  # tool z along base +x


@functools.cache
def _model() -> RobotModel:
    return RobotModel.load()


@dataclass
class Trace:
    """One sample after every tick: time, program line, TCP pose and twist."""

    run: Run
    t: np.ndarray
    line: np.ndarray
    tcp: np.ndarray
    twist: np.ndarray
    q: np.ndarray

    def during(self, line: int) -> np.ndarray:
        """Indices of the ticks spent on program line `line`."""
        (idx,) = np.nonzero(self.line == line)
        assert idx.size, f"line {line} never ran"
        return idx


def traced(source: str, max_time: float = 20.0, hook=None, start: str = "bench") -> Trace:
    """Run `source` from the posture `start` (the frames here are in front of the robot,
    tool forward: "bench"), sampling the robot after every tick through a tick hook."""
    model = _model()
    q0 = model.q_home if start == "home" else model.postures[start]
    run = Run(parse(source, "accept.mrl"), KinematicBackend(model, q0=q0), RunOptions(max_time))
    rows: list[tuple] = []

    def probe(state) -> None:
        q = run.backend.q
        rows.append(
            (run.backend.time, run.interpreter.line, model.tcp_pose(q),
             model.tcp_jacobian(q) @ run.backend.qd, q.copy())
        )  # fmt: skip
        if hook is not None:
            hook(run)

    run.scheduler.add_hook(probe)
    run.execute()
    t, line, tcp, twist, q = (np.array(c) for c in zip(*rows, strict=True))
    return Trace(run, t, line, tcp, twist, q)


def frame(pose) -> str:
    return "[" + " ".join(f"{v:g}" for v in pose) + "]"


def trapezoid_duration(distance: float, v: float, a: float) -> float:
    """Rest-to-rest time of a trapezoidal (or triangular) velocity profile."""
    if distance >= v * v / a:
        return distance / v + v / a
    return 2.0 * math.sqrt(distance / a)


# ---- MOVE reaches its frame ---------------------------------------------------------------

TARGETS = [
    F1,
    (0.5, 0.2, 0.6, 0.7071, 0.0, -0.7071, 0.0),
    (0.6, -0.2, 0.5, 0.0, 1.0, 0.0, 0.0),  # tool pointing down
    (0.45, 0.15, 0.65, 0.5, -0.5, -0.5, -0.5),
    (-0.393, 0.0, 0.85, 0.707, 0.0, -0.707, 0.0),  # behind, tool back toward the base
    (0.3, -0.4, 0.9, 0.9239, 0.0, -0.3827, 0.0),
]


@pytest.mark.parametrize("target", TARGETS, ids=[frame(t) for t in TARGETS])
@pytest.mark.parametrize("interpolation", ["CARTESIAN", "JOINT"])
def test_move_reaches_its_frame(target, interpolation):
    """When MOVE returns (the next statement reads HERE), the TCP is within 0.5 mm and
    0.2 deg of the frame: from home, for both interpolations."""
    trace = traced(f"FRAME 1 = {frame(target)}\nTRAJECTORY {interpolation}\nMOVE 1\np = HERE\n")
    assert trace.run.status == "ok", trace.run.error
    dp, angle = pose_error(trace.run.namespace["p"], np.array(target))
    assert dp < POS_TOL and angle < ANGLE_TOL, (dp, math.degrees(angle))


def test_the_listing_reaches_its_frames_by_joint_moves():
    """The listing's own frames, FRAME 1 then FRAME 2, from home, by joint moves (the
    listing itself takes straight lines from home)."""
    trace = traced(
        "FRAME 1 = [0.0, 0.0, 1.1, 0.707, 0, 0.707, 0]'\n"
        "FRAME 2 = [-0.393,0.0,0.85,0.707,0,0.707,0]'\n"
        "TRAJECTORY JOINT\nMOVE 1\nMOVE 2\np = HERE\n",
        start="home",
    )
    assert trace.run.status == "ok", trace.run.error
    frame_2 = np.array([-0.393, 0, 0.85, 0.707, 0, 0.707, 0])
    dp, angle = pose_error(trace.run.namespace["p"], frame_2)
    assert dp < POS_TOL and angle < ANGLE_TOL, (dp, math.degrees(angle))


@pytest.mark.parametrize("law", ["TRAPEZOID", "QUINTIC", "MINJERK"])
def test_trajectory_joint_moves_reach_their_frames(law):
    """TRAJECTORY JOINT with each timing law: a chain of MOVEs between frames each
    ends within 0.5 mm and 0.2 deg of its frame."""
    chain = TARGETS[:4]
    lines = [f"TRAJECTORY JOINT {law}", "SPEED 0.8"]
    for i, target in enumerate(chain, start=1):
        lines += [f"FRAME {i} = {frame(target)}", f"MOVE {i}", f"p{i} = HERE"]
    trace = traced("\n".join(lines) + "\n", max_time=30)
    assert trace.run.status == "ok", trace.run.error
    for i, target in enumerate(chain, start=1):
        dp, angle = pose_error(trace.run.namespace[f"p{i}"], np.array(target))
        assert dp < POS_TOL and angle < ANGLE_TOL, (i, dp, math.degrees(angle))


# ---- the straight line ----------------------------------------------------------------------

LINES = [
    # start, goal, SPEED, ACC
    (F1, (0.5, 0.0, 0.6, 0.7071, 0.0, -0.7071, 0.0), 1.0, 1.0),
    (F1, (0.65, 0.0, 0.7, 0.7071, 0.0, -0.7071, 0.0), 0.3, 0.5),
    (F1, (0.4, 0.1, 0.7, 0.7071, 0.0, -0.7071, 0.0), 0.5, 0.5),
    (F1, (0.45, 0.15, 0.65, 0.5, -0.5, -0.5, -0.5), 0.3, 0.5),  # turning on the way
    ((0.6, -0.2, 0.5, 0.0, 1.0, 0.0, 0.0), (0.4, 0.2, 0.6, 0.0, 1.0, 0.0, 0.0), 0.5, 1.0),
]


def _line_move(start, goal, speed, acc) -> tuple[Trace, np.ndarray]:
    source = (
        f"FRAME 1 = {frame(start)}\nFRAME 2 = {frame(goal)}\nMOVE 1\n"
        f"SPEED {speed}\nACC {acc}\nMOVE 2\n"
    )
    trace = traced(source)
    assert trace.run.status == "ok", trace.run.error
    return trace, trace.during(6)


@pytest.mark.parametrize(("start", "goal", "speed", "acc"), LINES)
def test_cartesian_move_stays_on_the_straight_line(start, goal, speed, acc):
    """Every tick of a Cartesian MOVE the TCP is within 1 mm of the segment from where
    the move started to the frame, and it covers the whole segment."""
    trace, idx = _line_move(start, goal, speed, acc)
    p0 = trace.tcp[idx[0] - 1, :3]  # where the MOVE started
    p1 = np.array(goal[:3])
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    d = trace.tcp[idx, :3] - p0
    along = d @ u
    deviation = np.linalg.norm(d - np.outer(along, u), axis=1)
    assert deviation.max() < LINE_TOL, deviation.max()
    length = float(np.linalg.norm(p1 - p0))
    assert along.min() > -LINE_TOL and along.max() > length - POS_TOL  # no overshoot


DURATIONS = [
    # offset from F1 (a pure translation), SPEED, ACC: trapezoids and triangles
    ((0.0, 0.0, -0.2), 0.5, 0.5),
    ((0.0, 0.0, -0.2), 1.0, 1.0),  # triangle: v^2/a = 0.5 m > 0.2 m
    ((0.0, 0.0, -0.05), 1.0, 0.2),  # triangle
    ((0.15, 0.0, -0.1), 0.3, 0.5),
    ((-0.1, 0.1, -0.1), 0.2, 0.5),
    ((0.0, 0.2, 0.0), 0.2, 1.0),
]
REACH_TOL = 1e-4  # m, the arm's settle tolerance


@pytest.mark.parametrize(("offset", "speed", "acc"), DURATIONS)
def test_move_duration_matches_the_speed_acc_trapezoid(offset, speed, acc):
    """From the tick a MOVE starts to the tick the TCP is within 0.1 mm of the goal
    takes the trapezoid's duration T (from v = SPEED v_max, a = ACC a_max and the
    distance) within 2% of T. An ideal follower gets within tol of the goal
    sqrt(2 tol / a) before T (the last bit of the deceleration): that is subtracted.
    The MOVE statement itself, settle included, also takes T within 2%."""
    model = _model()
    goal = np.array(F1) + np.concatenate((offset, np.zeros(4)))
    trace, idx = _line_move(F1, goal, speed, acc)
    start = idx[0] - 1  # the sample before the MOVE's first tick: its start time
    distance = float(np.linalg.norm(goal[:3] - trace.tcp[start, :3]))
    v, a = speed * model.v_max, acc * model.a_max
    planned = trapezoid_duration(distance, v, a)
    err = np.linalg.norm(trace.tcp[idx, :3] - goal[:3], axis=1)
    reached = idx[np.argmax(err < REACH_TOL)]
    assert err[reached - idx[0]] < REACH_TOL
    measured = trace.t[reached] - trace.t[start]
    expected = planned - math.sqrt(2.0 * REACH_TOL / a)
    assert abs(measured - expected) < DURATION_TOL * planned, (measured, expected, planned)
    # What the program sees: the MOVE statement returns (settled) within 2% of T too.
    returned = trace.t[idx[-1]] - trace.t[start]
    assert abs(returned - planned) < DURATION_TOL * planned, (returned, planned)


def test_rotation_in_place_duration_matches_the_angular_trapezoid():
    """A MOVE that only turns the tool follows the same law on the angle, with
    w = SPEED w_max and alpha = ACC alpha_max."""
    model = _model()
    turn = 0.8  # rad about base z, through the tool point
    source = (
        f"FRAME 1 = {frame(F1)}\nFRAME 2 = 1 + [0 0 0 0 0 {turn}]\nMOVE 1\n"
        "SPEED 0.15\nACC 0.4\nMOVE 2\n"
    )  # slow enough for joint 1 (a turn about base z swings the wrist round the TCP)
    trace = traced(source)
    assert trace.run.status == "ok", trace.run.error
    idx = trace.during(6)
    goal = frame_to_pose(trace.run.interpreter.frames[2])
    angles = np.array([pose_error(trace.tcp[i], goal)[1] for i in idx])
    positions = np.linalg.norm(trace.tcp[idx, :3] - goal[:3], axis=1)
    assert positions.max() < LINE_TOL  # it turns in place
    tol = math.radians(0.02)
    w, alpha = 0.15 * model.w_max, 0.4 * model.alpha_max
    planned = trapezoid_duration(turn, w, alpha)
    reached = idx[np.argmax(angles < tol)]
    measured = trace.t[reached] - trace.t[idx[0] - 1]
    expected = planned - math.sqrt(2.0 * tol / alpha)
    assert abs(measured - expected) < DURATION_TOL * planned, (measured, expected)


def test_a_move_too_fast_for_the_joints_is_slowed_and_keeps_its_time_plan():
    """SPEED 1 sideways at FRAME 1 would ask joint 1 for more than its 1 rad/s. The
    planner checks the joint rates along the line and stretches the move instead: no
    joint saturates, the TCP keeps the straight line and stays on its (slower) plan."""
    goal = (0.5, 0.4, 0.8, 0.7071, 0.0, -0.7071, 0.0)
    trace, idx = _line_move(F1, goal, 1.0, 1.0)
    assert trace.run.arm.max_joint_speed_ratio < 0.95
    p0, p1 = trace.tcp[idx[0] - 1, :3], np.array(goal[:3])
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    d = trace.tcp[idx, :3] - p0
    assert np.linalg.norm(d - np.outer(d @ u, u), axis=1).max() < LINE_TOL
    planned = trapezoid_duration(0.4, _model().v_max, _model().a_max)
    assert trace.t[idx[-1]] - trace.t[idx[0] - 1] > 1.2 * planned


# ---- NULLMOVE ---------------------------------------------------------------------------------


@pytest.mark.parametrize(("joint", "angle"), [(3, 0.3), (3, -0.4), (1, 0.25), (7, 0.5)])
def test_nullmove_turns_its_joint_and_keeps_the_tcp(joint, angle):
    """NULLMOVE j, angle brings joint j within 2 mrad of the angle by self-motion, while
    the TCP (sampled every tick) stays within 1 mm and 0.2 deg of where it was."""
    trace = traced(f"FRAME 1 = {frame(F1)}\nMOVE 1\nNULLMOVE {joint}, {angle}\nx = 1\n")
    assert trace.run.status == "ok", trace.run.error
    idx = trace.during(3)
    start = trace.tcp[idx[0] - 1]
    assert abs(trace.q[idx[0] - 1, joint - 1] - angle) > 0.2  # there was a way to go
    drift = [pose_error(trace.tcp[i], start) for i in idx]
    assert max(d[0] for d in drift) < NULL_TCP_TOL
    assert max(d[1] for d in drift) < ANGLE_TOL
    assert abs(trace.q[idx[-1], joint - 1] - angle) < 2e-3


# ---- braking on an error -------------------------------------------------------------------


def _inject_error_at(t: float):
    """A tick hook's action raising a MatRoL runtime error once, at simulated time t."""
    fired = []

    def hook(run: Run) -> None:
        if not fired and run.backend.time >= t:
            fired.append(t)
            span = run.program.body[-1].span
            raise ProgramError(error("R001", "injected failure", span))

    return hook


BRAKES = [
    # source tail, max_time, injected error time, what stops it
    ("SPEED 0.5\nMOVE 1\n", 0.7, None, "R003"),
    ("SPEED 1\nACC 1\nMOVE 1\n", 0.45, None, "R003"),
    ("TRAJECTORY QUINTIC\nSPEED 1\nMOVE 1\n", 0.5, None, "R003"),
    ("TRAJECTORY JOINT\nSPEED 1\nACC 1\nMOVE 1\n", 0.5, None, "R003"),
    ("SPEED 0.5\nMOVE 1\n", 20.0, 0.6, "R001"),
]


@pytest.mark.parametrize(("tail", "max_time", "inject", "code"), BRAKES)
def test_runtime_error_mid_motion_brakes_smoothly(tail, max_time, inject, code):
    """An error while the arm moves fast ends the run with status "error", and from
    the last tick of the motion to rest the TCP's linear and angular accelerations
    stay within a_max and alpha_max (no velocity jump), ending at rest. (A joint move's
    own Cartesian accelerations are not bounded by those limits: checked from its stop.)"""
    model = _model()
    hook = _inject_error_at(inject) if inject is not None else None
    trace = traced(f"FRAME 1 = {frame(F1)}\n{tail}", max_time=max_time, hook=hook)
    run = trace.run
    assert (run.status, run.error.code) == ("error", code)
    # The last sample of the motion: the error comes after it, the brake from the next.
    if inject is None:
        stop = int(np.argmax(trace.t > max_time))  # R003: the first tick past the limit
    else:
        stop = int(np.argmax(trace.t >= inject - 1e-9))
    speed = np.linalg.norm(trace.twist[stop])
    assert speed > 0.3  # it was moving fast (m/s and rad/s together)
    dt = run.backend.dt
    acc = np.diff(trace.twist[stop:], axis=0) / dt
    assert np.linalg.norm(acc[:, :3], axis=1).max() < BRAKE_MARGIN * model.a_max
    assert np.linalg.norm(acc[:, 3:], axis=1).max() < BRAKE_MARGIN * model.alpha_max
    assert np.abs(trace.run.backend.qd).max() < 0.01
    report = of_run(run).to_json()
    assert report["status"] == "error" and report["error"]["code"] == code
