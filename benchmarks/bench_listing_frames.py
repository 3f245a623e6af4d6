"""How the two readings of the listing's FRAME 2 fit the PA10: the evidence for the cell.

The listing's frames carry q = (0.707, 0, 0.707, 0), a quarter turn about y. Read as the
tool's orientation (matrol's convention so far) the approach axis points along base +x at
FRAME 1 and FRAME 2: at FRAME 2 (x = -0.393) the hand points back toward the robot. Read
the other way the approach points along -x: the hand reaches out, away from the robot.
For each reading this measures, on the kinematic model:

- the smallest wrist bend |W1| over the IK solutions for FRAME 2 (the housing meets the
  forearm beyond about 110 deg in the MuJoCo cell);
- the closest approach of the arm's links (capsules of matrol/robots/models/pa10.xml, the
  tool excluded) to a drop plate under FRAME 2 (x -0.42..-0.37, |y| < 0.25, z 0.78..0.825)
  while the listing's put runs from a grasp 15 deg inclined at the cube table: APPRO
  2 + [0.05 0 0 0 0 0] at SPEED 1, MOVE 2, TDEPART [0 0 -0.1]. Negative is penetration.
  The arm starts at FRAME 1 in the IK solution with the smallest |W1| + |S1|, and the
  largest |W1| met on the way is reported too.

Usage: python benchmarks/bench_listing_frames.py
Last line: {"plus_x_min_w1_deg", "minus_x_min_w1_deg", "plus_x_plate_clearance_mm",
"minus_x_plate_clearance_mm", "plus_x_route_max_w1_deg", "minus_x_route_max_w1_deg"}.
"""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np

from matrol.motion.arm import Arm
from matrol.motion.pose import offset_base, offset_tool
from matrol.motion.rotations import rpy_to_quat
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel

PLATE_LO = np.array([-0.42, -0.25, 0.78])
PLATE_HI = np.array([-0.37, 0.25, 0.825])
READINGS = {"plus_x": 1.0, "minus_x": -1.0}  # sign of the approach axis along base x


def _frames(sign: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = np.array([0.707, 0.0, 0.707 * sign, 0.0])
    frame1 = np.r_[[0.0, 0.0, 1.1], q]
    frame2 = np.r_[[-0.393, 0.0, 0.85], q]
    grasp_q = rpy_to_quat(0.0, sign * (math.pi / 2 + math.radians(15.0)), 0.0)
    grasp = np.r_[[0.5 * sign, 0.0, 0.975], grasp_q]
    return frame1, frame2, grasp


def _ik_solutions(model: RobotModel, pose: np.ndarray, tries: int = 300) -> np.ndarray:
    rng = np.random.default_rng(0)
    found = []
    for k in range(tries):
        result = model.ik(pose, q0=model.random_q(rng), restarts=0, seed=k)
        if result.ok:
            found.append(result.q)
    return np.array(found)


def min_wrist_bend_deg(model: RobotModel, frame2: np.ndarray) -> float:
    solutions = _ik_solutions(model, frame2)
    return math.degrees(np.abs(solutions[:, 5]).min()) if len(solutions) else math.nan


class _Capsules:
    """The arm's link capsules (MuJoCo, same MJCF) and their distance to a box."""

    def __init__(self, model: RobotModel) -> None:
        self.m = mujoco.MjModel.from_xml_path(str(model.mjcf_path))
        self.d = mujoco.MjData(self.m)
        self.geoms = [
            g
            for g in range(self.m.ngeom)
            if int(self.m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_CAPSULE)
        ]

    def clearance(self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
        self.d.qpos[: len(q)] = q
        mujoco.mj_kinematics(self.m, self.d)
        best = math.inf
        for g in self.geoms:
            radius, half = self.m.geom_size[g][:2]
            centre, axis = self.d.geom_xpos[g], self.d.geom_xmat[g].reshape(3, 3)[:, 2]
            for s in np.linspace(-half, half, 9):
                p = centre + s * axis
                gap = np.linalg.norm(np.maximum(0.0, np.maximum(lo - p, p - hi))) - radius
                best = min(best, float(gap))
        return best


def put_clearance_mm(model: RobotModel, sign: float) -> tuple[float, float]:
    """(closest approach to the plate in mm, largest |W1| on the route in deg)."""
    frame1, frame2, grasp = _frames(sign)
    start = _ik_solutions(model, frame1)
    q0 = start[np.argmin(np.abs(start[:, 5]) + np.abs(start[:, 0]))]
    backend = KinematicBackend(model, q0=q0)
    arm = Arm(backend)
    capsules = _Capsules(model)
    worst = math.inf
    bend = abs(q0[5])
    route = [
        (grasp, 0.5, False),
        (offset_tool(grasp, [0.0, 0.0, -0.1]), 0.1, False),
        (offset_base(frame2, [0.05, 0.0, 0.0]), 1.0, True),
        (frame2, 0.1, True),
        (offset_tool(frame2, [0.0, 0.0, -0.1]), 0.1, True),
    ]
    for goal, speed, watch in route:
        arm.speed = speed
        arm.move(goal)
        ticks = 0
        while arm.busy:
            arm.tick()
            ticks += 1
            bend = max(bend, abs(backend.q[5]))
            if watch and ticks % 10 == 0:
                worst = min(worst, capsules.clearance(backend.q, PLATE_LO, PLATE_HI))
    return 1000.0 * worst, math.degrees(bend)


def main() -> None:
    model = RobotModel.load()
    figures = {}
    for name, sign in READINGS.items():
        figures[f"{name}_min_w1_deg"] = round(min_wrist_bend_deg(model, _frames(sign)[1]), 1)
    for name, sign in READINGS.items():
        clearance, bend = put_clearance_mm(model, sign)
        figures[f"{name}_plate_clearance_mm"] = round(clearance, 1)
        figures[f"{name}_route_max_w1_deg"] = round(bend, 1)
    for name in READINGS:
        print(
            f"{name}: FRAME 2 needs |W1| >= {figures[f'{name}_min_w1_deg']} deg; the arm passes "
            f"{figures[f'{name}_plate_clearance_mm']} mm from a drop plate under it, bending W1 "
            f"up to {figures[f'{name}_route_max_w1_deg']} deg on the way"
        )
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
