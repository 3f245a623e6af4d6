"""How the two readings of the listing's frames fit the PA10: the evidence for the convention.

The listing's frames carry q = (0.707, 0, 0.707, 0), a quarter turn about y. matrol reads
a frame as Matlab's quat2dcm does (the rotation block is R(q)^T, matrol.geometry.pose.
frame_to_pose), which points the approach axis along base -x at FRAME 1 and FRAME 2: at
FRAME 2 (x = -0.393) the hand reaches out, away from the robot ("minus_x", the default
cell of matrol.robots.scene). Read as the tool's orientation itself (R(q), matrol's
reading before) the approach points along +x: at FRAME 2 the hand points back toward the
robot ("plus_x"). For each reading this measures, on the kinematic model:

- the smallest wrist bend |W1| over the IK solutions for FRAME 2 (the housing meets the
  forearm beyond about 110 deg in the MuJoCo cell);
- the closest approach of the arm's links (capsules of matrol/robots/models/pa10.xml, the
  tool excluded) to a drop plate under FRAME 2 while the listing's put runs from a grasp
  15 deg inclined at the cube table: APPRO 2 + [0.05 0 0 0 0 0] at SPEED 1, MOVE 2,
  TDEPART [0 0 -0.1]. Negative is penetration. For minus_x the plate and the grasp are
  the default cell's (its drop shelf, a cube at the middle of its cube region) and the
  arm starts at its READY_Q; for plus_x they are the mirror image (cube table along +x,
  the plate the same), the arm starting at the FRAME 1 posture with the smallest
  |W1| + |S1|. The largest |W1| met on the way is reported too.

Usage: python benchmarks/bench_listing_frames.py
Last line: {"plus_x_min_w1_deg", "minus_x_min_w1_deg", "plus_x_plate_clearance_mm",
"minus_x_plate_clearance_mm", "plus_x_route_max_w1_deg", "minus_x_route_max_w1_deg"}.
"""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np

from matrol.geometry.pose import as_pose, frame_to_pose, offset_base, offset_tool
from matrol.geometry.rotations import rpy_to_quat
from matrol.motion.arm import Arm
from matrol.robots import scene as sc
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel

LISTING_FRAME_1 = [0.0, 0.0, 1.1, 0.707, 0.0, 0.707, 0.0]
LISTING_FRAME_2 = [-0.393, 0.0, 0.85, 0.707, 0.0, 0.707, 0.0]
PLATE_LO = np.array([sc.DROP_X[0], -sc.DROP_Y, sc.DROP_TOP - sc.TABLE_THICKNESS])
PLATE_HI = np.array([sc.DROP_X[1], sc.DROP_Y, sc.DROP_TOP])
INCLINE = math.radians(15.0)
READINGS = {"plus_x": as_pose, "minus_x": frame_to_pose}
"""How each reading turns the listing's 7-vectors into tool poses."""


def _poses(reading: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """FRAME 1, FRAME 2 and the grasp pose (tool pitched INCLINE down into the cube)."""
    read = READINGS[reading]
    frame1, frame2 = read(LISTING_FRAME_1), read(LISTING_FRAME_2)
    sign = 1.0 if reading == "plus_x" else -1.0  # the approach's direction along x
    x = sign * abs(sum(sc.CUBE_REGION_X) / 2)
    z = sc.CUBE_TABLE_TOP + sc.CUBE_SIZE / 2
    grasp = np.r_[[x, 0.0, z], rpy_to_quat(0.0, sign * (math.pi / 2 + INCLINE), 0.0)]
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


def put_clearance_mm(model: RobotModel, reading: str) -> tuple[float, float]:
    """(closest approach to the plate in mm, largest |W1| on the route in deg)."""
    frame1, frame2, grasp = _poses(reading)
    if reading == "minus_x":
        q0 = np.array(sc.READY_Q)
    else:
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
    for name in READINGS:
        figures[f"{name}_min_w1_deg"] = round(min_wrist_bend_deg(model, _poses(name)[1]), 1)
    for name in READINGS:
        clearance, bend = put_clearance_mm(model, name)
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
