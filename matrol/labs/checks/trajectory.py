"""Lab `trajectory`: reach a frame that a straight line cannot, within the time budget.

Each seed draws a target frame behind the robot with the tool pointing up (roll and
pitch within 17 deg each, any turn about the vertical): x -0.45 .. -0.30 m, |y| <= 0.35
m, z 0.40 .. 0.65 m. From the lab's start posture a straight MOVE there is refused before
anything moves (a joint would pass its limit on the line, the elbow E1 or the shoulder S2
on 20 seeds of 20, and no self-motion of the arm avoids it), while the IK reaches it, so
TRAJECTORY JOINT does. `setup` checks both for every draw with the same planning code a
run uses (matrol.motion.arm) and draws again until they hold: every seed is a cell the
lab's premise is true of (about 4 draws in 5 qualify).

The program gets the frame as `GLOBAL target`. Measured on the kinematic backend's
ground truth: where the TCP ends (the arm's measured pose, not anything printed),
against the target in position and in orientation.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from matrol.geometry.pose import frame_to_pose, pose_error
from matrol.geometry.rotations import rpy_to_quat
from matrol.labs.cell import frame_text
from matrol.labs.checker import LabSetup, Measured
from matrol.motion.arm import Arm, MotionError

START = "bench"
"""Where the arm starts (lab.toml's [run] start): the posture the premise is checked from."""
REGION_X = (-0.45, -0.30)
REGION_Y = 0.35
REGION_Z = (0.40, 0.65)
TILT_MAX = 0.3
"""rad: roll and pitch of the tool-up frame, each up to this either way."""
DRAWS = 200
"""Draws before `setup` gives up (measured: about 4 in 5 draws qualify)."""
POS_TOL_M = 0.001
ORI_TOL_DEG = 1.0


@functools.cache
def _model():
    from matrol.robots.model import RobotModel

    return RobotModel.load()


def straight_refused(model, q0: np.ndarray, pose: np.ndarray) -> bool:
    """Whether a straight MOVE from the posture q0 to `pose` is refused by the plan check
    (the same Arm.move a program's MOVE runs, on an ideal arm: nothing is simulated)."""
    from matrol.robots.kinematic import KinematicBackend

    arm = Arm(KinematicBackend(model, 1000.0, q0=q0))
    try:
        arm.move(pose)
    except MotionError:
        return True
    return False


def draw_target(seed: int) -> tuple[str, np.ndarray]:
    """The seed's target frame, as the program gets it (its text) and as the pose that
    text stands for (see the module docstring); RuntimeError if none of DRAWS qualifies
    (never seen)."""
    from matrol.robots import start_posture

    model = _model()
    q0 = start_posture(model, START, {}, "the kinematic backend")
    rng = np.random.default_rng(seed)
    for _ in range(DRAWS):
        x, z = rng.uniform(*REGION_X), rng.uniform(*REGION_Z)
        y = rng.uniform(-REGION_Y, REGION_Y)
        roll, pitch = rng.uniform(-TILT_MAX, TILT_MAX, size=2)
        yaw = rng.uniform(-math.pi, math.pi)
        text, pose = frame_text(np.concatenate(([x, y, z], rpy_to_quat(roll, pitch, yaw))))
        if model.ik(pose, q0=q0).ok and straight_refused(model, q0, pose):
            return text, pose
    raise RuntimeError(f"trajectory lab: no target for seed {seed} in {DRAWS} draws")


class Checker:
    """The lab's checker (matrol.labs.checker.LabChecker)."""

    def __init__(self) -> None:
        self._last_motion = None  # the span of the last statement that moved the arm

    def setup(self, seed: int) -> LabSetup:
        text, pose = draw_target(seed)
        return LabSetup(spec={"start": START}, globals={"target": text},
                        truth={"target": text, "pose": pose.tolist()})  # fmt: skip

    def watch(self, session) -> None:
        arm = session.arm

        def last_motion(state) -> None:
            if arm.busy:  # a motion or its settling: the statement that moves the arm
                self._last_motion = state.span

        session.scheduler.add_hook(last_motion)

    def measure(self, session, report, setup: LabSetup) -> dict[str, Measured]:
        bound = f"<= {POS_TOL_M * 1000:g} mm and <= {ORI_TOL_DEG:g} deg"
        if report.final is None:  # refused by lint: nothing moved
            return {"reached": Measured(0.0, "not run", bound, "the program did not run")}
        goal = np.asarray(setup.truth["pose"], dtype=float)
        dist, angle = pose_error(frame_to_pose(report.final["tcp"]), goal)
        mm, deg = dist * 1000.0, math.degrees(angle)
        value = f"{mm:.2f} mm, {deg:.2f} deg"
        if mm <= POS_TOL_M * 1000 and deg <= ORI_TOL_DEG:
            return {"reached": Measured(1.0, value, bound)}
        message = (
            f"the TCP ended {mm:.1f} mm and {deg:.1f} deg from target (full marks: within "
            f"{POS_TOL_M * 1000:g} mm and {ORI_TOL_DEG:g} deg)"
        )
        return {"reached": Measured(0.0, value, bound, message, self._last_motion)}
