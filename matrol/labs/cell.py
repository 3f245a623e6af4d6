"""What the labs' checkers share to set up a cell: a tool pose pointing down at a yaw,
and a pose written as the MatRoL frame constant a program would write (the text a lab
hands over through RunSpec.set), read back as the program will read it."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from matrol.geometry.pose import frame_to_pose, pose_to_frame
from matrol.geometry.rotations import matrix_to_quat, quat_to_matrix

TOOL_DOWN = np.diag([1.0, -1.0, -1.0])
"""The tool's rotation pointing straight down (z along -z of the base), yaw 0."""


def tool_down(xyz: ArrayLike, yaw: float = 0.0) -> np.ndarray:
    """The tool pose [x y z qw qx qy qz] at `xyz`, pointing down, turned by `yaw` rad
    about the vertical."""
    c, s = math.cos(yaw), math.sin(yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.concatenate((np.asarray(xyz, dtype=float), matrix_to_quat(Rz @ TOOL_DOWN)))


def frame_text(pose: ArrayLike, digits: int = 4) -> tuple[str, np.ndarray]:
    """The MatRoL frame constant "[x y z qw qx qy qz]" of a tool pose, rounded to
    `digits`, and the tool pose that text stands for (what the program will reach)."""
    frame = np.round(pose_to_frame(pose), digits) + 0.0  # + 0.0: no "-0"
    text = "[" + " ".join(f"{v:.{digits}f}" for v in frame) + "]"
    return text, frame_to_pose(frame)


def tool_z_axis(pose: ArrayLike) -> np.ndarray:
    """The tool's approach axis (its z) in the base frame."""
    return quat_to_matrix(np.asarray(pose, dtype=float)[3:])[:, 2]
