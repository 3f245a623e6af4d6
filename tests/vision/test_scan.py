"""atk_scan (matrol.vision.scan): every cube in one frame, against the simulator's truth."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from vision_harness import INTRINSICS, MOUNT

from matrol.geometry.pose import matrix_to_pose, pose_to_frame, pose_to_matrix
from matrol.geometry.pose import transform_inverse as inverse
from matrol.geometry.rotations import rotation_exp
from matrol.robots import markers
from matrol.vision.detect import MarkerDetector, square_object_points
from matrol.vision.scan import SeenCube, scan_cubes, wrap_quarter
from matrol.vision.synthetic import cube_faces, render_faces
from matrol.vision.tracker import CameraNoise
from tests.runs import session

os.environ.setdefault("MUJOCO_GL", "egl")

REST_Z = 0.325  # a cube on the bench of scene "placed"
OBSERVE = "[0.55 0 0.85 0 0 1 0]"  # tool down, the camera 0.6 m above the bench
# Eight cubes, two of them O, at random yaws, some 5 mm apart (centres 55 mm).
WORD = {
    "R": (0.40, -0.20, 17.0), "O": (0.40, -0.145, -38.0), "B": (0.47, 0.02, 44.0),
    "O_2": (0.525, 0.02, 3.0), "T": (0.60, -0.16, -12.0), "M": (0.62, 0.18, 29.0),
    "A": (0.36, 0.17, -41.0), "L": (0.52, 0.26, 8.0),
}  # fmt: skip
SCAN = f"""
move {OBSERVE}
DELAY 0.2
! s = atk_scan()
n = numel(s)
e = s(1)
F = e.frame
"""
_RUNS: dict = {}


def _poses(cubes: dict) -> dict:
    out = {}
    for key, (x, y, deg) in cubes.items():
        a = math.radians(deg)
        out[key] = [x, y, REST_Z, math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)]
    return out


def _scan(frame: str = OBSERVE, cubes: dict = WORD, noise: float = 1.0, seed: int = 0):
    """Run SCAN from `frame` on the MuJoCo bench (cached): (namespace, truth)."""
    key = (frame, tuple(cubes), noise, seed)
    if key not in _RUNS:
        from matrol.robots import create_backend

        backend = create_backend("mujoco", scene="placed", start="bench", poses=_poses(cubes))
        src = SCAN.replace(OBSERVE, frame)
        run = session(src, "scan.mrl", "mujoco", robot=backend, seed=seed, camera_noise=noise)
        assert run.execute() == "ok", run.error
        _RUNS[key] = (run.namespace, backend.object_poses())
    return _RUNS[key]


def _errors(seen: list[SeenCube], truth: dict) -> list[tuple[str, float, float]]:
    """(key, position error m, yaw error rad modulo 90 deg) per entry, each entry matched
    to the nearest true cube of its letter (each true cube used once)."""
    left = dict(truth)
    out = []
    for c in seen:
        key = min((k for k in left if k[0] == c.letter),
                  key=lambda k: np.linalg.norm(left[k][:3] - c.pos))  # fmt: skip
        q = left.pop(key)
        yaw = 2.0 * math.atan2(q[6], q[3])
        out.append((key, float(np.linalg.norm(c.pos - q[:3])), abs(wrap_quarter(c.yaw - yaw))))
    return out


def test_scan_finds_every_cube_within_a_millimetre():
    ns, truth = _scan()
    seen = ns["s"]
    assert [c.letter for c in seen] == sorted(k[0] for k in WORD)  # two O entries
    assert ns["atk_seen_letters"] == "ABLMOORT"
    errors = _errors(seen, truth)
    assert max(p for _, p, _ in errors) < 0.002, errors
    assert max(y for *_, y in errors) < math.radians(1.0), errors
    for c in seen:
        assert c.upright and c.tilt < math.radians(3.0)
        assert -math.pi / 4 < c.yaw <= math.pi / 4
        pose = [*c.pos, math.cos(c.yaw / 2), 0.0, 0.0, math.sin(c.yaw / 2)]
        assert np.allclose(c.frame, pose_to_frame(pose))
    # The list is a program value: numel, 1-based indexing and attributes work in MatRoL.
    assert ns["n"] == len(WORD) and ns["e"] is seen[0]
    assert np.array_equal(ns["F"], seen[0].frame)


def test_scan_merges_the_faces_of_one_cube():
    """From 45 deg off the vertical the camera sees the top and a side of each cube: one
    entry per cube, from both faces."""
    cubes = {"A": (0.50, 0.10, 30.0), "O": (0.45, -0.15, -20.0), "O_2": (0.62, -0.05, 10.0),
             "B": (0.55, 0.20, 5.0), "C": (0.70, 0.10, 40.0)}  # fmt: skip
    # Tool z 45 deg from down toward +x, tool y along +y: the camera looks at the cubes
    # from the robot's side.
    t = math.radians(45.0)
    z = np.array([math.sin(t), 0.0, -math.cos(t)])
    y = np.array([0.0, 1.0, 0.0])
    T = np.eye(4)
    T[:3, :3] = np.column_stack((np.cross(y, z), y, z))
    T[:3, 3] = [0.2, 0.0, 0.75]
    frame = "[" + " ".join(f"{v:.6f}" for v in pose_to_frame(matrix_to_pose(T))) + "]"
    ns, truth = _scan(frame, cubes)
    seen = ns["s"]
    assert ns["atk_seen_letters"] == "ABCOO"
    assert all(c.faces == 2 for c in seen)
    errors = _errors(seen, truth)
    assert max(p for _, p, _ in errors) < 0.006, errors
    assert max(y for *_, y in errors) < math.radians(1.0), errors
    assert all(c.upright for c in seen)


# --- synthetic views: no physics ---------------------------------------------------------

CAMERA_OVER = pose_to_matrix([0.5, 0.0, 0.9, 0.0, 0.0, 1.0, 0.0]) @ MOUNT


def _synthetic_scan(cubes: list[tuple[str, np.ndarray]], T_cam=CAMERA_OVER, noise=1.0):
    faces = [f for letter, C in cubes for f in cube_faces(C, markers.marker_id(letter), 0.05)]
    cam_inv = inverse(T_cam)
    gray = render_faces(INTRINSICS, [(cam_inv @ T, tex, s) for T, tex, s in faces])
    gray = CameraNoise(noise, gray.shape, 0).apply(gray)
    detector = MarkerDetector(markers.DICTIONARY, INTRINSICS, 0.0375)
    return scan_cubes(gray, detector, T_cam, 0.05, markers.letter_of)


def _cube(x: float, y: float, yaw_deg: float, tip_deg: float = 0.0) -> np.ndarray:
    """A cube at (x, y) turned by yaw, then tipped about base x (no table: synthetic)."""
    C = np.eye(4)
    C[:3, :3] = rotation_exp(np.array([math.radians(tip_deg), 0, 0])) @ rotation_exp(
        np.array([0.0, 0.0, math.radians(yaw_deg)])
    )
    C[:3, 3] = [x, y, REST_Z]
    return C


def test_a_tipped_cube_is_not_upright():
    [tipped, upright] = _synthetic_scan([("A", _cube(0.4, -0.1, 10.0, 25.0)),
                                         ("B", _cube(0.5, 0.12, 40.0))])  # fmt: skip
    assert tipped.letter == "A" and not tipped.upright and tipped.faces == 2
    assert tipped.tilt == pytest.approx(math.radians(25.0), abs=math.radians(2.0))
    assert np.linalg.norm(tipped.pos - [0.4, -0.1, REST_Z]) < 0.003
    assert upright.upright and upright.yaw == pytest.approx(math.radians(40.0), abs=0.01)


def test_the_faces_agree_on_the_ambiguity():
    """A cube tipped 45 deg shows two faces. Here one of them is seen nearly head-on, and
    the table prior alone takes its other solution, whose cube centre is 27 mm off: the
    faces are still one cube, in the solutions that agree."""
    [c] = _synthetic_scan([("Z", _cube(0.6, 0.2, 10.0, 45.0))])
    assert c.letter == "Z" and c.faces == 2 and not c.upright
    assert c.tilt == pytest.approx(math.radians(45.0), abs=math.radians(1.0))
    assert np.linalg.norm(c.pos - [0.6, 0.2, REST_Z]) < 0.004


def test_wrap_quarter_is_in_minus_45_to_45():
    q = math.pi / 4
    assert wrap_quarter(q) == pytest.approx(q) and wrap_quarter(-q) == pytest.approx(q)
    assert wrap_quarter(math.radians(100.0)) == pytest.approx(math.radians(10.0))
    assert wrap_quarter(math.radians(-50.0)) == pytest.approx(math.radians(40.0))


def test_cell_margin_rejects_a_corner_on_the_wrong_point():
    """Corners that decode but put one corner a cell and a half off read a cell wrong."""
    C = _cube(0.5, 0.0, 20.0)
    P = inverse(CAMERA_OVER) @ C @ markers.marker_in_cube("+z", 0.05)
    corners = INTRINSICS.project(square_object_points(0.0375) @ P[:3, :3].T + P[:3, 3])
    gray = render_faces(INTRINSICS, [(inverse(CAMERA_OVER) @ T, tex, s)
                                     for T, tex, s in cube_faces(C, 0, 0.05)])  # fmt: skip
    detector = MarkerDetector(markers.DICTIONARY, INTRINSICS, 0.0375)
    assert detector.cell_margin(gray, corners, 0) > 0.5
    bad = corners.copy()
    bad[0] += 1.5 * (corners[0] - corners[1]) / 6.0  # along the top edge, outward
    assert detector.cell_margin(gray, bad, 0) < 0.0


def test_scan_needs_a_camera():
    run = session("! s = atk_scan()\n", "t.mrl")
    assert run.vision is None
    assert run.execute() == "error"
    assert run.report.error.kind == "runtime" and "no camera" in run.error.message
