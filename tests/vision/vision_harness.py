"""A synthetic-camera cell on the kinematic backend: vision tests without MuJoCo."""

from __future__ import annotations

import math

import numpy as np

from matrol.geometry.pose import pose_to_matrix
from matrol.language.parser import parse
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel
from matrol.robots.scene import READY_Q
from matrol.runtime.runner import Run, RunOptions
from matrol.vision.detect import CameraIntrinsics
from matrol.vision.session import VisionSession
from matrol.vision.synthetic import SyntheticCamera, cube_faces

CUBE = 0.05
# The scene's wrist camera (matrol.robots.scene): 45 mm to tool +x, 79 mm behind the TCP,
# image right = +tool y, image down = -tool x.
MOUNT = np.array(
    [[0.0, -1.0, 0.0, 0.045], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, -0.079], [0, 0, 0, 1.0]]
)
INTRINSICS = CameraIntrinsics.from_fovy(640, 480, 50.0)
_MODEL = None


def model() -> RobotModel:
    global _MODEL
    if _MODEL is None:
        _MODEL = RobotModel.load("pa10")
    return _MODEL


def cube_pose(x: float, y: float, yaw: float, z: float = 0.905) -> np.ndarray:
    """A cube resting on the cube table (top 0.88) at (x, y), turned by `yaw` about z."""
    return pose_to_matrix([x, y, z, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def synthetic_run(source: str, cube: np.ndarray, *, noise=1.0, seed=0, true_mount=None,
                  rate=30.0, hidden=False, q0=READY_Q) -> tuple[Run, VisionSession]:  # fmt: skip
    """`source` on the kinematic arm, starting at FRAME 1 as the MuJoCo cell does, with a
    synthetic wrist camera that sees one marker cube at `cube` (4x4)."""
    backend = KinematicBackend(model(), 1000.0, q0=q0)
    run = Run(parse(source, "test.mrl"), backend, RunOptions(seed=seed, max_time=30.0))
    faces = [] if hidden else cube_faces(cube, 0, CUBE)
    camera = SyntheticCamera(INTRINSICS, MOUNT, run.arm.here, faces, true_mount)
    session = VisionSession(run.arm, run.namespace, lambda: camera, rate=rate, noise=noise,
                            seed=seed, truth=lambda p: [cube])  # fmt: skip
    run.scheduler.add_hook(session.tick)
    return run, session


SERVO_ONLY = """
GLOBAL ex ey atk_pos atk_rot
FRAME 1 = [0.0, 0.0, 1.1, 0.707, 0, 0.707, 0]';
! atks('A');
SPEED 0.5;
ACC 0.5;
move 1;
! t0 = robot.time
REPEAT
  ! [xc,ex,ey] = vsm_Rot(atk_pos,atk_rot);
  ! done = robot.time > t0 + {duration}
UNTIL done
"""
