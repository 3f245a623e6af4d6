"""Top-face servoing (vsm_config(face='top')) and atks(..., near=...): a synthetic camera on
the kinematic arm for the geometry, the MuJoCo bench for the grasp (slow)."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from vision_harness import INTRINSICS, MOUNT, cube_pose, model

from matrol.geometry.pose import pose_to_frame, pose_to_matrix
from matrol.geometry.rotations import quat_mul
from matrol.language.parser import parse
from matrol.robots import markers
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.scene import READY_Q
from matrol.runtime.runner import Run, RunOptions
from matrol.vision.session import VisionSession
from matrol.vision.synthetic import SyntheticCamera, cube_faces
from tests.runs import session

os.environ.setdefault("MUJOCO_GL", "egl")

CUBE = 0.05
REST_Z = 0.325  # a cube on the bench of scene "placed" (top 0.30)
STANDOFF = 0.15


def tool_down(x: float, y: float, z: float, heading: float = 0.0) -> str:
    """A frame literal: the TCP at (x, y, z), tool z down, tool x at `heading` (rad from
    base +x; [x y z 0 0 1 0] has tool x along -x, heading pi)."""
    q_yaw = np.array([math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2)])
    pose = np.concatenate(([x, y, z], quat_mul(q_yaw, [0.0, 1.0, 0.0, 0.0])))
    return "[" + " ".join(f"{v:.6f}" for v in pose_to_frame(pose)) + "]"


def heading(tcp_pose: np.ndarray) -> float:
    """Heading of tool x, rad."""
    R = pose_to_matrix(tcp_pose)[:3, :3]
    return math.atan2(R[1, 0], R[0, 0])


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def bench_run(source: str, cubes: list[tuple[str, np.ndarray]], *, q0=None, seed=0):
    """`source` on the kinematic arm (at the bench posture, else `q0`) with a synthetic
    wrist camera that sees `cubes` (letter, 4x4 pose); the report's ground truth is those
    cubes."""
    backend = KinematicBackend(model(), 1000.0, q0=model().postures["bench"] if q0 is None else q0)
    run = Run(parse(source, "test.mrl"), backend, RunOptions(seed=seed, max_time=30.0))
    faces = [f for letter, T in cubes for f in cube_faces(T, markers.marker_id(letter), CUBE)]
    camera = SyntheticCamera(INTRINSICS, MOUNT, run.arm.here, faces)

    def truth(pattern: str) -> list[np.ndarray]:
        return [T for letter, T in cubes if letter == pattern.upper()]

    session = VisionSession(run.arm, run.namespace, lambda: camera, rate=30.0, noise=1.0,
                            seed=seed, truth=truth)  # fmt: skip
    run.scheduler.add_hook(session.tick)
    return run, session


TOP_SERVO = """
GLOBAL ex ey atk_pos atk_rot
SPEED 0.5
ACC 0.5
move {start}
! vsm_config(face='top')
! atks({pattern}{near})
! t0 = robot.time
REPEAT
  ! [xc,ex,ey] = vsm_Rot(atk_pos,atk_rot); done = robot.time > t0 + {duration}
UNTIL done
"""


def top_servo(cubes, *, start=None, pattern="A", near="", duration=3.0):
    src = TOP_SERVO.format(start=start or tool_down(0.55, 0.0, 0.8), pattern=repr(pattern),
                           near=near, duration=duration)  # fmt: skip
    run, session = bench_run(src, cubes)
    assert run.execute() == "ok", run.error
    return run, session


def on_bench(x: float, y: float, yaw_deg: float) -> np.ndarray:
    return cube_pose(x, y, math.radians(yaw_deg), z=REST_Z)


def test_top_servo_ends_straight_above_the_cube():
    cube = on_bench(0.50, 0.06, 30.0)
    run, session = top_servo([("A", cube)])
    [ep] = session.report()
    assert ep["t_5mm_6deg"] is not None and ep["t_1mm_1deg"] is not None
    assert ep["final_pos_err_m"] < 5e-4 and ep["final_ori_err_rad"] < math.radians(0.5)
    T = pose_to_matrix(run.arm.here())
    # Pre-grasp: the standoff straight above the centre, tool z down.
    assert np.allclose(T[:3, 3], cube[:3, 3] + [0.0, 0.0, STANDOFF], atol=1e-3)
    assert math.degrees(math.acos(-T[2, 2])) < 0.5
    # Tool x along one of the cube's horizontal axes (the fingers close on two faces).
    assert abs(math.degrees(wrap(4 * (heading(run.arm.here()) - math.radians(30.0))))) < 2.0
    assert run.namespace["vsm_config"]()["incline"] == 0.0


@pytest.mark.parametrize("start_deg, want_deg", [(0.0, 30.0), (80.0, 120.0), (-70.0, -60.0)])
def test_top_grip_takes_the_quarter_turn_nearest_the_tool(start_deg, want_deg):
    cube = on_bench(0.50, 0.0, 30.0)
    start = tool_down(0.55, 0.0, 0.8, math.radians(start_deg))
    run, _ = top_servo([("A", cube)], start=start)
    got = math.degrees(heading(run.arm.here()))
    assert abs(wrap(math.radians(got - want_deg))) < math.radians(1.0), got


@pytest.mark.parametrize("near, which", [
    ("", 1),  # no near: the cube nearest the tool, the second
    (", near=[0.44, -0.12, 0.33]", 0),
    (", near=[0.61, 0.08, 0.325]", 1),
    (", near=[0.44, -0.12, 0.33, 1, 0, 0, 0]", 0),  # a frame: its position
    (", near=atk_scan()[1]", 1),  # a scan entry: the O cubes sorted by x
])  # fmt: skip
def test_near_picks_one_of_two_cubes_of_a_letter(near, which):
    cubes = [("O", on_bench(0.44, -0.12, -20.0)), ("O", on_bench(0.60, 0.08, 10.0))]
    run, session = top_servo(cubes, start=tool_down(0.58, 0.05, 0.8), pattern="O", near=near)
    tcp = pose_to_matrix(run.arm.here())[:3, 3]
    target = cubes[which][1][:3, 3]
    assert np.linalg.norm(tcp[:2] - target[:2]) < 1e-3
    [ep] = session.report()
    assert ep["final_pos_err_m"] < 1e-3


def test_near_follows_the_side_face_of_the_cube_it_picked():
    """The listing's side-face servo from FRAME 1, two A cubes on the cube table: near
    picks the second, which is not the one the grasp direction alone would pick."""
    first, second = cube_pose(-0.63, 0.0, 0.0), cube_pose(-0.68, -0.2, 0.3)
    src = """
GLOBAL ex ey atk_pos atk_rot
! atks('A', near=[-0.68, -0.2, 0.9])
! t0 = robot.time
REPEAT
  ! [xc,ex,ey] = vsm_Rot(atk_pos,atk_rot); done = robot.time > t0 + 3
UNTIL done
"""
    run, session = bench_run(src, [("A", first), ("A", second)], q0=READY_Q)
    assert run.execute() == "ok", run.error
    tcp = pose_to_matrix(run.arm.here())[:3, 3]
    assert abs(tcp[1] - second[1, 3]) < 0.06 and abs(tcp[1] - first[1, 3]) > 0.1
    [ep] = session.report()
    assert ep["final_pos_err_m"] < 1e-3


@pytest.mark.parametrize("escape, words", [
    ("vsm_config(face='bottom')", ("face", "'side' or 'top'", "'bottom'")),
    ("atks('O', near='here')", ("near", "point")),
    ("atks('O', near=[0.5, 0.1])", ("near", "point")),
    ("atks('#', near=[0.5, 0.1, 0.3])", ("no marker for '#'",)),
])  # fmt: skip
def test_bad_arguments_are_runtime_errors(escape, words):
    run, _ = bench_run(f"! {escape}\n", [])
    assert run.execute() == "error"
    assert run.error_kind == "runtime" and run.error.span.line == 1
    for w in words:
        assert w in run.error.message


def test_face_and_incline_are_read_back():
    src = "! c0 = vsm_config(); c1 = vsm_config(face='top'); c2 = vsm_config(incline=0.1)\n"
    src += "! c3 = vsm_config(incline=None, face='side')\n"
    run, _ = bench_run(src, [])
    assert run.execute() == "ok", run.error
    ns = run.namespace
    assert ns["c0"]["face"] == "side" and ns["c0"]["incline"] == pytest.approx(math.radians(15))
    assert ns["c1"]["face"] == "top" and ns["c1"]["incline"] == 0.0
    assert ns["c2"]["incline"] == 0.1
    assert ns["c3"]["face"] == "side" and ns["c3"]["incline"] == pytest.approx(math.radians(15))


# --- the grasp on the MuJoCo bench -------------------------------------------------------

GRASP = """
GLOBAL ex ey atk_pos atk_rot
SPEED 0.5
ACC 0.5
GRIP 1
move [0.55 0 0.85 0 0 1 0]
! vsm_config(face='top')
! atks({pattern}{near})
REPEAT
  ! [xc,ex,ey] = vsm_Rot(atk_pos,atk_rot);
UNTIL (ex < 0.005) && (ey < 0.06);
SPEED 0.1
FORCE 1, [0 0 0 0 0];
TDEPART [0 0 0.15];
DELAY 0.5;
GRIP 0;
DELAY 0.5;
TDEPART [0 0 -0.1]
FORCE 0;
"""


def _yawed(x: float, y: float, deg: float) -> list[float]:
    a = math.radians(deg)
    return [x, y, REST_Z, math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)]


@pytest.mark.slow
@pytest.mark.parametrize("pattern, near, lifted", [
    ("A", "", "A"),
    ("O", ", near=[0.45, -0.15, 0.325]", "O"),
    ("O", ", near=[0.62, -0.05, 0.325]", "O_2"),
])  # fmt: skip
def test_top_grasp_lifts_the_cube_off_the_bench(pattern, near, lifted):
    from matrol.robots import create_backend

    poses = {"A": _yawed(0.50, 0.10, 30.0), "O": _yawed(0.45, -0.15, -20.0),
             "O_2": _yawed(0.62, -0.05, 10.0)}  # fmt: skip
    backend = create_backend("mujoco", scene="placed", start="bench", poses=poses)
    src = GRASP.format(pattern=repr(pattern), near=near)
    run = session(src, "grasp.mrl", "mujoco", robot=backend, seed=0, max_time=30.0)
    status = run.execute()
    after = backend.object_poses()
    assert status == "ok", run.error
    [ep] = run.report.servo
    assert ep["t_5mm_6deg"] is not None
    for key, pose in after.items():
        if key == lifted:  # held 0.1 m up, upright, where it stood
            assert pose[2] == pytest.approx(REST_Z + 0.1, abs=0.005)
            assert np.linalg.norm(pose[:2] - poses[key][:2]) < 0.005
        else:  # the others untouched
            assert np.linalg.norm(pose[:3] - poses[key][:3]) < 0.002
    assert run.report.limits["arm_contact_ticks"] == 0
